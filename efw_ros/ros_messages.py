"""Conversions between the core's values and standard ROS 2 messages (the only place they live).

- Time: integer nanoseconds <-> builtin_interfaces/Time (``time_msg``, ``stamp_ns``).
- Servo segment on ``servo/segment``: std_msgs/Float64MultiArray with ``layout.dim[0].label`` =
  ``SEGMENT_LABEL``, ``size`` 10 and ``data`` in that order (``encode_segment``/``decode_segment``).
  The start time is split into (sec, nanosec) so it stays exact in float64.
- Joint states: sensor_msgs/JointState with name, position, velocity, effort empty (``joint_state``).
- Wing points: sensor_msgs/PointCloud2 with float32 fields x, y, z, w at offsets 0, 4, 8, 12,
  point_step 16, height 1, width = number of nodes in the model's node order, little-endian,
  dense; ``data`` is the bytes of a float32 (n, 4) array (``point_cloud``/``cloud_array``).

Message classes are imported when first needed, and the decoders only read attributes, so they
also accept messages deserialised by ``rosbags``.
"""
from __future__ import annotations

import array
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .errors import InputError
from .servo import FlapCommand, Servo

NS_PER_S = 1_000_000_000

SEGMENT_FIELDS = ("t0_sec", "t0_nanosec", "offset", "amplitude", "frequency_hz", "phase",
                  "zeta_c", "omega_c", "gamma0", "gamma_dot0")
SEGMENT_LABEL = ",".join(SEGMENT_FIELDS)

POINT_FIELD_NAMES = ("x", "y", "z", "w")
POINT_STEP = 16


# -- time --------------------------------------------------------------------------------------
def time_msg(t_ns: int):
    """builtin_interfaces/Time of an integer nanosecond time (t_ns >= 0)."""
    from builtin_interfaces.msg import Time
    t = int(t_ns)
    if t < 0:
        raise InputError("stamp", f"ROS time must be >= 0 ns, got {t}")
    return Time(sec=t // NS_PER_S, nanosec=t % NS_PER_S)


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
        raise InputError("servo/segment", f"expected {len(SEGMENT_FIELDS)} values, got {len(v)}")
    for name, x in zip(SEGMENT_FIELDS, v):
        if not math.isfinite(x):
            raise InputError(f"servo/segment.{name}", f"must be finite, got {x}")
    sec, nsec = v[0], v[1]
    if sec < 0 or sec != int(sec) or not 0 <= nsec < NS_PER_S or nsec != int(nsec):
        raise InputError("servo/segment.t0", f"t0_sec={sec}, t0_nanosec={nsec} is not a valid time")
    return ServoSegment(t0_ns=int(sec) * NS_PER_S + int(nsec),
                        command=FlapCommand(offset=v[2], amplitude=v[3], frequency_hz=v[4], phase=v[5]),
                        servo=Servo(zeta_c=v[6], omega_c=v[7]), gamma0=v[8], gamma_dot0=v[9])


def encode_segment(segment):
    """std_msgs/Float64MultiArray of a segment (see the module docstring)."""
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout
    n = len(SEGMENT_FIELDS)
    msg = Float64MultiArray(layout=MultiArrayLayout(
        dim=[MultiArrayDimension(label=SEGMENT_LABEL, size=n, stride=n)], data_offset=0))
    msg.data = array.array("d", segment_values(segment))
    return msg


def decode_segment(msg) -> ServoSegment:
    """ServoSegment of a ``servo/segment`` message; a foreign layout raises InputError."""
    dims = list(msg.layout.dim)
    if len(dims) != 1 or dims[0].label != SEGMENT_LABEL or int(dims[0].size) != len(SEGMENT_FIELDS):
        got = [(d.label, int(d.size)) for d in dims]
        raise InputError("servo/segment", f"layout.dim must be [({SEGMENT_LABEL!r}, 10)], got {got}")
    off = int(msg.layout.data_offset)
    return segment_from_values(list(msg.data)[off:off + len(SEGMENT_FIELDS)])


# -- joint states ------------------------------------------------------------------------------
def joint_state(t_ns: int, names: Sequence[str], position, velocity, frame_id: str = ""):
    """sensor_msgs/JointState stamped ``t_ns`` with the given names, positions and velocities
    (effort empty)."""
    from sensor_msgs.msg import JointState
    msg = JointState()
    msg.header.stamp = time_msg(t_ns)
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = array.array("d", np.asarray(position, dtype=np.float64).ravel().tobytes())
    msg.velocity = array.array("d", np.asarray(velocity, dtype=np.float64).ravel().tobytes())
    return msg


# -- point cloud -------------------------------------------------------------------------------
_FIELDS_CACHE = []


def _point_fields():
    if not _FIELDS_CACHE:
        from sensor_msgs.msg import PointField
        _FIELDS_CACHE.extend(PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                             for i, n in enumerate(POINT_FIELD_NAMES))
    return _FIELDS_CACHE


def point_cloud(t_ns: int, frame_id: str, xyz, w):
    """sensor_msgs/PointCloud2 of n points: positions ``xyz`` (n, 3) [m] and the elastic
    displacement ``w`` (n,) [m], as float32 x, y, z, w (layout in the module docstring)."""
    from sensor_msgs.msg import PointCloud2
    xyz = np.asarray(xyz)
    n = xyz.shape[0]
    if xyz.shape != (n, 3) or np.shape(w) != (n,):
        raise InputError("points", f"expected xyz (n, 3) and w (n,), got {xyz.shape} and {np.shape(w)}")
    buf = np.empty((n, 4), dtype="<f4")
    buf[:, :3] = xyz
    buf[:, 3] = w
    msg = PointCloud2()
    msg.header.stamp = time_msg(t_ns)
    msg.header.frame_id = frame_id
    msg.height = 1
    msg.width = n
    msg.fields = _point_fields()
    msg.is_bigendian = False
    msg.point_step = POINT_STEP
    msg.row_step = POINT_STEP * n
    data = array.array("B")
    data.frombytes(memoryview(buf).cast("B"))   # one copy (buf.tobytes() would add a second)
    msg.data = data
    msg.is_dense = True
    return msg


def cloud_array(msg) -> np.ndarray:
    """(n, 4) float64 array of x, y, z, w from a PointCloud2 in the layout of ``point_cloud``."""
    names = [f.name for f in msg.fields]
    offsets = [int(f.offset) for f in msg.fields]
    if names != list(POINT_FIELD_NAMES) or offsets != [0, 4, 8, 12] or int(msg.point_step) != POINT_STEP:
        raise InputError("wing/points", f"unexpected layout: fields {list(zip(names, offsets))}, "
                                        f"point_step {msg.point_step}")
    order = ">" if msg.is_bigendian else "<"
    raw = bytes(msg.data) if not isinstance(msg.data, np.ndarray) else msg.data.tobytes()
    a = np.frombuffer(raw, dtype=order + "f4").reshape(int(msg.height) * int(msg.width), 4)
    return a.astype(np.float64)

