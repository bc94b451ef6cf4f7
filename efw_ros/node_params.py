"""What every efw_ros node shares: declared parameters with descriptors, the QoS profiles of the
segment and output topics, the publication grid (``SampleGrid``), and ``run_node`` (start, spin, clean exit on SIGINT/SIGTERM, exit
status 2 with one clear logged line on bad parameters)."""
from __future__ import annotations

import math
import sys
from typing import Callable, Optional, Sequence

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.executors import ExternalShutdownException
from rclpy.exceptions import ParameterException
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

from .core.errors import InputError

__all__ = ["declare", "segment_qos", "segment_subscription_qos", "output_qos", "run_node",
           "SampleGrid", "sample_grid", "HISTORY"]

#: segments each node's Timeline keeps (servo_node and wing_node alike): late samples (0.25 s of
#: SampleGrid catch-up) and a clock jump back are evaluated from them
HISTORY = 512

_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}


def declare(node, name: str, default, description: str, *, low=None, high=None,
            read_only: bool = False, array_of=None):
    """Declare parameter ``name`` with a descriptor (description, type, inclusive range
    [low, high] for numbers, read_only for restart-only parameters) and return its value.
    ``array_of`` = float/int/str declares an array parameter of that element type."""
    if array_of is not None:
        ptype = {float: ParameterType.PARAMETER_DOUBLE_ARRAY, int: ParameterType.PARAMETER_INTEGER_ARRAY,
                 str: ParameterType.PARAMETER_STRING_ARRAY}[array_of]
    else:
        ptype = _TYPES[type(default)]
    d = ParameterDescriptor(name=name, type=ptype, description=description, read_only=read_only)
    if low is not None or high is not None:
        if ptype in (ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_DOUBLE_ARRAY):
            d.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
        else:
            d.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=0)]
        d.additional_constraints = f"in [{low}, {high}]"
    return node.declare_parameter(name, default, d).value


#: keep-last depth of the servo/segment writer: a reader lagging by fewer segments loses none
#: (with depth 1 a reader that has not acknowledged a segment before the next one, 1 ms later
#: at 1 kHz commands, lost it); a late joiner receives the last SEGMENT_HISTORY segments
SEGMENT_HISTORY = 1000


def segment_qos() -> QoSProfile:
    """``servo/segment``: reliable, transient-local, keep last ``SEGMENT_HISTORY`` (late
    subscribers get the recent segments, the one in force last)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SEGMENT_HISTORY, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def segment_subscription_qos(depth: int = 50) -> QoSProfile:
    """Subscriber side of ``servo/segment``: compatible with ``segment_qos``, with a deeper
    reader queue so a burst of segments waits instead of being overwritten."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def output_qos(kind: str = "reliable") -> QoSProfile:
    """Periodic outputs: 'reliable' (reliable, volatile, keep last 100: a subscriber that lags
    for up to 100 samples loses none) or 'sensor_data' (best effort, keep last 5: rclpy's
    qos_profile_sensor_data)."""
    if kind == "reliable":
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    if kind == "sensor_data":
        return qos_profile_sensor_data
    raise InputError("points_qos", f"expected 'reliable' or 'sensor_data', got {kind!r}")


class SampleGrid:
    """Publication times on a fixed grid t_k = anchor + k·period [integer ns of the node clock].

    ``due(now)`` returns the grid times in (last published, now], at most ``max_burst`` (the
    newest): a timer callback that comes late (a busy CPU) publishes the samples it missed, each
    the exact closed form at its own stamp, so the stamps keep the nominal rate."""

    def __init__(self, rate_hz: float, anchor_ns: int, max_burst: int):
        self.period_ns = max(1, int(round(1e9 / rate_hz)))
        self.max_burst = max(1, int(max_burst))
        self.restart(anchor_ns)

    def restart(self, anchor_ns: int) -> None:
        """Start the grid afresh at ``anchor_ns`` (after the clock jumped back)."""
        self.anchor_ns = int(anchor_ns)
        self.last_ns = None

    def due(self, now_ns: int) -> list:
        if now_ns < self.anchor_ns:
            return []
        p = self.period_ns
        newest = self.anchor_ns + (now_ns - self.anchor_ns) // p * p
        first = newest if self.last_ns is None else max(self.last_ns + p, newest - (self.max_burst - 1) * p)
        if first > newest:
            return []
        self.last_ns = newest
        return list(range(first, newest + 1, p))


def sample_grid(node, rate_hz: float, catch_up_s: float = 0.25) -> SampleGrid:
    """A SampleGrid at ``rate_hz`` anchored just before now (the node's timer starts now), catching
    up at most ``catch_up_s`` of missed samples."""
    now = int(node.get_clock().now().nanoseconds)
    return SampleGrid(rate_hz, max(0, now - 50_000), max(1, int(math.ceil(catch_up_s * rate_hz))))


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
