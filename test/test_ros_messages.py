"""Message conversions (ros.messages, interfaces.wire) and the publication grid against literal
values, rclpy's serialisation and the rosbags decoder."""
import math

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState, PointCloud2, PointField
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from efw_ros.core.errors import InputError
from efw_ros.core.servo import FlapCommand, Servo
from efw_ros.interfaces.wire import (
    SEGMENT_LABEL,
    SEGMENT_V1_FIELDS,
    ServoSegment,
    cloud_array,
    decode_segment,
    segment_from_values,
    stamp_ns,
)
from efw_ros.ros.messages import encode_segment, joint_state, point_cloud, time_msg

T0 = 1_797_135_364_410_686_665  # ns: a present-day ROS time, beyond float64's exact integers
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def _segment():
    return ServoSegment(T0, FlapCommand.sine(0.25, 3.5, offset=-0.125, phase=0.75), Servo(0.5, 6.0), 0.0625, -1.5)


def _poly_segment():
    """A quintic trajectory piece issued 0.25 s ahead of its start."""
    return ServoSegment(T0, FlapCommand.polynomial([0.125, -0.5, 2.0, -8.0, 0.25, 1e-3]), Servo(1.0, 12.0), 0.0625,
                        -1.5, issued_ns=T0 - 250_000_000)


def _v1_message(values):
    """A version-1 servo/segment message as servo_node wrote it before version 2 (literal layout)."""
    label = "t0_sec,t0_nanosec,offset,amplitude,frequency_hz,phase,zeta_c,omega_c,gamma0,gamma_dot0"
    return Float64MultiArray(layout=MultiArrayLayout(dim=[MultiArrayDimension(label=label, size=10, stride=10)],
                                                     data_offset=0), data=[float(v) for v in values])


V1_VALUES = [1_797_135_364.0, 410_686_665.0, -0.125, 0.25, 3.5, 0.75, 0.5, 6.0, 0.0625, -1.5]


def test_time_msg_is_exact_and_inverts():
    m = time_msg(T0)
    assert (m.sec, m.nanosec) == (1_797_135_364, 410_686_665)
    assert stamp_ns(m) == T0
    assert float(T0) != T0  # the reason the stamp is kept as integers
    with pytest.raises(InputError, match="stamp"):
        time_msg(-1)


def test_segment_encoding_layout_and_values():
    msg = encode_segment(_segment())
    assert SEGMENT_LABEL == ("efw_segment_v2:t0_sec,t0_nanosec,issued_sec,issued_nanosec,offset,c1,c2,c3,c4,c5,"
                             "amplitude,frequency_hz,phase,zeta_c,omega_c,gamma0,gamma_dot0")
    assert len(msg.layout.dim) == 1
    assert msg.layout.dim[0].label == SEGMENT_LABEL
    assert msg.layout.dim[0].size == 17 and msg.layout.dim[0].stride == 17
    assert msg.layout.data_offset == 0
    # issued at its start (no issue time given), no polynomial part
    assert list(msg.data) == [1_797_135_364.0, 410_686_665.0, 1_797_135_364.0, 410_686_665.0, -0.125,
                              0.0, 0.0, 0.0, 0.0, 0.0, 0.25, 3.5, 0.75, 0.5, 6.0, 0.0625, -1.5]
    poly = encode_segment(_poly_segment())
    assert list(poly.data) == [1_797_135_364.0, 410_686_665.0, 1_797_135_364.0, 160_686_665.0, 0.125,
                               -0.5, 2.0, -8.0, 0.25, 1e-3, 0.0, 0.0, 0.0, 1.0, 12.0, 0.0625, -1.5]
    assert list(encode_segment(_segment(), issued_ns=T0 - 1).data)[2:4] == [1_797_135_364.0, 410_686_664.0]


@pytest.mark.parametrize("seg", [_segment(), _poly_segment()], ids=["sine", "quintic piece"])
def test_segment_round_trip_through_rclpy_and_rosbags_is_exact(seg):
    raw = serialize_message(encode_segment(seg))
    back = decode_segment(deserialize_message(raw, Float64MultiArray))
    assert back == seg and back.t0_ns == T0 and back.command.coefficients == seg.command.coefficients
    assert back.issued_ns == (seg.issued_ns if seg.issued_ns is not None else T0)
    bag_msg = TYPESTORE.deserialize_cdr(raw, "std_msgs/msg/Float64MultiArray")
    assert isinstance(bag_msg.data, np.ndarray)
    from_bag = decode_segment(bag_msg)
    assert from_bag == seg and from_bag.issued_ns == back.issued_ns


def test_version_1_segments_still_decode_through_rclpy_and_rosbags():
    """A segment recorded before version 2 (literal values) decodes to the same sine, no issue time."""
    raw = serialize_message(_v1_message(V1_VALUES))
    for msg in (deserialize_message(raw, Float64MultiArray), TYPESTORE.deserialize_cdr(raw, "std_msgs/msg/Float64MultiArray")):
        seg = decode_segment(msg)
        assert seg == _segment() and seg.issued_ns is None and seg.command.coefficients == ()


def test_segment_decode_rejects_foreign_layouts_and_values():
    good = encode_segment(_poly_segment())
    wrong_label = encode_segment(_segment())
    wrong_label.layout.dim = [MultiArrayDimension(label="x", size=17, stride=17)]
    with pytest.raises(InputError, match="servo/segment"):
        decode_segment(wrong_label)
    wrong_version = encode_segment(_segment())
    wrong_version.layout.dim = [MultiArrayDimension(label=SEGMENT_LABEL.replace("v2", "v3"), size=17, stride=17)]
    with pytest.raises(InputError, match="servo/segment"):
        decode_segment(wrong_version)
    short = Float64MultiArray(layout=good.layout, data=list(good.data)[:16])
    with pytest.raises(InputError, match="expected 17 values"):
        decode_segment(short)
    with pytest.raises(InputError, match="expected 10 values"):
        decode_segment(_v1_message(V1_VALUES[:9]))
    values = list(good.data)
    for i, bad, field in ((15, math.nan, "gamma0"), (1, 1e9, "t0"), (0, 1.5, "t0"), (0, -1.0, "t0"),
                          (3, 2e9, "issued"), (7, math.inf, "c3"), (10, -0.1, "amplitude"), (14, 0.0, "omega_c")):
        v = list(values)
        v[i] = bad
        with pytest.raises(InputError, match=field):
            segment_from_values(v)
    for i, bad, field in ((8, math.nan, "gamma0"), (3, -0.1, "amplitude"), (7, 0.0, "omega_c")):
        v = list(V1_VALUES)
        v[i] = bad
        with pytest.raises(InputError, match=field):
            segment_from_values(v, SEGMENT_V1_FIELDS)


def test_joint_state_fields():
    m = joint_state(T0, ("flap",), [0.125], [-2.0])
    assert stamp_ns(m.header.stamp) == T0
    assert list(m.name) == ["flap"] and list(m.position) == [0.125] and list(m.velocity) == [-2.0]
    assert len(m.effort) == 0
    back = deserialize_message(serialize_message(m), JointState)
    assert list(back.position) == [0.125] and list(back.velocity) == [-2.0]


def test_point_cloud_layout_and_bytes():
    xyz = np.array([[0.0, -0.5, 0.25], [-0.3, 1e-3, -7.5]])
    w = np.array([1e-4, -2.0])
    m = point_cloud(T0, "wing_hinge", xyz, w)
    assert isinstance(m, PointCloud2)
    assert [(f.name, f.offset, f.datatype, f.count) for f in m.fields] == [
        ("x", 0, PointField.FLOAT32, 1), ("y", 4, PointField.FLOAT32, 1),
        ("z", 8, PointField.FLOAT32, 1), ("w", 12, PointField.FLOAT32, 1)]
    assert (m.height, m.width, m.point_step, m.row_step) == (1, 2, 16, 32)
    assert m.is_dense is True and m.is_bigendian is False
    assert m.header.frame_id == "wing_hinge" and stamp_ns(m.header.stamp) == T0
    expected = np.array([[0.0, -0.5, 0.25, 1e-4], [-0.3, 1e-3, -7.5, -2.0]], dtype="<f4").tobytes()
    assert bytes(m.data) == expected
    back = deserialize_message(serialize_message(m), PointCloud2)
    np.testing.assert_array_equal(cloud_array(back), np.frombuffer(expected, "<f4").reshape(2, 4))
    bag = TYPESTORE.deserialize_cdr(serialize_message(m), "sensor_msgs/msg/PointCloud2")
    np.testing.assert_array_equal(cloud_array(bag), np.frombuffer(expected, "<f4").reshape(2, 4))
    with pytest.raises(InputError, match="points"):
        point_cloud(T0, "f", xyz, w[:1])


def test_sample_grid_keeps_the_nominal_stamps():
    from efw_ros.ros.publication import SampleGrid
    g = SampleGrid(200.0, anchor_ns=1_000, max_burst=4)  # period 5 ms
    assert g.period_ns == 5_000_000
    assert g.due(999) == []                                  # before the anchor
    assert g.due(1_000 + 5_000_100) == [5_001_000]            # first call: the newest grid time only
    assert g.due(1_000 + 5_000_200) == []                     # a second call in the same period
    assert g.due(1_000 + 10_000_000) == [10_001_000]          # exactly on the grid
    # a tick 12.3 ms late publishes the two samples it missed and the current one
    assert g.due(1_000 + 25_000_000 + 300) == [15_001_000, 20_001_000, 25_001_000]
    # a stall of 100 ms: only the newest max_burst samples
    assert g.due(1_000 + 125_000_000) == [110_001_000, 115_001_000, 120_001_000, 125_001_000]
    g.restart(7)                                              # after a jump back
    assert g.due(50) == [7] and g.due(5_000_007) == [5_000_007]


def test_wrench_marker_and_diagnostics_messages_by_hand():
    from efw_ros.ros.messages import diagnostic_array, triangle_marker, wrench_stamped
    w = wrench_stamped(T0, "left_wing_hinge", [1.0, -2.0, 3.0, 0.5, -0.25, 0.125])
    assert (w.header.frame_id, stamp_ns(w.header.stamp)) == ("left_wing_hinge", T0)
    assert (w.wrench.force.x, w.wrench.force.y, w.wrench.force.z) == (1.0, -2.0, 3.0)
    assert (w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z) == (0.5, -0.25, 0.125)
    with pytest.raises(InputError, match="wrench"):
        wrench_stamped(T0, "f", [1.0, 2.0])
    v = np.arange(18, dtype=float).reshape(6, 3)
    c = np.linspace(0, 1, 24, dtype=np.float32).reshape(6, 4)
    m = triangle_marker(T0, "wing_hinge", v, c)
    assert (m.type, m.action, m.ns, m.id) == (11, 0, "wing", 0)           # TRIANGLE_LIST, ADD
    assert (m.pose.orientation.w, m.scale.x, m.scale.y, m.scale.z, m.color.a) == (1.0, 1.0, 1.0, 1.0, 1.0)
    assert len(m.points) == 6 and (m.points[4].x, m.points[4].y, m.points[4].z) == (12.0, 13.0, 14.0)
    assert (m.colors[5].r, m.colors[5].a) == (float(c[5, 0]), float(c[5, 3]))
    assert m.lifetime.sec == 0 and m.lifetime.nanosec == 0 and not m.frame_locked
    with pytest.raises(InputError, match="vertices"):
        triangle_marker(T0, "f", v[:5], c[:5])                          # not whole triangles
    d = diagnostic_array(T0, "/right_wing/wing_node: wing", "right_flap", 1, "γ̇²/ω₁² high", [("samples", 100)])
    st = d.status[0]
    assert (st.level, st.name, st.hardware_id, st.message) == (b"\x01", "/right_wing/wing_node: wing", "right_flap",
                                                             "γ̇²/ω₁² high")
    assert [(kv.key, kv.value) for kv in st.values] == [("samples", "100")] and stamp_ns(d.header.stamp) == T0
