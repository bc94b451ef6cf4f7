"""What the efw_ros messages carry, as plain values, and the decoders of received messages.

- Time: integer nanoseconds; a ROS stamp (anything with ``sec``, ``nanosec``) -> ``stamp_ns``.
- Servo segment on ``servo/segment``: std_msgs/Float64MultiArray with ``layout.dim[0].label`` =
  ``SEGMENT_LABEL``, ``size`` 10 and ``data`` in ``SEGMENT_FIELDS`` order (``segment_values``,
  ``decode_segment``). The start time is split into (sec, nanosec) so it stays exact in float64.
- Joint states on ``joint_states``: sensor_msgs/JointState, the flap joint named ``FLAP_JOINT``
  unless servo_node's ``joint_name`` says otherwise (position γ, velocity γ̇).
- Wing points: sensor_msgs/PointCloud2 with float32 fields ``POINT_FIELD_NAMES`` (x, y, z, w) at
  offsets 0, 4, 8, 12, point_step 16, height 1, width = number of nodes in the model's node
  order, little-endian, dense (``cloud_array``).
- Hinge wrench: geometry_msgs/WrenchStamped, force and torque the hinge applies on the wing
  (``wrench_array``: [F_x, F_y, F_z, M_x, M_y, M_z]).

The decoders only read attributes, so they accept rclpy messages and those ``rosbags``
deserialises alike: the nodes and the bag analysis decode with the same code. Building rclpy
messages is ``efw_ros.ros.messages``. No ROS import here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..core.errors import InputError
from ..core.scenario import NS_PER_S
from ..core.servo import FlapCommand, Servo
from .topics import POINTS, SEGMENT

SEGMENT_FIELDS = ("t0_sec", "t0_nanosec", "offset", "amplitude", "frequency_hz", "phase",
                  "zeta_c", "omega_c", "gamma0", "gamma_dot0")
SEGMENT_LABEL = ",".join(SEGMENT_FIELDS)

#: JointState name of the flap joint (servo_node's default ``joint_name``)
FLAP_JOINT = "flap"

POINT_FIELD_NAMES = ("x", "y", "z", "w")
POINT_OFFSETS = (0, 4, 8, 12)
POINT_STEP = 16

#: the latest time a segment may start [ns]: the nodes' time arithmetic is int64
MAX_NS = 2 ** 63 - 1


# -- time --------------------------------------------------------------------------------------
def stamp_ns(stamp) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time (or anything with sec, nanosec)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


# -- servo segment -----------------------------------------------------------------------------
@dataclass(frozen=True)
class ServoSegment:
    """What ``servo/segment`` carries: from ``t0_ns`` the servo (Eq. 17) follows ``command``,
    starting from flap angle ``gamma0`` [rad] and rate ``gamma_dot0`` [rad/s]."""

    t0_ns: int
    command: FlapCommand
    servo: Servo
    gamma0: float
    gamma_dot0: float


def segment_values(segment) -> list:
    """The 10 float64 values of a segment (any object with t0_ns, command, servo, gamma0,
    gamma_dot0: a timeline Segment or a ServoSegment), in ``SEGMENT_FIELDS`` order."""
    t0 = int(segment.t0_ns)
    if t0 < 0:
        raise InputError("t0_ns", f"must be >= 0, got {t0}")
    c, s = segment.command, segment.servo
    if c.coefficients:
        raise InputError("command", "a polynomial command has no encoding in this segment layout (sine/hold only)")
    return [float(t0 // NS_PER_S), float(t0 % NS_PER_S), float(c.offset), float(c.amplitude),
            float(c.frequency_hz), float(c.phase), float(s.zeta_c), float(s.omega_c),
            float(segment.gamma0), float(segment.gamma_dot0)]


def segment_from_values(values: Sequence[float]) -> ServoSegment:
    """Inverse of ``segment_values``; InputError names the bad field."""
    v = [float(x) for x in values]
    if len(v) != len(SEGMENT_FIELDS):
        raise InputError(SEGMENT, f"expected {len(SEGMENT_FIELDS)} values, got {len(v)}")
    for name, x in zip(SEGMENT_FIELDS, v):
        if not math.isfinite(x):
            raise InputError(f"{SEGMENT}.{name}", f"must be finite, got {x}")
    sec, nsec = v[0], v[1]
    if (sec < 0 or sec != int(sec) or not 0 <= nsec < NS_PER_S or nsec != int(nsec)
            or int(sec) * NS_PER_S + int(nsec) > MAX_NS):
        raise InputError(f"{SEGMENT}.t0", f"t0_sec={sec}, t0_nanosec={nsec} is not a valid time (0 to {MAX_NS} ns)")
    return ServoSegment(t0_ns=int(sec) * NS_PER_S + int(nsec),
                        command=FlapCommand(offset=v[2], amplitude=v[3], frequency_hz=v[4], phase=v[5]),
                        servo=Servo(zeta_c=v[6], omega_c=v[7]), gamma0=v[8], gamma_dot0=v[9])


def decode_segment(msg) -> ServoSegment:
    """ServoSegment of a ``servo/segment`` message; a foreign layout raises InputError."""
    dims = list(msg.layout.dim)
    if len(dims) != 1 or dims[0].label != SEGMENT_LABEL or int(dims[0].size) != len(SEGMENT_FIELDS):
        got = [(d.label, int(d.size)) for d in dims]
        raise InputError(SEGMENT, f"layout.dim must be [({SEGMENT_LABEL!r}, 10)], got {got}")
    off = int(msg.layout.data_offset)
    return segment_from_values(list(msg.data)[off:off + len(SEGMENT_FIELDS)])


# -- point cloud -------------------------------------------------------------------------------
def cloud_array(msg) -> np.ndarray:
    """(n, 4) float64 array of x, y, z, w from a PointCloud2 in the layout above (module docstring)."""
    names = [f.name for f in msg.fields]
    offsets = [int(f.offset) for f in msg.fields]
    if names != list(POINT_FIELD_NAMES) or offsets != list(POINT_OFFSETS) or int(msg.point_step) != POINT_STEP:
        raise InputError(POINTS, f"unexpected layout: fields {list(zip(names, offsets))}, "
                                        f"point_step {msg.point_step}")
    order = ">" if msg.is_bigendian else "<"
    raw = bytes(msg.data) if not isinstance(msg.data, np.ndarray) else msg.data.tobytes()
    a = np.frombuffer(raw, dtype=order + "f4").reshape(int(msg.height) * int(msg.width), 4)
    return a.astype(np.float64)


# -- hinge wrench ------------------------------------------------------------------------------
def wrench_array(msg) -> np.ndarray:
    """[F_x, F_y, F_z, M_x, M_y, M_z] of a geometry_msgs/WrenchStamped (or Wrench)."""
    w = getattr(msg, "wrench", msg)
    f, m = w.force, w.torque
    return np.array([f.x, f.y, f.z, m.x, m.y, m.z], dtype=np.float64)
