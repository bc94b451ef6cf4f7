"""``run_node``: what every efw_ros executable does around its node: initialise rclpy, build the
node, spin (or run a body), exit 0 on SIGINT/SIGTERM and 2 with one clear FATAL line on bad
parameters or ROS arguments, and shut down cleanly."""
from __future__ import annotations

import sys
from typing import Callable, Optional, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException

from ..core.errors import InputError


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def run_node(make_node: Callable[[], object], name: str, args: Optional[Sequence[str]] = None, *,
             body: Optional[Callable[[object], int]] = None, interrupted: int = 0) -> int:
    """Initialise rclpy, build the node, run it and shut down cleanly.

    ``body(node) -> status`` runs the node (default: spin until SIGINT/SIGTERM, status 0).
    Returns ``interrupted`` after a signal or an external shutdown, 2 after bad parameters or
    ROS arguments (a malformed parameter file, a missing modes file, a value out of range),
    logged as one FATAL line naming the parameter."""
    logger = rclpy.logging.get_logger(name)
    try:
        rclpy.init(args=list(sys.argv if args is None else args))
    except Exception as exc:  # rcl rejects the arguments (e.g. a malformed --params-file)
        logger.fatal(f"bad ROS arguments: {_one_line(exc)}")
        return 2
    node = None
    status = 0
    try:
        node = make_node()
        if body is None:
            rclpy.spin(node)
        else:
            status = body(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        status = interrupted
    except (InputError, ParameterException, FileNotFoundError) as exc:
        logger.fatal(f"bad parameter: {_one_line(exc)}")
        status = 2
    except Exception:
        # a signal shut the context down while a callback was publishing (rcl then raises
        # "publisher's context is invalid" or fails to build the wait set): a clean exit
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
    return status
