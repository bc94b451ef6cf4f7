"""efw record: a real rosbag2 bag from raw subscriptions, read back with rosbags and mcap."""
import glob
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState, PointCloud2, PointField
from std_msgs.msg import Float64MultiArray

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
from nodetools import NodeProcess, RosHarness  # noqa: E402

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def start_recorder(out, *extra):
    p = NodeProcess("efw_ros.cli", args=["record", "--out", str(out), *extra])
    assert RosHarness.wait_for(lambda: "recording into" in p.output() or not p.alive(), 30), p.output()
    assert p.alive(), p.output()
    return p


def read(bag):
    """{topic: [(bag time, decoded message)]} with rosbags and the Jazzy typestore."""
    out = {}
    with AnyReader([bag], default_typestore=TYPESTORE) as r:
        for c, t, raw in r.messages():
            out.setdefault(c.topic, []).append((t, r.deserialize(raw, c.msgtype)))
        meta = {c.topic: c.msgcount for c in r.connections}
    return out, meta


def cloud(k: int, n: int = 416) -> PointCloud2:
    msg = PointCloud2()
    msg.height, msg.width = 1, n
    msg.fields = [PointField(name=c, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, c in enumerate("xyzw")]
    msg.point_step, msg.row_step, msg.is_dense = 16, 16 * n, True
    data = np.zeros((n, 4), np.float32)
    data[:, 0] = np.arange(n)
    data[:, 3] = k
    msg.data = data.tobytes()
    msg.header.stamp.sec, msg.header.stamp.nanosec = k // 1000, (k % 1000) * 1000
    return msg


def test_1khz_of_416_point_clouds_loses_nothing(tmp_path):
    """3000 clouds (6.7 kB each) published at 1 kHz (measured 999-1000 Hz), reliable: all 3000 in the bag, in order,
    byte-exact payload; the mcap file reads back with the mcap library's own reader."""
    bag = tmp_path / "bag"
    rec = start_recorder(bag, "wing/points")
    with rec, RosHarness("pub1k") as h:
        pub = h.publisher("wing/points", PointCloud2, QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        assert h.wait_for_subscribers(pub, 1, 20)
        n = 3000
        msgs = [cloud(k) for k in range(n)]
        t0 = time.perf_counter()
        for k, m in enumerate(msgs):
            pub.publish(m)
            target = t0 + (k + 1) * 1e-3
            while time.perf_counter() < target:
                pass
        assert pub.wait_for_all_acked(Duration(seconds=10))
        time.sleep(0.3)
        assert rec.stop(signal.SIGINT) == 0, rec.output()
        assert "/wing/points" in rec.output() and f"{n} messages" in rec.output()
    got, meta = read(bag)
    assert meta == {"/wing/points": n}
    ks = [int(round(float(np.frombuffer(m.data.tobytes(), np.float32)[3]))) for _, m in got["/wing/points"]]
    assert ks == list(range(n))
    first = got["/wing/points"][0][1]
    assert first.width == 416 and first.point_step == 16
    assert np.array_equal(np.frombuffer(first.data.tobytes(), np.float32).reshape(416, 4)[:, 0], np.arange(416))
    # the mcap library's own reader and ROS 2 decoder
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    (path,) = glob.glob(str(bag / "*.mcap"))
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = [(ch.topic, m.width, m.header.stamp.sec) for _, ch, _, m in reader.iter_decoded_messages()]
    assert len(decoded) == n and {d[0] for d in decoded} == {"/wing/points"}
    assert all(d[1] == 416 for d in decoded) and decoded[-1][2] == (n - 1) // 1000


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_recording_leaves_a_readable_bag(tmp_path, sig):
    """The signal arrives while 200 Hz joint states are flowing: exit 0, metadata and mcap
    summary written; every message in the bag decodes to what was published, in order."""
    bag = tmp_path / "bag"
    rec = start_recorder(bag)
    with rec, RosHarness("pub_js") as h:
        pub = h.publisher("joint_states", JointState, QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        assert h.wait_for_subscribers(pub, 1, 20)
        k = 0
        for _ in range(200):                  # a count, not 1 s of wall time: a busy CPU slows the loop
            pub.publish(JointState(name=["flap"], position=[0.001 * k], velocity=[float(k)]))
            k += 1
            time.sleep(0.005)
        rec.proc.send_signal(sig)             # mid-stream
        for _ in range(50):
            pub.publish(JointState(name=["flap"], position=[0.001 * k], velocity=[float(k)]))
            k += 1
            time.sleep(0.005)
        assert rec.wait(30) == 0, rec.output()
    got, meta = read(bag)
    js = [m for _, m in got["/joint_states"]]
    assert 100 < len(js) <= k and meta["/joint_states"] == len(js)
    assert [int(m.velocity[0]) for m in js] == list(range(len(js)))
    assert all(m.position[0] == pytest.approx(0.001 * m.velocity[0], abs=1e-15) for m in js)
    assert set(meta) == {"/joint_states", "/servo/segment", "/wing/points", "/wing/modal_state",
                         "/wing/hinge_wrench", "/wing/mesh", "/flap_angle_cmd", "/flap_sine_cmd", "/joint_trajectory"}


def test_sqlite3_transient_local_and_best_effort_publishers(tmp_path):
    """A transient-local segment published before the recorder starts is recorded (late
    joiner); a best-effort wing/points publisher that appears later is recorded too (the
    recorder's reliable subscription is re-created best effort)."""
    bag = tmp_path / "bag"
    with RosHarness("pub_qos") as h:
        seg_pub = h.publisher("servo/segment", Float64MultiArray,
                              QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                         durability=DurabilityPolicy.TRANSIENT_LOCAL))
        seg_pub.publish(Float64MultiArray(data=[1.0, 2.0, 3.0]))
        rec = start_recorder(bag, "--storage", "sqlite3")
        with rec:
            # appears after the recorder's reliable subscription: the recorder re-subscribes
            pts = h.publisher("wing/points", PointCloud2,
                              QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
            assert h.wait_for_subscribers(pts, 1, 20)
            time.sleep(0.3)
            for k in range(20):
                pts.publish(cloud(k, 8))
                time.sleep(0.01)
            time.sleep(0.3)
            assert rec.stop(signal.SIGINT) == 0, rec.output()
    assert list(bag.glob("*.db3")), list(bag.iterdir())
    got, meta = read(bag)
    assert [list(m.data) for _, m in got["/servo/segment"]] == [[1.0, 2.0, 3.0]]
    assert len(got["/wing/points"]) >= 15   # best effort on loopback: normally all 20
    assert [m.width for _, m in got["/wing/points"]] == [8] * len(got["/wing/points"])


def test_duration_stops_the_recording(tmp_path):
    bag = tmp_path / "bag"
    r = subprocess.run([sys.executable, "-m", "efw_ros.cli", "record", "--out", str(bag), "--duration", "0.5",
                        "flap_angle_cmd"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "/flap_angle_cmd" in r.stdout and "0 messages" in r.stdout
    _, meta = read(bag)
    assert meta == {"/flap_angle_cmd": 0}


@pytest.mark.parametrize("case", ["exists", "no_parent", "duration", "storage"])
def test_bad_arguments_exit_2_with_one_line(tmp_path, case):
    (tmp_path / "taken").mkdir()
    out = {"exists": tmp_path / "taken", "no_parent": tmp_path / "missing" / "bag"}.get(case, tmp_path / "bag")
    extra = {"duration": ["--duration", "-1"], "storage": ["--storage", "rosbag1"]}.get(case, [])
    r = subprocess.run([sys.executable, "-m", "efw_ros.cli", "record", "--out", str(out), *extra],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 if case != "storage" else lines[-1].startswith("usage") or "invalid choice" in lines[-1]
    assert ("out" in lines[-1]) if case in ("exists", "no_parent") else True
    assert ("duration" in lines[-1]) if case == "duration" else True


def test_a_topic_outside_efw_ros_is_subscribed_when_its_publisher_appears(tmp_path):
    """Type and QoS come from the graph: std_msgs/String on /chatter, best effort."""
    from std_msgs.msg import String
    bag = tmp_path / "bag"
    rec = start_recorder(bag, "chatter")
    with rec, RosHarness("pub_chatter") as h:
        pub = h.publisher("chatter", String, QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        assert h.wait_for_subscribers(pub, 1, 20)
        time.sleep(0.2)
        for k in range(10):
            pub.publish(String(data=f"m{k}"))
            time.sleep(0.01)
        time.sleep(0.3)
        assert rec.stop(signal.SIGINT) == 0, rec.output()
    got, meta = read(bag)
    texts = [m.data for _, m in got["/chatter"]]
    assert len(texts) >= 8 and texts == [f"m{k}" for k in range(10 - len(texts), 10)]


def test_namespaces_record_each_wing_s_topics(tmp_path):
    """efw record -n left_wing -n right_wing: the efw_ros topics under both namespaces, known before
    their publishers appear (a late-joining transient-local segment is received), the mesh and the
    wrench among them; nothing from the root namespace."""
    from geometry_msgs.msg import WrenchStamped
    from visualization_msgs.msg import Marker
    seg_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    bag = tmp_path / "bag"
    with RosHarness("pub_wings") as h:
        segs = {ns: h.publisher(f"/{ns}/servo/segment", Float64MultiArray, seg_qos) for ns in ("left_wing", "right_wing")}
        for ns, pub in segs.items():
            pub.publish(Float64MultiArray(data=[1.0 if ns == "left_wing" else 2.0]))   # before the recorder
        rec = start_recorder(bag, "-n", "left_wing", "-n", "/right_wing/")
        with rec:
            wrench = h.publisher("/left_wing/wing/hinge_wrench", WrenchStamped, 10)
            mesh = h.publisher("/right_wing/wing/mesh", Marker, 10)
            root = h.publisher("/wing/hinge_wrench", WrenchStamped, 10)
            assert h.wait_for_subscribers(wrench, 1, 20) and h.wait_for_subscribers(mesh, 1, 20)
            time.sleep(0.3)
            for k in range(5):
                wrench.publish(WrenchStamped())
                mesh.publish(Marker(type=Marker.TRIANGLE_LIST, id=k))
                root.publish(WrenchStamped())
                time.sleep(0.02)
            time.sleep(0.5)
            assert rec.stop(signal.SIGINT) == 0, rec.output()
    got, meta = read(bag)
    assert len(got["/left_wing/wing/hinge_wrench"]) == 5 and [m.id for _, m in got["/right_wing/wing/mesh"]] == list(
        range(5))
    assert [list(m.data) for _, m in got["/left_wing/servo/segment"]] == [[1.0]]
    assert [list(m.data) for _, m in got["/right_wing/servo/segment"]] == [[2.0]]
    assert "/wing/hinge_wrench" not in meta
    assert all(t.startswith(("/left_wing/", "/right_wing/")) for t in meta)
    assert len(meta) == 18                      # the 9 efw_ros topics in each namespace


def offered(bag):
    """{topic: offered_qos_profiles} as rosbags reads them, as metadata.yaml holds them (rosbag2
    Jazzy's form: a list of dicts, policies by name) and as the mcap channels' metadata string
    (what rosbag2's mcap storage hands ``ros2 bag play``)."""
    import yaml
    from mcap.reader import make_reader
    with AnyReader([bag], default_typestore=TYPESTORE) as r:
        from_reader = {c.topic: list(c.ext.offered_qos_profiles) for c in r.connections}
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    from_yaml = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
                 for t in meta["topics_with_message_count"]}
    with open(next(bag.glob("*.mcap")), "rb") as f:
        channels = make_reader(f).get_summary().channels.values()
        from_mcap = {c.topic: yaml.safe_load(c.metadata["offered_qos_profiles"]) for c in channels}
    return from_reader, from_yaml, from_mcap


def test_the_bag_holds_the_publishers_offered_qos(tmp_path):
    """servo_node and wing_node (points_qos sensor_data) recorded: the bag's offered QoS of
    servo/segment is the servo's (reliable, transient-local, keep last SEGMENT_HISTORY: what
    ros2 bag play republishes it with), of wing/points the wing's best-effort sensor-data profile
    (keep last 5), both from ros/qos.py; a topic from another node (/chatter) as the graph gives
    it (history UNKNOWN, depth 0, as ros2 bag record writes it)."""
    from nodetools import start_node
    from rclpy.qos import HistoryPolicy
    from std_msgs.msg import String

    from efw_ros.core.model_sources import wing_modal_model
    from efw_ros.ros.qos import output_qos, segment_qos
    cache = str(tmp_path / "cache")
    wing_modal_model(cache_dir=cache)
    bag = tmp_path / "bag"
    rec = start_recorder(bag, "servo/segment", "wing/points", "chatter")
    with rec, RosHarness("pub_chatter2") as h, start_node("efw_ros.ros.servo_node") as servo, \
            start_node("efw_ros.ros.wing_node", {"cache_dir": cache, "points_qos": "sensor_data"}) as wing:
        pub = h.publisher("chatter", String, QoSProfile(depth=7, reliability=ReliabilityPolicy.BEST_EFFORT))
        # both publishers discovered by the recorder (on a busy machine the wing's clouds can
        # reach it seconds before it has discovered the servo: a test that waited for the clouds
        # only then stopped a recorder that had no servo/segment yet)
        assert RosHarness.wait_for(lambda: all(f"first message on /{t}" in rec.output()
                                               for t in ("servo/segment", "wing/points")), 60), \
            rec.output() + servo.output() + wing.output()
        assert h.wait_for_subscribers(pub, 1, 20)
        pub.publish(String(data="x"))
        time.sleep(0.5)
        assert rec.stop(signal.SIGTERM) == 0, rec.output()
    from_reader, from_yaml, from_mcap = offered(bag)
    for topic, ref in (("/servo/segment", segment_qos()), ("/wing/points", output_qos("sensor_data"))):
        (q,), (y,), (m,) = from_reader[topic], from_yaml[topic], from_mcap[topic]
        assert (q.history.value, q.depth, q.reliability.value, q.durability.value) == \
               (int(ref.history), ref.depth, int(ref.reliability), int(ref.durability)), (topic, q)
        names = (ref.history.name.lower(), ref.depth, ref.reliability.name.lower(), ref.durability.name.lower())
        assert (y["history"], y["depth"], y["reliability"], y["durability"]) == names, (topic, y)
        assert (m["history"], m["depth"], m["reliability"], m["durability"]) == names, (topic, m)
    assert from_yaml["/servo/segment"][0]["depth"] == 1000 and from_yaml["/servo/segment"][0]["durability"] == "transient_local"
    (c,) = from_reader["/chatter"]
    assert (c.history.value, c.depth, c.reliability.value, c.durability.value) == \
           (int(HistoryPolicy.UNKNOWN), 0, int(ReliabilityPolicy.BEST_EFFORT), int(DurabilityPolicy.VOLATILE))


def test_messages_that_arrive_before_the_graph_shows_their_publisher_wait_for_it(tmp_path):
    """The graph can show a publisher after its first messages have arrived (it is updated by
    another thread; the recorder used to sleep up to 1 s in the callback, then make the connection
    without offered QoS). The recorder keeps them until the graph shows the publisher, then makes the connection with its
    offered QoS and writes them all, in order, with their receipt stamps. Made certain here: the
    recorder's graph shows no publisher until all 50 messages have arrived."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from efw_ros.ros.qos import segment_qos
    from efw_ros.ros.recorder import BagWriter, make_recorder_node
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    bag = BagWriter(tmp_path / "bag")
    ex = SingleThreadedExecutor(context=ctx)
    try:
        rec = make_recorder_node(bag, ["servo/segment"], context=ctx)
        graph = rec.get_publishers_info_by_topic
        blind = [True]

        def lagging_graph(topic):
            return [] if blind[0] else graph(topic)

        rec.get_publishers_info_by_topic = lagging_graph
        servo = rclpy.create_node("servo_node", context=ctx)
        pub = servo.create_publisher(Float64MultiArray, "servo/segment", segment_qos())
        ex.add_node(rec)
        ex.add_node(servo)
        end = time.monotonic() + 10
        while pub.get_subscription_count() < 1 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        assert pub.get_subscription_count() >= 1
        for k in range(50):
            pub.publish(Float64MultiArray(data=[float(k)]))
            ex.spin_once(timeout_sec=0.01)
        end = time.monotonic() + 10
        while len(rec._waiting.get("/servo/segment", ())) < 50 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        assert len(rec._waiting["/servo/segment"]) == 50 and not bag.has_topic("servo/segment")  # kept, not written
        blind[0] = False                           # the graph shows the publisher now
        end = time.monotonic() + 10
        while not (bag.has_topic("servo/segment") and bag.counts["/servo/segment"] == 50) and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        rec.finish()
    finally:
        ex.shutdown(timeout_sec=0.5)
        rclpy.shutdown(context=ctx)
        bag.close()
    msgs, meta = read(tmp_path / "bag")
    got = msgs["/servo/segment"]
    assert [list(m.data) for _, m in got] == [[float(k)] for k in range(50)]
    assert all(a <= b for (a, _), (b, _) in zip(got, got[1:]))
    from_reader, from_yaml, _ = offered(tmp_path / "bag")
    (q,) = from_reader["/servo/segment"]
    ref = segment_qos()
    assert (q.history.value, q.depth, q.reliability.value, q.durability.value) == \
           (int(ref.history), ref.depth, int(ref.reliability), int(ref.durability)), q
