"""wing_node as a separate process next to servo_node: the cloud layout, every cloud and modal
state against the core (Timeline chained from the published segments, kinematics) and against
the REP 103 rotation written out here, late start, sim time, QoS, parameters, signals."""
import math
import signal
import time

import numpy as np
import pytest
from nodetools import ROOT, ClockDriver, RosHarness, reference_timeline, run_to_exit, start_node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64, Float64MultiArray

from efw_ros.core.kinematics import deformed_positions, elastic_displacement
from efw_ros.core.model_sources import load_modal_model
from efw_ros.core.servo import FlapCommand
from efw_ros.interfaces.wire import cloud_array, decode_segment, stamp_ns

SEGMENT_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
F32 = 2.0 ** -23  # float32 spacing relative to the value
#: publish_delay_ms of the tests that send commands at random times: the servo -> wing delivery
#: on the shared, loaded test machine took up to ~12 ms (the default 5 ms covers an idle host)
LOADED_DELAY_MS = 20.0


class Rig:
    def __init__(self, wing_params, servo_params=None, start_wing=True, wing_files=()):
        self.ros = RosHarness("wing_test")
        self.wing_files = list(wing_files)
        self.servo = start_node("efw_ros.ros.servo_node", servo_params or {})
        self.wing = None
        self.wing_params = wing_params
        self.segs = self.ros.subscribe("servo/segment", Float64MultiArray, SEGMENT_QOS)
        self.joints = self.ros.subscribe("joint_states", JointState, 1000)
        self.angle = self.ros.publisher("flap_angle_cmd", Float64, QoSProfile(depth=100))
        self.sine = self.ros.publisher("flap_sine_cmd", Float64MultiArray, QoSProfile(depth=100))
        qos = qos_profile_sensor_data if wing_params.get("points_qos") == "sensor_data" else 100
        self.points = self.ros.subscribe("wing/points", PointCloud2, qos)
        self.modal = self.ros.subscribe("wing/modal_state", JointState, 1000)
        assert self.ros.wait_for(lambda: len(self.segs) >= 1 and self.angle.get_subscription_count() >= 1, 30), \
            self.servo.output()
        if start_wing:
            self.start_wing()

    def start_wing(self, wait=True):
        self.wing = start_node("efw_ros.ros.wing_node", self.wing_params, params_files=self.wing_files)
        if wait:
            assert self.ros.wait_for(lambda: len(self.points) >= 2 and len(self.modal) >= 2, 40), self.wing.output()

    def segments(self):
        return [decode_segment(m) for m in self.segs.messages]

    def wait_segments(self, n, timeout=10):
        assert self.ros.wait_for(lambda: len(self.segs) >= n, timeout), self.servo.output()

    def clouds(self):
        return [(stamp_ns(m.header.stamp), cloud_array(m), m) for m in self.points.messages]

    def close(self):
        self.ros.close()
        for p in (self.servo, self.wing):
            if p is not None:
                p.close()


def rep103(nodes, w, gamma):
    """Eq. 62 in the ICS, rotated 180° about x into REP 103, with the FE node coordinates
    (x aft, y out, w up): (−x, −(y cos γ + w sin γ), −y sin γ + w cos γ)."""
    x, y = nodes[:, 0], nodes[:, 1]
    return np.column_stack([-x, -(y * np.cos(gamma) + w * np.sin(gamma)), -y * np.sin(gamma) + w * np.cos(gamma)])


def gamma_from_cloud(nodes, c):
    """γ of a cloud by least squares from −y_c = y cos γ + w sin γ, z_c = w cos γ − y sin γ."""
    y, w = nodes[:, 1], c[:, 3]
    a = np.vstack([np.column_stack([y, w]), np.column_stack([w, -y])])
    b = np.concatenate([-c[:, 1], c[:, 2]])
    (cg, sg), *_ = np.linalg.lstsq(a, b, rcond=None)
    return math.atan2(sg, cg)


def expected_cloud(model, tl, t):
    st = tl.state(int(t))
    w = elastic_displacement(model.shapes, st.eta)
    xyz = deformed_positions(model.nodes, w, st.gamma, frame="rep103")
    return np.column_stack([xyz, w]), st


def assert_f32_close(got, ref):
    tol = F32 * np.abs(ref) + 1e-12
    bad = np.abs(got - ref) > tol
    assert not bad.any(), f"{bad.sum()} values differ beyond float32 rounding; max {np.abs(got - ref).max()}"


def check_clouds(model, rig, segs):
    """Every cloud equals the core's at its stamp, the closed form of the whole segment history
    (the node evaluates a stamp publish_delay_ms after it: no cloud shows a segment continued past
    a newer one's start). Returns the number of clouds."""
    tl = reference_timeline(segs, model)
    clouds = rig.clouds()
    starts = np.array([s.t0_ns for s in segs])
    for t, c, _ in clouds:
        ref, st = expected_cloud(model, tl, t)
        if not np.all(np.abs(c - ref) <= F32 * np.abs(ref) + 1e-12):
            k = int(np.searchsorted(starts, t, side="right")) - 1
            stale = k >= 1 and np.all(np.abs(c - expected_cloud(model, reference_timeline(segs[:k], model), t)[0])
                                      <= F32 * np.abs(ref) + 1e-12)
            raise AssertionError(f"cloud at {t} ns, {(t - starts[k]) * 1e-6:.3f} ms after segment {k} started, "
                                 f"differs from the closed form{' (it is the previous history: stale)' if stale else ''}")
        np.testing.assert_allclose(c[:, :3], rep103(model.nodes, ref[:, 3], st.gamma), rtol=0, atol=1e-6)
    return len(clouds)


def check_modal(rig, tl, messages=None):
    """Every wing/modal_state (η, η̇) equals the closed form at its stamp; the number checked."""
    modal = rig.modal.messages if messages is None else messages
    t = np.array([stamp_ns(m.header.stamp) for m in modal], dtype=np.int64)
    st = tl.state(t)
    np.testing.assert_allclose(np.array([list(m.position) for m in modal]).T, st.eta, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(np.array([list(m.velocity) for m in modal]).T, st.eta_dot, rtol=1e-9, atol=1e-13)
    return len(modal)


def test_cloud_layout_and_values_follow_the_core(model, cache_dir):
    rig = Rig({"cache_dir": cache_dir, "publish_delay_ms": LOADED_DELAY_MS})
    try:
        rig.sine.publish(Float64MultiArray(data=[0.3, 2.0]))
        rig.wait_segments(2)
        time.sleep(0.6)
        rig.angle.publish(Float64(data=0.1))
        rig.wait_segments(3)
        time.sleep(0.6)
        segs = rig.segments()
        assert [s.command for s in segs] == [FlapCommand.hold(0.0), FlapCommand.sine(0.3, 2.0), FlapCommand.hold(0.1)]
        _, _, m = rig.clouds()[-1]
        assert [(f.name, f.offset, f.datatype, f.count) for f in m.fields] == [
            ("x", 0, 7, 1), ("y", 4, 7, 1), ("z", 8, 7, 1), ("w", 12, 7, 1)]
        assert (m.height, m.width, m.point_step, m.row_step) == (1, 416, 16, 16 * 416)
        assert m.is_dense and not m.is_bigendian and m.header.frame_id == "wing_hinge"
        assert model.n_nodes == 416
        assert check_clouds(model, rig, segs) > 80
        # the modal state at each stamp, and the clouds carry a real deformation
        assert list(rig.modal.messages[0].name) == [f"mode_{r}" for r in range(1, 11)]
        assert check_modal(rig, reference_timeline(segs, model)) > 80
        assert np.abs(np.array([c[:, 3] for _, c, _ in rig.clouds()])).max() > 1e-4  # w of ~ a tenth of a mm
        assert "Traceback" not in rig.wing.output()
    finally:
        rig.close()


def test_commands_close_to_the_sample_times_are_never_stale(model, cache_dir):
    """Holds and sines sent at random instants up to 6 ms before the wing's sample
    times (the grid read from the stamps; the test, the servo and the wing share the system
    clock): every cloud and modal state is the closed form of the whole segment history at its
    stamp, also the ones stamped just after a segment's start. The rule holds for segments that
    reach the wing within publish_delay_ms; on this shared 2-CPU machine under load the servo →
    wing delivery occasionally exceeded the default 5 ms (1 stale cloud in ~10 runs; up to 12 ms
    seen), so the test runs with LOADED_DELAY_MS and prints the segment latency it saw itself."""
    rig = Rig({"cache_dir": cache_dir, "publish_delay_ms": LOADED_DELAY_MS})
    rng = np.random.default_rng(12)
    try:
        period = 10_000_000
        phase = rig.clouds()[-1][0] % period
        for _ in range(40):
            if rng.uniform() < 0.5:
                cmd = Float64MultiArray(data=[float(rng.uniform(0.05, 0.3)), float(rng.uniform(0.5, 3.0))])
                pub = rig.sine
            else:
                cmd, pub = Float64(data=float(rng.uniform(-0.3, 0.3))), rig.angle
            now = time.time_ns()
            grid = now + 30_000_000 + rng.integers(0, 5) * period
            grid += (phase - grid) % period
            target = grid + int(rng.uniform(-6e6, 0.0))  # the servo receives it 1-3 ms later
            while time.time_ns() < target:
                time.sleep(max(0.0, (target - time.time_ns()) * 1e-9 - 0.002) or 0.0)
            pub.publish(cmd)
        rig.wait_segments(41)
        time.sleep(0.3)
        segs = rig.segments()
        assert len(segs) == 41
        stamps = np.array([c[0] for c in rig.clouds()], dtype=np.int64)
        assert np.all(stamps % period == phase)                               # on the grid
        after = [int(np.sum((stamps >= s.t0_ns) & (stamps < s.t0_ns + 5_000_000))) for s in segs[1:]]
        print("segment starts before a cloud stamp [ms]:", sorted(((phase - s.t0_ns) % period) * 1e-6 for s in segs[1:]))
        off = time.time_ns() - time.monotonic_ns()
        lat = [(r + off - decode_segment(m).t0_ns) * 1e-6 for r, m in rig.segs.items[1:]]
        print(f"segment t0 -> this process: median {np.median(lat):.2f} ms, max {max(lat):.2f} ms")
        assert sum(after) >= 10, after                  # many clouds stamped within 5 ms after a segment start
        assert check_clouds(model, rig, segs) > 200
        assert check_modal(rig, reference_timeline(segs, model)) > 200
    finally:
        rig.close()


def test_late_wing_receives_the_recent_segments_and_chains_them(model, cache_dir):
    """servo/segment keeps the recent segments (transient local, depth SEGMENT_HISTORY): a wing
    started late chains them from the servo's initial hold at rest, exactly."""
    rig = Rig({"cache_dir": cache_dir}, start_wing=False)
    try:
        rig.sine.publish(Float64MultiArray(data=[0.2, 1.5, 0.05]))
        rig.wait_segments(2)
        time.sleep(1.0)
        rig.start_wing()
        time.sleep(0.5)
        segs = rig.segments()
        assert len(segs) == 2
        assert check_clouds(model, rig, segs) > 20
        assert min(t for t, _, _ in rig.clouds()) > segs[1].t0_ns + 900_000_000   # it did start late
        assert "does not start at rest" not in rig.wing.output()
        # and its γ equals the servo's (servo joint_states interpolated by the closed form)
        tl = reference_timeline(segs)
        for t, c, _ in rig.clouds()[:5]:
            assert abs(gamma_from_cloud(model.nodes, c) - tl.state(int(t)).gamma) < 2e-6
    finally:
        rig.close()


def test_sim_time_stamps_follow_clock_and_gammas_agree(model, cache_dir):
    rig = Rig({"cache_dir": cache_dir, "use_sim_time": True}, {"use_sim_time": True, "publish_rate_hz": 100.0},
              start_wing=False)
    try:
        clock = ClockDriver(rig.ros)
        rig.start_wing(wait=False)
        t = 1_000_000_000_000  # 1000 s
        published = set()

        def step(n, dt=10_000_000):
            nonlocal t
            for _ in range(n):
                t += dt
                clock.set(t)
                published.add(t)
                time.sleep(0.015)

        assert rig.ros.wait_for(lambda: (step(1) or True) and len(rig.points) >= 3, 40), rig.wing.output()
        rig.sine.publish(Float64MultiArray(data=[0.4, 1.0]))
        step(40)
        rig.angle.publish(Float64(data=0.5))
        assert rig.ros.wait_for(lambda: len(rig.segs) >= 3, 5)
        rig.angle.publish(Float64(data=-0.2))  # at the same clock value: replaces the hold at 0.5
        assert rig.ros.wait_for(lambda: len(rig.segs) >= 4, 5)
        step(40)
        time.sleep(0.2)
        segs = rig.segments()
        assert len(segs) == 4 and segs[2].t0_ns == segs[3].t0_ns and segs[3].command == FlapCommand.hold(-0.2)
        assert segs[1].t0_ns in published and segs[2].t0_ns in published
        servo_t = {stamp_ns(m.header.stamp): m.position[0] for m in rig.joints.messages}
        clouds = rig.clouds()
        assert set(servo_t) <= published and {c[0] for c in clouds} <= published
        check_clouds(model, rig, segs)     # a stamp is evaluated a /clock step later, its segments received
        common = sorted(set(servo_t) & {c[0] for c in clouds} & {x for x in published if x > segs[1].t0_ns})
        assert len(common) >= 60
        by_t = {c[0]: c[1] for c in clouds}
        g_servo = np.array([servo_t[x] for x in common])
        g_wing = np.array([gamma_from_cloud(model.nodes, by_t[x]) for x in common])
        np.testing.assert_allclose(g_wing, g_servo, rtol=0, atol=2e-6)
        assert np.ptp(g_servo) > 0.3
        # the clock jumps back into the sine segment: both nodes warn and continue from their
        # history's state there (the sine continued, the later holds dropped), never NaN
        t_jump = segs[1].t0_ns + 205_000_000
        assert t_jump < segs[2].t0_ns
        t = t_jump
        k_pts, k_modal, k_joints = len(rig.points), len(rig.modal), len(rig.joints)
        clock.set(t)
        published.add(t)
        time.sleep(0.05)
        step(30)
        assert rig.ros.wait_for(lambda: len(rig.points) >= k_pts + 25 and len(rig.segs) >= 5, 10), rig.wing.output()
        time.sleep(0.1)
        again = rig.segments()[4]
        assert (again.t0_ns, again.command, again.gamma0) == (segs[1].t0_ns, segs[1].command, segs[1].gamma0)
        history = reference_timeline(segs[:2], model)        # the sine segment continued
        after = [(s, c) for s, c, _ in rig.clouds()[k_pts:] if s >= t_jump]
        assert len(after) >= 25 and all(s <= t for s, _ in after)
        for s, c in after:
            assert np.all(np.isfinite(c))
            ref, st = expected_cloud(model, history, s)
            assert_f32_close(c, ref)
        modal = [m for m in rig.modal.messages[k_modal:] if stamp_ns(m.header.stamp) >= t_jump]
        tm = np.array([stamp_ns(m.header.stamp) for m in modal], dtype=np.int64)
        np.testing.assert_allclose(np.array([list(m.position) for m in modal]).T, history.state(tm).eta,
                                   rtol=1e-9, atol=1e-15)
        joints = [m for m in rig.joints.messages[k_joints:] if stamp_ns(m.header.stamp) >= t_jump]
        tj = np.array([stamp_ns(m.header.stamp) for m in joints], dtype=np.int64)
        assert len(joints) >= 25
        np.testing.assert_allclose([m.position[0] for m in joints], history.state(tj).gamma, rtol=0, atol=1e-9)
        assert np.abs(history.state(tj).eta).max() > 1e-5                   # a deformed, moving wing
        assert "clock jumped back" in rig.servo.output() and "clock jumped back" in rig.wing.output()
        assert rig.servo.alive() and rig.wing.alive()
    finally:
        rig.close()


def test_segments_from_the_past_truncate_and_a_jump_before_the_history_rests(model, cache_dir):
    """A stand-in servo publishes the segments (exact times, no servo_node): a first segment not at
    rest starts the modes at rest (warned); a segment older than the wing's current one truncates
    the history there and chains from its state; a clock jump back before the kept history
    restarts the wing at rest, holding the last command's angle."""
    from efw_ros.core.servo import Servo
    from efw_ros.interfaces.wire import ServoSegment
    from efw_ros.ros.messages import encode_segment
    ros = RosHarness("wing_past_test")
    wing = None
    try:
        pub = ros.publisher("servo/segment", Float64MultiArray, SEGMENT_QOS)
        points = ros.subscribe("wing/points", PointCloud2, 1000)
        modal = ros.subscribe("wing/modal_state", JointState, 1000)
        clock = ClockDriver(ros)
        servo = Servo(0.5, 6.0)
        t = 1_000_000_000_000
        clock.set(t)
        wing = start_node("efw_ros.ros.wing_node", {"cache_dir": cache_dir, "use_sim_time": True})
        segs = [ServoSegment(t, FlapCommand.hold(0.1), servo, 0.1, 0.05)]     # not at rest: modes start at rest
        pub.publish(encode_segment(segs[0]))

        def step(n):
            nonlocal t
            for _ in range(n):
                t += 10_000_000
                clock.set(t)
                time.sleep(0.015)

        assert ros.wait_for(lambda: (step(1) or True) and len(points) >= 3, 40), wing.output()

        def publish(t0, cmd):
            st = reference_timeline(segs).state(t0)
            segs.append(ServoSegment(t0, cmd, servo, float(st.gamma), float(st.gamma_dot)))
            pub.publish(encode_segment(segs[-1]))

        t_b = t + 5_000_000
        publish(t_b, FlapCommand.sine(0.3, 2.0))
        step(30)
        publish(t + 5_000_000, FlapCommand.hold(0.0))
        step(20)
        # from the past: in the middle of the sine (the hold just sent is dropped)
        t_d = t_b + 150_000_000
        segs = segs[:2]
        publish(t_d, FlapCommand.hold(-0.2))
        time.sleep(0.1)
        k = len(points)
        t_from = t + 10_000_000
        step(30)
        assert ros.wait_for(lambda: len(points) >= k + 25, 10)
        history = reference_timeline(segs, model)
        fresh = [(stamp_ns(m.header.stamp), cloud_array(m)) for m in points.messages[k:]]
        fresh = [(s, c) for s, c in fresh if s >= t_from]
        assert len(fresh) >= 25
        for s, c in fresh:
            ref, _ = expected_cloud(model, history, s)
            assert_f32_close(c, ref)
        assert "older than the current one" in wing.output() and "does not start at rest" in wing.output()
        # the clock goes back before the kept history (it starts at 1000 s)
        t = 500_000_000_000
        k, km = len(points), len(modal)
        clock.set(t)
        time.sleep(0.05)
        step(20)
        assert ros.wait_for(lambda: len(points) >= k + 15, 10), wing.output()
        late = [(stamp_ns(m.header.stamp), cloud_array(m)) for m in points.messages[k:]]
        late = [(s, c) for s, c in late if s < 1_000_000_000_000]
        assert len(late) >= 15
        nodes = model.nodes
        for _, c in late:
            assert np.all(np.isfinite(c)) and np.all(c[:, 3] == 0.0)        # modes exactly at rest
            assert abs(gamma_from_cloud(nodes, c) - (-0.2)) < 1e-6           # holding the last command's angle
        rest = [m for m in modal.messages[km:] if stamp_ns(m.header.stamp) < 1_000_000_000_000]
        assert rest and all(np.all(np.array(m.position) == 0.0) and np.all(np.array(m.velocity) == 0.0) for m in rest)
        assert "before the kept history" in wing.output() and wing.alive()
        assert "Traceback" not in wing.output()
    finally:
        ros.close()
        if wing is not None:
            wing.close()


def test_modes_file_damping_and_sensor_data_qos(tmp_path, model):
    path = tmp_path / "wing4.npz"
    model.truncated(4).save(path)
    params = {"modes_file": str(path), "n_modes": 3, "modal_damping": [0.02, 0.03, 0.04],
              "points_qos": "sensor_data", "frame_id": "left_wing", "publish_rate_hz": 50.0,
              "publish_delay_ms": LOADED_DELAY_MS}
    rig = Rig(params)
    reliable = rig.ros.subscribe("wing/points", PointCloud2, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    try:
        rig.sine.publish(Float64MultiArray(data=[0.3, 3.0]))
        rig.wait_segments(2)
        time.sleep(0.8)
        ref_model = load_modal_model(path).truncated(3).with_damping([0.02, 0.03, 0.04])
        segs = rig.segments()
        assert check_clouds(ref_model, rig, segs) > 20
        assert rig.clouds()[0][2].header.frame_id == "left_wing"
        m = rig.modal.messages[-1]
        assert list(m.name) == ["mode_1", "mode_2", "mode_3"]
        assert len(reliable) == 0  # best-effort publisher, reliable subscriber: incompatible
    finally:
        rig.close()


@pytest.mark.parametrize("params, text", [
    ({"modes_file": "/nonexistent/modes.npz"}, "modes.npz"),
    ({"modes_file": str(ROOT / "config" / "paper_modes.yaml")}, "no mode shapes"),
    ({"wing_config": "BAD_YAML"}, "malformed YAML"),
    ({"wing_config": str(ROOT / "config" / "rrs_wing.yaml"), "modes_file": "x.npz"}, "either"),
    ({"n_modes": 0}, "n_modes"),
    ({"modal_damping": [0.07, 0.05]}, "modal_damping"),
    ({"modal_damping": [1.5]}, "modal_damping"),
    ({"points_qos": "fast"}, "points_qos"),
    ({"publish_rate_hz": 0.0}, "publish_rate_hz"),
])
def test_bad_parameters_exit_nonzero_with_a_clear_message(tmp_path, cache_dir, params, text):
    params = dict(params, cache_dir=cache_dir)
    if params.get("wing_config") == "BAD_YAML":
        bad = tmp_path / "bad_wing.yaml"
        bad.write_text("plate: {chord: 0.3, span: [0.5\n")
        params["wing_config"] = str(bad)
    rc, out = run_to_exit("efw_ros.ros.wing_node", params, timeout=60)
    assert rc == 2, out
    fatal = [ln for ln in out.splitlines() if "[FATAL]" in ln]
    assert len(fatal) == 1 and text in fatal[0], out
    assert "Traceback" not in out


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_params_file_then_signal_exits_zero_without_traceback(cache_dir, sig):
    rig = Rig({"cache_dir": cache_dir}, wing_files=[ROOT / "config" / "wing_node.yaml"])
    try:
        import yaml
        cfg = yaml.safe_load((ROOT / "config" / "wing_node.yaml").read_text())["/**/wing_node"]["ros__parameters"]
        got = rig.ros.get_parameters("wing_node", list(cfg))
        assert got == dict(cfg, cache_dir=cache_dir)
        r = rig.ros.set_parameters("wing_node", {"n_modes": 4})[0]
        assert not r.successful and "read-only" in r.reason.lower()
        rc = rig.wing.stop(sig)
        out = rig.wing.output()
        assert rc == 0, out
        assert "Traceback" not in out and "Exception" not in out
    finally:
        rig.close()
