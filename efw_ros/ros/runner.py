"""``run_node``: what every efw_ros executable does around its node: initialise rclpy, build the
node, spin (or run a body), exit 0 on SIGINT/SIGTERM and 2 with one clear FATAL line on bad
parameters or ROS arguments, and shut down cleanly.

Signals (``stopping``): ``rclpy.init`` is called with ``SignalHandlerOptions.NO`` and
``install_stop_handlers`` makes SIGINT and SIGTERM only set a stop flag, so one or several signals
at any spacing, during start-up (node construction), spinning or shut-down (``destroy_node``) all
end in the same orderly exit: the spin loop returns at once (``stopping.SignalWake`` wakes the
executor; a body polling ``stop_requested`` returns within its own period), the node is
destroyed, the context shut down, then ``ignore_signals``. The spin has no timeout: a timeout
makes rclpy build and destroy a timer for every wake-up, which cost a 100 Hz wing_node about 1 %
of a core (docs/nodes.md "Performance")."""
from __future__ import annotations

import sys
from typing import Callable, Optional, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from ..core.errors import InputError
from ..stopping import SignalWake, ignore_signals, install_stop_handlers, stop_requested
from .parameters import check_overrides


def spin_until_stopped(node, executor=None) -> None:
    """Spin ``node`` until a signal sets the stop flag or its context is shut down; a signal
    wakes the executor (``Executor.wake``, its own guard condition: ``stopping.SignalWake``)."""
    own = executor is None
    if own:
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
    try:
        with SignalWake(executor.wake):
            while not stop_requested() and node.context.ok():
                executor.spin_once()
    finally:
        if own:
            executor.shutdown(timeout_sec=0.5)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def run_node(make_node: Callable[[], object], name: str, args: Optional[Sequence[str]] = None, *,
             body: Optional[Callable[[object], int]] = None, interrupted: int = 0) -> int:
    """Initialise rclpy, build the node, run it and shut down cleanly.

    ``body(node) -> status`` runs the node (default: spin until SIGINT/SIGTERM, status 0); a body
    polls ``stop_requested()``. Returns ``interrupted`` after a signal or an external shutdown, 2
    after bad parameters or ROS arguments (a malformed parameter file, a missing modes file, a
    value out of range, an override naming no declared parameter), logged as one FATAL line
    naming the parameter."""
    install_stop_handlers()
    logger = rclpy.logging.get_logger(name)
    try:
        rclpy.init(args=list(sys.argv if args is None else args), signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # rcl rejects the arguments (e.g. a malformed --params-file)
        logger.fatal(f"bad ROS arguments: {_one_line(exc)}")
        return 2
    node = None
    status = 0
    try:
        node = make_node()
        check_overrides(node)
        if body is None:
            spin_until_stopped(node)
        else:
            status = body(node)
        if stop_requested():
            status = interrupted
    except (KeyboardInterrupt, ExternalShutdownException):
        status = interrupted
    except (InputError, ParameterException, FileNotFoundError) as exc:
        logger.fatal(f"bad parameter: {_one_line(exc)}")
        status = 2
    except Exception:
        # the context was shut down from outside while a callback was publishing (rcl then
        # raises "publisher's context is invalid" or fails to build the wait set): a clean exit
        if rclpy.ok():
            raise
        status = interrupted
    finally:
        if node is not None:
            try:
                node.destroy_node()
            except Exception:
                pass
        rclpy.try_shutdown()
        ignore_signals()
    return status
