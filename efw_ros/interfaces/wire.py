"""What the efw_ros messages carry, as plain values, and the decoders of received messages.

- Time: integer nanoseconds; a ROS stamp (anything with ``sec``, ``nanosec``) -> ``stamp_ns``.
- Servo segment on ``servo/segment``: std_msgs/Float64MultiArray with ``layout.dim[0].label`` =
  ``SEGMENT_LABEL`` (version 2: ``efw_segment_v2:`` and the field names), ``size`` 17 and ``data``
  in ``SEGMENT_FIELDS`` order (``segment_values``, ``decode_segment``): the start time, the time
  the servo issued the segment (later pieces of a trajectory are issued ahead of their start),
  the command γ_in(τ) = offset + Σ c_k τ^k + amplitude·sin(2πf·τ + phase) with c1..c5 (polynomial
  trajectory pieces), the servo and its initial state. Times are split into (sec, nanosec) so
  they stay exact in float64. Version 1 (``SEGMENT_V1_LABEL``: the bare field names, 10 values,
  sine/hold only, no issue time; written before trajectories) is still decoded, so bags recorded
  before analyse.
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
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from ..core.errors import InputError
from ..core.scenario import NS_PER_S
from ..core.servo import MAX_DEGREE, FlapCommand, Servo
from .topics import POINTS, SEGMENT

#: version 1 (sine/hold only), decoded for bags recorded before version 2
SEGMENT_V1_FIELDS = ("t0_sec", "t0_nanosec", "offset", "amplitude", "frequency_hz", "phase",
                     "zeta_c", "omega_c", "gamma0", "gamma_dot0")
SEGMENT_V1_LABEL = ",".join(SEGMENT_V1_FIELDS)
#: version 2 (written): polynomial coefficients c1..c5 and the issue time added
SEGMENT_FIELDS = ("t0_sec", "t0_nanosec", "issued_sec", "issued_nanosec", "offset", "c1", "c2", "c3", "c4", "c5",
                  "amplitude", "frequency_hz", "phase", "zeta_c", "omega_c", "gamma0", "gamma_dot0")
SEGMENT_VERSION_PREFIX = "efw_segment_v2:"
SEGMENT_LABEL = SEGMENT_VERSION_PREFIX + ",".join(SEGMENT_FIELDS)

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
    starting from flap angle ``gamma0`` [rad] and rate ``gamma_dot0`` [rad/s]. ``issued_ns``: the
    servo's clock when it published the segment (t0 for a command taking effect at once, earlier
    for the scheduled pieces of a trajectory; None in version 1); not part of equality (two
    publications of one segment are equal)."""

    t0_ns: int
    command: FlapCommand
    servo: Servo
    gamma0: float
    gamma_dot0: float
    issued_ns: Optional[int] = field(default=None, compare=False)


def _split(field_name: str, t) -> list:
    t = int(t)
    if t < 0:
        raise InputError(field_name, f"must be >= 0, got {t}")
    return [float(t // NS_PER_S), float(t % NS_PER_S)]


def _join(name: str, sec: float, nsec: float) -> int:
    if (sec < 0 or sec != int(sec) or not 0 <= nsec < NS_PER_S or nsec != int(nsec)
            or int(sec) * NS_PER_S + int(nsec) > MAX_NS):
        raise InputError(f"{SEGMENT}.{name}", f"{name}_sec={sec}, {name}_nanosec={nsec} is not a valid time "
                                              f"(0 to {MAX_NS} ns)")
    return int(sec) * NS_PER_S + int(nsec)


def segment_values(segment, issued_ns: Optional[int] = None) -> list:
    """The 17 float64 values (version 2, ``SEGMENT_FIELDS`` order) of a segment (any object with
    t0_ns, command, servo, gamma0, gamma_dot0: a timeline Segment or a ServoSegment). The issue
    time is ``issued_ns``, else the segment's own ``issued_ns``, else its t0."""
    t0 = int(segment.t0_ns)
    if issued_ns is None:
        issued_ns = getattr(segment, "issued_ns", None)
    issued = t0 if issued_ns is None else int(issued_ns)
    c, s = segment.command, segment.servo
    coeffs = list(c.coefficients) + [0.0] * (MAX_DEGREE - len(c.coefficients))
    return (_split("t0_ns", t0) + _split("issued_ns", issued) + [float(c.offset)] + [float(x) for x in coeffs]
            + [float(c.amplitude), float(c.frequency_hz), float(c.phase), float(s.zeta_c), float(s.omega_c),
               float(segment.gamma0), float(segment.gamma_dot0)])


def segment_from_values(values: Sequence[float], fields: Sequence[str] = SEGMENT_FIELDS) -> ServoSegment:
    """Inverse of ``segment_values`` (``fields``: ``SEGMENT_FIELDS``, or ``SEGMENT_V1_FIELDS`` for a
    version-1 segment); InputError names the bad field."""
    v = [float(x) for x in (values.tolist() if isinstance(values, np.ndarray) else values)]
    if len(v) != len(fields):
        raise InputError(SEGMENT, f"expected {len(fields)} values, got {len(v)}")
    if not all(map(math.isfinite, v)):
        name, x = next((name, x) for name, x in zip(fields, v) if not math.isfinite(x))
        raise InputError(f"{SEGMENT}.{name}", f"must be finite, got {x}")
    d = dict(zip(fields, v))
    t0 = _join("t0", d["t0_sec"], d["t0_nanosec"])
    issued = _join("issued", d["issued_sec"], d["issued_nanosec"]) if "issued_sec" in d else None
    coeffs = tuple(d.get(f"c{k}", 0.0) for k in range(1, MAX_DEGREE + 1))
    try:
        cmd = FlapCommand(offset=d["offset"], amplitude=d["amplitude"], frequency_hz=d["frequency_hz"],
                          phase=d["phase"], coefficients=coeffs)
        servo = Servo(zeta_c=d["zeta_c"], omega_c=d["omega_c"])
    except InputError as exc:
        raise InputError(f"{SEGMENT}.{exc.field}", str(exc).split(": ", 1)[-1]) from None
    return ServoSegment(t0_ns=t0, command=cmd, servo=servo, gamma0=d["gamma0"], gamma_dot0=d["gamma_dot0"],
                        issued_ns=issued)


_LAYOUTS = {SEGMENT_LABEL: SEGMENT_FIELDS, SEGMENT_V1_LABEL: SEGMENT_V1_FIELDS}


def decode_segment(msg) -> ServoSegment:
    """ServoSegment of a ``servo/segment`` message, version 2 or 1 (told by the layout label); a
    foreign layout raises InputError."""
    dims = list(msg.layout.dim)
    fields = _LAYOUTS.get(dims[0].label) if len(dims) == 1 else None
    if fields is None or int(dims[0].size) != len(fields):
        got = [(d.label, int(d.size)) for d in dims]
        raise InputError(SEGMENT, f"layout.dim must be [({SEGMENT_LABEL!r}, {len(SEGMENT_FIELDS)})] (or version 1 "
                                  f"[({SEGMENT_V1_LABEL!r}, {len(SEGMENT_V1_FIELDS)})]), got {got}")
    off = int(msg.layout.data_offset)
    return segment_from_values(list(msg.data)[off:off + len(fields)], fields)


# -- joint trajectory --------------------------------------------------------------------------
@dataclass(frozen=True)
class JointTrajectoryCommand:
    """The flap joint's part of a trajectory_msgs/JointTrajectory: ``stamp_ns`` (header.stamp,
    0: start at arrival), per point ``time_from_start`` [s] and ``positions`` [rad],
    ``velocities`` [rad/s] and ``accelerations`` [rad/s²] (None when the points carry none).
    The values are as received; ``trajectory.trajectory_pieces`` validates them."""

    stamp_ns: int
    time_from_start: tuple
    positions: tuple
    velocities: Optional[tuple]
    accelerations: Optional[tuple]


def decode_joint_trajectory(msg, joint_name: str, max_points: int) -> JointTrajectoryCommand:
    """The entry of ``joint_name`` in a JointTrajectory (rclpy or rosbags message). InputError
    when ``joint_names`` lacks it (or has it twice), there are no points or more than
    ``max_points``, a point's positions/velocities/accelerations do not have one value per joint
    (velocities and accelerations may be empty, for every point or none), or a time is not a
    valid Duration. Other joints are ignored."""
    names = [str(n) for n in msg.joint_names]
    if names.count(joint_name) != 1:
        raise InputError("joint_names", f"must contain {joint_name!r} once, got {names}")
    j, n_j = names.index(joint_name), len(names)
    points = list(msg.points)
    if not points:
        raise InputError("points", "a trajectory needs at least one point")
    if len(points) > max_points:
        raise InputError("points", f"{len(points)} points, more than max_trajectory_points = {max_points}")
    times, pos, vel, acc = [], [], [], []
    given = {}
    for i, pt in enumerate(points):
        p, v, a = list(pt.positions), list(pt.velocities), list(pt.accelerations)
        if len(p) != n_j:
            raise InputError(f"points[{i}].positions", f"{len(p)} values for {n_j} joint names")
        for name, arr, store in (("velocities", v, vel), ("accelerations", a, acc)):
            if len(arr) not in (0, n_j):
                raise InputError(f"points[{i}].{name}", f"{len(arr)} values for {n_j} joint names (or none)")
            if given.setdefault(name, bool(arr)) != bool(arr):
                raise InputError(f"points[{i}].{name}", "given for some points only: all points or none")
            if arr:
                store.append(float(arr[j]))
        d = pt.time_from_start
        sec, nsec = int(d.sec), int(d.nanosec)
        if not 0 <= nsec < NS_PER_S:
            raise InputError(f"points[{i}].time_from_start", f"nanosec {nsec} out of [0, 1e9)")
        times.append((sec * NS_PER_S + nsec) * 1e-9)
        pos.append(float(p[j]))
    return JointTrajectoryCommand(stamp_ns(msg.header.stamp), tuple(times), tuple(pos),
                                  tuple(vel) if vel else None, tuple(acc) if acc else None)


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
