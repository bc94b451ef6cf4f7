"""Both nodes under load (one test, ~25 s): commands at 1 kHz for 10 s while they publish. The
publication rates (from the message stamps) stay within 5 % of the nominal ones, the memory
(RSS from /proc) stays flat, both nodes stay alive, every segment is chained: the wing's final
modal state equals a core Timeline chained from all the published segments, and the servo
follows the last segment exactly."""
import time

import numpy as np
from nodetools import RosHarness, reference_timeline, start_node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64, Float64MultiArray

from efw_ros.core.model_sources import wing_modal_model
from efw_ros.interfaces.wire import decode_segment, stamp_ns

SEGMENT_QOS = QoSProfile(depth=20000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
LOAD_S = 10.0
COMMAND_HZ = 1000.0


def newest_stamp(inbox) -> int:
    """Stamp [ns] of the newest message of a raw inbox of stamped messages (0 if none)."""
    from rclpy.serialization import deserialize_message
    items = inbox.messages
    return stamp_ns(deserialize_message(items[-1], JointState).header.stamp) if items else 0


def rate_from_stamps(msgs, t_from, t_to):
    """(rate [Hz] from the stamps in [t_from, t_to], the stamp gaps [ms] with their counts)."""
    t = np.array(sorted(stamp_ns(m.header.stamp) for m in msgs), dtype=np.int64)
    t = t[(t >= t_from) & (t <= t_to)]
    gaps = dict(zip(*np.unique(np.round(np.diff(t) * 1e-6, 1), return_counts=True)))
    return (t.size - 1) / ((t[-1] - t[0]) * 1e-9), gaps


def test_commands_at_1khz_keep_rates_and_memory(tmp_path):
    servo = start_node("efw_ros.ros.servo_node", {"publish_rate_hz": 200.0})
    wing = start_node("efw_ros.ros.wing_node", {"publish_rate_hz": 100.0, "cache_dir": str(tmp_path)})
    ros = RosHarness("load_test")
    try:
        # raw (undecoded) subscriptions keep this process light; decoded after the run
        joints = ros.subscribe("joint_states", JointState, 1000, raw=True)
        points = ros.subscribe("wing/points", PointCloud2, 1000, raw=True)
        modal = ros.subscribe("wing/modal_state", JointState, 1000, raw=True)
        segs = ros.subscribe("servo/segment", Float64MultiArray, SEGMENT_QOS, raw=True)
        angle = ros.publisher("flap_angle_cmd", Float64, QoSProfile(depth=1000))
        sine = ros.publisher("flap_sine_cmd", Float64MultiArray, QoSProfile(depth=1000))
        assert ros.wait_for(lambda: len(points) >= 5 and angle.get_subscription_count() >= 1
                            and sine.get_subscription_count() >= 1, 40), wing.output()
        rss0 = (servo.rss_bytes(), wing.rss_bytes())
        rng = np.random.default_rng(7)
        sent = 0
        t_start = time.monotonic()
        deadline = t_start
        rss_mid = None
        while True:
            now = time.monotonic()
            if now - t_start >= LOAD_S:
                break
            if rss_mid is None and now - t_start >= 2.0:
                rss_mid = (servo.rss_bytes(), wing.rss_bytes())
                mid_ns = ros.node.get_clock().now().nanoseconds
            if sent % 2:
                angle.publish(Float64(data=float(rng.uniform(-0.5, 0.5))))
            else:
                sine.publish(Float64MultiArray(data=[float(rng.uniform(0, 0.4)), float(rng.uniform(0, 10)),
                                                     float(rng.uniform(-0.3, 0.3))]))
            sent += 1
            deadline += 1.0 / COMMAND_HZ
            pause = deadline - time.monotonic()
            if pause > 0:
                time.sleep(pause)
        end_ns = ros.node.get_clock().now().nanoseconds
        rss_end = (servo.rss_bytes(), wing.rss_bytes())
        cpu = (servo.cpu_seconds(), wing.cpu_seconds())
        time.sleep(0.5)
        assert servo.alive() and wing.alive()
        r_servo, gaps_servo = rate_from_stamps(joints.decoded(JointState), mid_ns, end_ns)
        r_wing, gaps_wing = rate_from_stamps(points.decoded(PointCloud2), mid_ns, end_ns)
        print(f"\nstamp gaps [ms]: joint_states {gaps_servo}; wing/points {gaps_wing}")
        n_segs = len(segs)
        print(f"\nsent {sent} commands in {LOAD_S} s; segments seen {n_segs}; joint_states {r_servo:.1f} Hz, "
              f"wing/points {r_wing:.1f} Hz; RSS servo {rss0[0] >> 20}/{rss_mid[0] >> 20}/{rss_end[0] >> 20} MiB, "
              f"wing {rss0[1] >> 20}/{rss_mid[1] >> 20}/{rss_end[1] >> 20} MiB; CPU s servo {cpu[0]:.1f}, wing {cpu[1]:.1f}")
        assert sent >= 0.9 * LOAD_S * COMMAND_HZ
        assert abs(r_servo - 200.0) <= 0.05 * 200.0, r_servo
        assert abs(r_wing - 100.0) <= 0.05 * 100.0, r_wing
        for before, after in zip(rss_mid, rss_end):
            assert after - before < 8 << 20, (before, after)  # flat: < 8 MiB over 8 s and 8000 segments
        # every segment chained: the harness received them all (each one starts where the chain of
        # the previous ones is, else reference_timeline fails), the servo follows the last one and
        # the wing's modal state after the last one equals the core's chained through all of them
        # (the servo may still be working through queued commands: wait until no new segment comes)
        count, quiet_since = len(segs), time.monotonic()
        while time.monotonic() - quiet_since < 0.5 and time.monotonic() - t_start < LOAD_S + 30:
            time.sleep(0.05)
            if len(segs) != count:
                count, quiet_since = len(segs), time.monotonic()
        quiet_ns = ros.node.get_clock().now().nanoseconds
        # the wing may be working through its queue of segments too (seconds with a busy core): wait
        # for its samples stamped 1.3 s after the servo went quiet, rather than a fixed time
        assert ros.wait_for(lambda: newest_stamp(modal) > quiet_ns + 1_300_000_000, 60), wing.output()
        all_segs = [decode_segment(m) for m in segs.decoded(Float64MultiArray)]
        last = all_segs[-1]
        n_segs = len(all_segs)
        print(f"segments published {n_segs} (the last {(last.t0_ns - end_ns) * 1e-6:.0f} ms after the last command "
              f"was sent)")
        tl = reference_timeline([last])
        late = [m for m in joints.decoded(JointState) if stamp_ns(m.header.stamp) > last.t0_ns]
        assert len(late) >= 20
        t = np.array([stamp_ns(m.header.stamp) for m in late], dtype=np.int64)
        np.testing.assert_allclose([m.position[0] for m in late], tl.state(t).gamma, rtol=0, atol=1e-9)
        model = wing_modal_model(cache_dir=str(tmp_path))
        full = reference_timeline(all_segs, model, max_segments=1000)   # seconds: new frequencies need new plans
        # the wing's messages from 1 s after the servo went quiet (it has caught up with the burst)
        fin = [m for m in modal.decoded(JointState) if stamp_ns(m.header.stamp) > quiet_ns + 1_000_000_000][-30:]
        tm = np.array([stamp_ns(m.header.stamp) for m in fin], dtype=np.int64)
        assert len(fin) == 30, len(fin)
        ref = full.state(tm)
        eta = np.array([list(m.position) for m in fin]).T
        scale = np.abs(ref.eta).max(axis=1, keepdims=True)
        err = np.abs(eta - ref.eta) / np.maximum(scale, 1e-300)
        print(f"wing η after the last of {n_segs} segments vs the core chained through all: max rel. error "
              f"{err.max():.1e} (max |η_1| {scale[0, 0]:.2e})")
        np.testing.assert_allclose(eta, ref.eta, rtol=1e-9, atol=1e-12 * scale.max())
        np.testing.assert_allclose(np.array([list(m.velocity) for m in fin]).T, ref.eta_dot, rtol=1e-9,
                                   atol=1e-10 * np.abs(ref.eta_dot).max())
        assert "was missed" not in wing.output() and "overload" not in wing.output()
        out = servo.output() + wing.output()
        assert "Traceback" not in out and "rejected" not in out
    finally:
        ros.close()
        servo.close()
        wing.close()


def test_launch_file_compiles_and_starts_both_nodes_with_the_config_files(root):
    """launch_ros is not installable here: the file must compile and name what it starts."""
    import ast
    src = (root / "launch" / "efw.launch.py").read_text()
    tree = ast.parse(compile(src, "efw.launch.py", "exec", ast.PyCF_ONLY_AST))
    nodes = [c for c in ast.walk(tree) if isinstance(c, ast.Call) and getattr(c.func, "id", "") == "Node"]
    kw = [{k.arg: getattr(k.value, "value", None) for k in c.keywords} for c in nodes]
    assert [(k["package"], k["executable"], k["name"]) for k in kw] == [
        ("efw_ros", "servo_node", "servo_node"), ("efw_ros", "wing_node", "wing_node")]
    assert "generate_launch_description" in {f.name for f in tree.body if isinstance(f, ast.FunctionDef)}
    for name in ("servo_node.yaml", "wing_node.yaml"):
        assert name in src and (root / "config" / name).is_file()
