"""Pre-serialised templates (efw_ros.ros.serialized): what each produces, deserialised by rclpy and
by rosbags, equals field by field the message built the normal way (efw_ros.ros.messages) with
the same values; what a subscriber receives from the template's bytes equals what it receives
from publishing the message object; bad templates are refused."""
import time

import numpy as np
import pytest
from nodetools import RosHarness
from rclpy.serialization import deserialize_message
from rosbags.typesys import Stores, get_typestore

from efw_ros.core.errors import InputError
from efw_ros.interfaces.wire import cloud_array, stamp_ns
from efw_ros.ros.messages import joint_state, point_cloud, triangle_marker, wrench_stamped
from efw_ros.ros.serialized import MessageTemplate, joint_state_template, marker_template, point_cloud_template, wrench_template

T0 = 1_797_135_364_410_686_665           # a present-day stamp [ns]
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
RNG = np.random.default_rng(17)


def _cases():
    """(name, template, fill(template) -> the same message built the normal way, rosbags type)."""
    n = 416

    def cloud(tpl):
        pts = RNG.normal(0, 0.3, (n, 4)).astype("<f4")
        tpl.fields["points"][:] = pts
        return point_cloud(T0, "right_wing_hinge", pts[:, :3], pts[:, 3])

    names = [f"mode_{r}" for r in range(1, 11)]

    def modal(tpl):
        p, v = RNG.normal(0, 1e-2, 10), RNG.normal(0, 1e-1, 10)
        tpl.fields["position"][:] = p
        tpl.fields["velocity"][:] = v
        return joint_state(T0, names, p, v, frame_id="wing_hinge")

    def servo(tpl):
        p, v = RNG.normal(size=1), RNG.normal(size=1)
        tpl.fields["position"][:] = p
        tpl.fields["velocity"][:] = v
        return joint_state(T0, ["left_flap"], p, v)

    def wrench(tpl):
        w = RNG.normal(0, 1.0, 6)
        tpl.fields["wrench"][:] = w
        return wrench_stamped(T0, "left_wing_hinge", w)

    def mesh(tpl):
        v = RNG.normal(0, 0.3, (2250, 3))
        c = RNG.uniform(0, 1, (2250, 4)).astype(np.float32)
        tpl.fields["points"][:] = v
        tpl.fields["colors"][:] = c
        return triangle_marker(T0, "wing_hinge", v, c)

    return [
        ("cloud", lambda: point_cloud_template("right_wing_hinge", n), cloud, "sensor_msgs/msg/PointCloud2"),
        ("modal_state", lambda: joint_state_template(names, "wing_hinge"), modal, "sensor_msgs/msg/JointState"),
        ("joint_states", lambda: joint_state_template(["left_flap"]), servo, "sensor_msgs/msg/JointState"),
        ("wrench", lambda: wrench_template("left_wing_hinge"), wrench, "geometry_msgs/msg/WrenchStamped"),
        ("mesh", lambda: marker_template("wing_hinge", 2250), mesh, "visualization_msgs/msg/Marker"),
    ]


CASES = _cases()


def _fields(msg, prefix=""):
    """Every leaf field of an rclpy message as (path, value), sequences of messages expanded."""
    out = []
    for name in msg.get_fields_and_field_types():
        v = getattr(msg, name)
        if hasattr(v, "get_fields_and_field_types"):
            out += _fields(v, f"{prefix}{name}.")
        elif isinstance(v, list) and v and hasattr(v[0], "get_fields_and_field_types"):
            for k, item in enumerate(v):
                out += _fields(item, f"{prefix}{name}[{k}].")
        else:
            out.append((prefix + name, list(v) if not isinstance(v, (str, bytes, int, float, bool)) else v))
    return out


@pytest.mark.parametrize("name, make, fill, typename", CASES, ids=[c[0] for c in CASES])
def test_template_equals_the_message_built_field_by_field(name, make, fill, typename):
    tpl = make()
    for _ in range(2):                       # a refill overwrites the previous sample completely
        tpl.stamp(T0)
        ref = fill(tpl)
        raw = tpl.bytes()
        got = deserialize_message(raw, type(ref))
        assert stamp_ns(got.header.stamp) == T0
        fg, fr = _fields(got), _fields(ref)
        assert [k for k, _ in fg] == [k for k, _ in fr]
        bad = [k for (k, a), (_, b) in zip(fg, fr) if a != b]
        assert not bad, bad[:5]
        assert got == ref
        # rosbags (the bag analysis' reader) accepts the bytes and reads the same values
        bag = TYPESTORE.deserialize_cdr(raw, typename)
        assert (bag.header.stamp.sec, bag.header.stamp.nanosec) == (got.header.stamp.sec, got.header.stamp.nanosec)
        if name == "cloud":
            assert np.array_equal(cloud_array(bag), cloud_array(ref))
        elif name in ("modal_state", "joint_states"):
            assert np.array_equal(bag.position, ref.position) and bag.effort.size == 0
        elif name == "wrench":
            assert bag.wrench.torque.x == ref.wrench.torque.x and bag.wrench.force.y == ref.wrench.force.y
        else:
            assert len(bag.points) == 2250 and bag.points[-1].z == ref.points[-1].z
            assert bag.colors[7].b == ref.colors[7].b and bag.type == 11
    # the stamp of a later sample: only the stamp changes
    tpl.stamp(T0 + 1)
    assert stamp_ns(deserialize_message(tpl.bytes(), type(ref)).header.stamp) == T0 + 1


def test_what_a_subscriber_receives_equals_the_message_object_published():
    """Each template's bytes and the normal message on the same topic: a raw subscriber gets the
    same length (no serialize_message padding on the wire) and the same message."""
    with RosHarness("efw_serialized_test") as ros:
        for name, make, fill, _ in CASES:
            tpl = make()
            tpl.stamp(T0)
            ref = fill(tpl)
            topic = f"serialized_{name}"
            box = ros.subscribe(topic, type(ref), 10, raw=True)
            pub = ros.publisher(topic, type(ref), 10)
            assert ros.wait_for_subscribers(pub, 1, 10)
            time.sleep(0.1)
            pub.publish(ref)
            pub.publish(tpl.bytes())
            assert ros.wait_for(lambda b=box: len(b) >= 2, 10), name
            a, b = box.messages[:2]
            assert len(a) == len(b) == tpl.payload.size, (name, len(a), len(b), tpl.payload.size)
            assert deserialize_message(a, type(ref)) == deserialize_message(b, type(ref)) == ref


def test_refuses_fields_it_cannot_locate():
    from std_msgs.msg import Float64MultiArray

    def variable(t_ns, data):      # the values set the message's size: not a template field
        return joint_state(t_ns, ["a"], [x for x in data if x != 0.0], [])
    with pytest.raises(InputError, match="data.*not a fixed-size field"):
        MessageTemplate(variable, {"data": ("<f8", (4,))})
    with pytest.raises(InputError, match="data.*8 bytes or more"):
        MessageTemplate(lambda t_ns, data: joint_state(t_ns, ["a"], data, [0.0]), {"data": ("<f4", (1,))})
    with pytest.raises(InputError, match="stamp.*not found"):            # no header
        MessageTemplate(lambda t_ns, data: Float64MultiArray(data=list(data)), {"data": ("<f8", (2,))})


def test_segment_template_equals_encode_segment():
    """``servo/segment`` from its template (no header): the message encode_segment builds, for
    rclpy and rosbags, and the segment decodes back exactly."""
    from std_msgs.msg import Float64MultiArray

    from efw_ros.core.servo import FlapCommand, Servo
    from efw_ros.core.timeline import Timeline
    from efw_ros.interfaces.wire import decode_segment, segment_values
    from efw_ros.ros.messages import encode_segment
    from efw_ros.ros.serialized import segment_template
    e = np.zeros(0)
    tl = Timeline(Servo(0.5, 6.0), e, e, e, t0_ns=T0, initial_command=FlapCommand.sine(0.3, 2.0))
    tpl = segment_template()
    with pytest.raises(InputError, match="no header"):
        tpl.stamp(T0)
    for k, cmd in enumerate((FlapCommand.sine(0.2, 3.3, offset=0.1), FlapCommand.hold(-0.4))):
        seg = tl.command(T0 + 123_456_789 * (k + 1), cmd)
        tpl.fields["data"][...] = segment_values(seg)
        raw = tpl.bytes()
        ref = encode_segment(seg)
        got = deserialize_message(raw, Float64MultiArray)
        assert got == ref
        d = decode_segment(got)
        assert (d.t0_ns, d.command, d.gamma0, d.gamma_dot0) == (seg.t0_ns, seg.command, seg.gamma0, seg.gamma_dot0)
        bag = TYPESTORE.deserialize_cdr(raw, "std_msgs/msg/Float64MultiArray")
        assert np.array_equal(bag.data, np.array(ref.data)) and bag.layout.dim[0].label == ref.layout.dim[0].label
