"""Standard ROS 2 messages built from the core's values (the only place they are built). What
they carry, and the decoders of received messages, are ``efw_ros.interfaces.wire``.

- ``time_msg``: builtin_interfaces/Time of integer nanoseconds.
- ``encode_segment``: the std_msgs/Float64MultiArray of a segment on ``servo/segment``
  (``segment_message`` of its values).
- ``joint_state``: sensor_msgs/JointState with name, position, velocity, effort empty.
- ``joint_trajectory``: trajectory_msgs/JointTrajectory of one joint's points (a ``Trajectory``).
- ``point_cloud``: sensor_msgs/PointCloud2 of the deformed wing (x, y, z, w float32 per node);
  ``data`` is the bytes of a float32 (n, 4) array.
- ``wrench_stamped``: geometry_msgs/WrenchStamped of the six hinge-load components.
- ``triangle_marker``: visualization_msgs/Marker TRIANGLE_LIST with per-vertex colours (``wing/mesh``).
- ``diagnostic_array``: diagnostic_msgs/DiagnosticArray with one status (``/diagnostics``).

These build each message the normal way, field by field. The nodes publish the messages of every
sample from pre-serialised templates made from these (``efw_ros.ros.serialized``).
"""
from __future__ import annotations

import array
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, WrenchStamped
from sensor_msgs.msg import JointState, PointCloud2, PointField
from std_msgs.msg import ColorRGBA, Float64MultiArray, MultiArrayDimension, MultiArrayLayout
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker

from ..core.errors import InputError
from ..core.scenario import NS_PER_S
from ..interfaces.wire import POINT_FIELD_NAMES, POINT_OFFSETS, POINT_STEP, SEGMENT_FIELDS, SEGMENT_LABEL, segment_values


# -- time --------------------------------------------------------------------------------------
def time_msg(t_ns: int):
    """builtin_interfaces/Time of an integer nanosecond time (t_ns >= 0)."""
    t = int(t_ns)
    if t < 0:
        raise InputError("stamp", f"ROS time must be >= 0 ns, got {t}")
    return Time(sec=t // NS_PER_S, nanosec=t % NS_PER_S)


# -- servo segment -----------------------------------------------------------------------------
def encode_segment(segment, issued_ns=None):
    """std_msgs/Float64MultiArray of a segment, version 2 (encoding: ``efw_ros.interfaces.wire``;
    ``issued_ns``: the publishing clock's time, default the segment's own or its t0):
    ``segment_message`` of its values."""
    return segment_message(segment_values(segment, issued_ns))


def segment_message(values):
    """std_msgs/Float64MultiArray of a segment's ``SEGMENT_FIELDS`` values (``wire.segment_values``)."""
    n = len(SEGMENT_FIELDS)
    msg = Float64MultiArray(layout=MultiArrayLayout(
        dim=[MultiArrayDimension(label=SEGMENT_LABEL, size=n, stride=n)], data_offset=0))
    msg.data = array.array("d", np.asarray(values, dtype=np.float64).tobytes())
    if len(msg.data) != n:
        raise InputError("segment", f"expected {n} values, got {len(msg.data)}")
    return msg


# -- joint states ------------------------------------------------------------------------------
def joint_state(t_ns: int, names: Sequence[str], position, velocity, frame_id: str = ""):
    """sensor_msgs/JointState stamped ``t_ns`` with the given names, positions and velocities
    (effort empty)."""
    msg = JointState()
    msg.header.stamp = time_msg(t_ns)
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = array.array("d", np.asarray(position, dtype=np.float64).ravel().tobytes())
    msg.velocity = array.array("d", np.asarray(velocity, dtype=np.float64).ravel().tobytes())
    return msg


# -- joint trajectory --------------------------------------------------------------------------
def joint_trajectory(joint_name: str, trajectory, stamp_ns: int = 0):
    """trajectory_msgs/JointTrajectory of ``trajectory`` (a ``core.trajectory.Trajectory``) for the
    one joint ``joint_name``, ``header.stamp`` = ``stamp_ns`` (0: start at arrival); each
    time_from_start rounded to integer ns."""
    msg = JointTrajectory()
    msg.header.stamp = time_msg(stamp_ns)
    msg.joint_names = [joint_name]
    vel, acc = trajectory.velocities, trajectory.accelerations
    for i, (t, p) in enumerate(zip(trajectory.time_from_start, trajectory.positions)):
        pt = JointTrajectoryPoint(positions=[float(p)])
        if vel is not None:
            pt.velocities = [float(vel[i])]
        if acc is not None:
            pt.accelerations = [float(acc[i])]
        ns = int(round(t * NS_PER_S))
        pt.time_from_start = Duration(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)
        msg.points.append(pt)
    return msg


# -- point cloud -------------------------------------------------------------------------------
POINT_FIELDS = [PointField(name=n, offset=o, datatype=PointField.FLOAT32, count=1)
                for n, o in zip(POINT_FIELD_NAMES, POINT_OFFSETS)]


def point_cloud(t_ns: int, frame_id: str, xyz, w):
    """sensor_msgs/PointCloud2 of n points: positions ``xyz`` (n, 3) [m] and the elastic
    displacement ``w`` (n,) [m], as float32 x, y, z, w (layout: ``efw_ros.interfaces.wire``)."""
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
    msg.fields = POINT_FIELDS
    msg.is_bigendian = False
    msg.point_step = POINT_STEP
    msg.row_step = POINT_STEP * n
    data = array.array("B")
    data.frombytes(memoryview(buf).cast("B"))   # one copy (buf.tobytes() would add a second)
    msg.data = data
    msg.is_dense = True
    return msg


# -- hinge wrench ------------------------------------------------------------------------------
def wrench_stamped(t_ns: int, frame_id: str, wrench):
    """geometry_msgs/WrenchStamped of ``wrench`` = [F_x, F_y, F_z, M_x, M_y, M_z] [N, N·m]
    (``core.hinge.HingeLoads.wrench``: the hinge's wrench on the wing, about the hinge point)."""
    v = [float(x) for x in np.asarray(wrench, dtype=np.float64).ravel()]
    if len(v) != 6:
        raise InputError("wrench", f"expected 6 components, got {len(v)}")
    msg = WrenchStamped()
    msg.header.stamp = time_msg(t_ns)
    msg.header.frame_id = frame_id
    f, m = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, m.x, m.y, m.z = v
    return msg


# -- surface marker ----------------------------------------------------------------------------
def triangle_marker(t_ns: int, frame_id: str, vertices, colors, ns: str = "wing", marker_id: int = 0):
    """visualization_msgs/Marker TRIANGLE_LIST: ``vertices`` (3k, 3) [m] (three per triangle) and
    per-vertex ``colors`` (3k, 4) RGBA in [0, 1]; identity pose, scale 1, opaque white
    ``color`` (per-vertex colours take its place), never expires."""
    v = np.asarray(vertices, dtype=np.float64)
    c = np.asarray(colors, dtype=np.float32)
    if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] % 3 or c.shape != (v.shape[0], 4):
        raise InputError("vertices", f"expected vertices (3k, 3) and colors (3k, 4), got {v.shape} and {c.shape}")
    msg = Marker()
    msg.header.stamp = time_msg(t_ns)
    msg.header.frame_id = frame_id
    msg.ns = ns
    msg.id = int(marker_id)
    msg.type = Marker.TRIANGLE_LIST
    msg.action = Marker.ADD
    msg.pose.orientation.w = 1.0
    msg.scale.x = msg.scale.y = msg.scale.z = 1.0
    msg.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
    msg.points = [Point(x=x, y=y, z=z) for x, y, z in v.tolist()]
    msg.colors = [ColorRGBA(r=r, g=g, b=b, a=a) for r, g, b, a in c.tolist()]
    return msg


# -- diagnostics -------------------------------------------------------------------------------
def diagnostic_array(t_ns: int, name: str, hardware_id: str, level: int, message: str, values):
    """diagnostic_msgs/DiagnosticArray with one DiagnosticStatus: ``level`` (0 OK, 1 WARN, 2 ERROR),
    ``values`` a sequence of (key, value) shown as strings."""
    status = DiagnosticStatus(level=bytes([int(level)]), name=name, message=message, hardware_id=hardware_id,
                              values=[KeyValue(key=str(k), value=str(v)) for k, v in values])
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = time_msg(t_ns)
    return msg
