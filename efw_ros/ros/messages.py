"""Standard ROS 2 messages built from the core's values (the only place they are built). What
they carry, and the decoders of received messages, are ``efw_ros.interfaces.wire``.

- ``time_msg``: builtin_interfaces/Time of integer nanoseconds.
- ``encode_segment``: the std_msgs/Float64MultiArray of a segment on ``servo/segment``.
- ``joint_state``: sensor_msgs/JointState with name, position, velocity, effort empty.
- ``point_cloud``: sensor_msgs/PointCloud2 of the deformed wing (x, y, z, w float32 per node);
  ``data`` is the bytes of a float32 (n, 4) array.
"""
from __future__ import annotations

import array
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState, PointCloud2, PointField
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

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
def encode_segment(segment):
    """std_msgs/Float64MultiArray of a segment (encoding: ``efw_ros.interfaces.wire``)."""
    n = len(SEGMENT_FIELDS)
    msg = Float64MultiArray(layout=MultiArrayLayout(
        dim=[MultiArrayDimension(label=SEGMENT_LABEL, size=n, stride=n)], data_offset=0))
    msg.data = array.array("d", segment_values(segment))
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
