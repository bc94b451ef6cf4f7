"""wing_node with ``input: joint_states`` as a separate process: fed with servo_node's own
joint_states (200 Hz) it agrees with the segment-driven closed form (Timeline chained from the
servo's segments) within 2e-3 of the peak |w|, and its modal state equals an independent DOP853
integration (rtol 1e-12) of the modes driven by the Hermite interpolant of the received samples
to 1e-9 of the peak; stamps on the grid, never beyond the samples. Bad samples (NaN, inf, no
joint, mismatched lengths, duplicate and older stamps) are rejected, counted and change nothing;
a gap restarts the modes at rest; bad parameters stop the node."""
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nodetools import RosHarness, reference_timeline, run_to_exit, start_node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64MultiArray

from efw_ros.core.kinematics import elastic_displacement
from efw_ros.core.measured import JointStateFollower
from efw_ros.interfaces.wire import cloud_array, decode_segment, stamp_ns
from efw_ros.ros.messages import joint_state

SEGMENT_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
PERIOD = 10_000_000  # the wing's default 100 Hz


def integrate_modes(model, t_ns, g, gd, t_eval_ns):
    """η of the modes η'' + 2ζωη' + ω²η = Γγ̈ from rest at t_ns[0], γ̈ from scipy's
    CubicHermiteSpline of the samples, by DOP853 (rtol 1e-12) interval by interval (γ̈ has kinks
    at the samples), each component scaled by its quasi-static size."""
    om, ze, gim = model.omega, model.zeta, model.gim
    n = om.size
    acc = CubicHermiteSpline((t_ns - t_ns[0]) * 1e-9, g, gd).derivative(2)
    scale = np.concatenate([np.abs(gim) * 50 / om ** 2, np.abs(gim) * 50 / om]) + 1e-12

    def rhs(s, z, a):
        x = z * scale
        return np.concatenate([x[n:], -om ** 2 * x[:n] - 2 * ze * om * x[n:] + gim * float(acc(a + s))]) / scale
    x = np.zeros(2 * n)
    out = np.full((n, t_eval_ns.size), np.nan)
    for k in range(t_ns.size - 1):
        a, b = (t_ns[k] - t_ns[0]) * 1e-9, (t_ns[k + 1] - t_ns[0]) * 1e-9
        sel = (t_eval_ns >= t_ns[k]) & (t_eval_ns < t_ns[k + 1])
        tt = np.append((t_eval_ns[sel] - t_ns[k]) * 1e-9, b - a)
        sol = solve_ivp(rhs, (0.0, b - a), x / scale, method="DOP853", rtol=1e-12, atol=1e-14, t_eval=tt, args=(a,))
        y = sol.y * scale[:, None]
        out[:, sel] = y[:n, :-1]
        x = y[:, -1]
    return out


def diagnostics_values(inbox):
    """The key values of the wing's last /diagnostics status."""
    for m in reversed(inbox.messages):
        for s in m.status:
            if s.name.endswith(": wing"):
                return {kv.key: kv.value for kv in s.values}
    return {}


def test_servo_joint_states_drive_the_wing_like_the_segments(model, cache_dir):
    ros = RosHarness("wing_js_test")
    servo = start_node("efw_ros.ros.servo_node", {})
    wing = start_node("efw_ros.ros.wing_node", {"cache_dir": cache_dir, "input": "joint_states"})
    try:
        segs = ros.subscribe("servo/segment", Float64MultiArray, SEGMENT_QOS)
        joints = ros.subscribe("joint_states", JointState, 2000)
        points = ros.subscribe("wing/points", PointCloud2, 1000)
        modal = ros.subscribe("wing/modal_state", JointState, 1000)
        sine = ros.publisher("flap_sine_cmd", Float64MultiArray, 10)
        # the servo holds at rest before the sine: the wing's modes, started at rest at its first
        # sample, are then exact from that sample on
        assert ros.wait_for(lambda: len(points) >= 5 and sine.get_subscription_count() >= 1, 40), wing.output()
        sine.publish(Float64MultiArray(data=[0.5236, 1.0]))          # the paper's 30°, 1 Hz
        assert ros.wait_for(lambda: len(segs) >= 2, 10), servo.output()
        time.sleep(1.6)
        seg = [decode_segment(m) for m in segs.messages]
        assert len(seg) == 2
        t1 = seg[1].t0_ns
        cloud_msgs = points.messages          # before the samples: each cloud's covering sample is then here
        time.sleep(0.1)
        js = [(stamp_ns(m.header.stamp), m.position[0], m.velocity[0]) for m in joints.messages]
        tj = np.array([s[0] for s in js], dtype=np.int64)
        assert np.all(np.diff(tj) == 5_000_000)                       # 200 Hz, none lost
        # the wing's stamps: on its grid, never beyond the samples it had
        clouds = [(stamp_ns(m.header.stamp), cloud_array(m)) for m in cloud_msgs]
        tc = np.array([c[0] for c in clouds], dtype=np.int64)
        assert np.all(np.diff(tc) == PERIOD) and tc[-1] <= tj[-1]
        # 1. against the segment-driven closed form: w at every node within 2e-3 of the peak |w|
        tl = reference_timeline(seg, model)
        later = tc >= t1
        w_ref = elastic_displacement(model.shapes, tl.state(tc[later]).eta)          # (stamps, nodes)
        w_got = np.array([c[:, 3] for (t, c) in clouds if t >= t1])
        peak = np.abs(w_ref).max()
        assert peak > 0.02 and w_got.shape[0] >= 120
        err = np.abs(w_got - w_ref).max() / peak
        print(f"joint-state-driven wing vs the segments' closed form: {err:.2e} of the peak |w| ({peak:.4g} m)")
        assert err <= 2e-3
        # 2. against DOP853 of the modes driven by the Hermite interpolant of the same samples, from
        # the last sample at rest before the sine (the servo's hold: η = 0 there exactly)
        k0 = int(np.searchsorted(tj, t1, side="right")) - 1
        tm = np.array([stamp_ns(m.header.stamp) for m in modal.messages], dtype=np.int64)
        eta = np.array([list(m.position) for m in modal.messages]).T
        sel = (tm >= tj[k0]) & (tm < tj[-1])      # the modal states the collected samples cover
        g = np.array([s[1] for s in js])[k0:]
        gd = np.array([s[2] for s in js])[k0:]
        assert g[0] == 0.0 and gd[0] == 0.0
        ref = integrate_modes(model, tj[k0:], g, gd, tm[sel])
        assert np.all(np.isfinite(ref)) and sel.sum() >= 120
        rel = np.abs(eta[:, sel] - ref).max(axis=1) / np.abs(ref).max(axis=1)
        print("η vs DOP853, relative per mode:", np.array2string(rel, precision=2))
        assert rel.max() <= 1e-9
        off = time.time_ns() - time.monotonic_ns()
        lag = np.array([(r + off - stamp_ns(m.header.stamp)) * 1e-6 for r, m in points.items])
        print(f"lag from stamp to arrival: p50 {np.percentile(lag, 50):.2f} ms, p99 {np.percentile(lag, 99):.2f} ms")
        assert "Traceback" not in wing.output() and "rejected" not in wing.output()
    finally:
        ros.close()
        servo.close()
        wing.close()


def test_bad_samples_change_nothing_and_a_gap_restarts_at_rest(model, cache_dir):
    """The test is the robot: 200 Hz samples of a flapping angle stamped with the shared system
    clock, six bad ones among them, then a 0.25 s gap. The wing's modal state equals a
    JointStateFollower fed with the good samples only (whose exactness test_measured.py shows
    against DOP853), across the gap too (restarted at rest there, no stamp inside the gap)."""
    ros = RosHarness("wing_js_bad_test")
    wing = start_node("efw_ros.ros.wing_node", {"cache_dir": cache_dir, "input": "joint_states",
                                                "joint_name": "left_flap"})
    try:
        pub = ros.publisher("joint_states", JointState, QoSProfile(depth=1000))
        modal = ros.subscribe("wing/modal_state", JointState, 1000)
        diag = ros.subscribe("/diagnostics", DiagnosticArray, 100)
        assert ros.wait_for(lambda: pub.get_subscription_count() >= 1, 40), wing.output()
        ref = JointStateFollower.from_model(model)
        good = []
        t_start = time.time_ns()

        def sample(t):
            s = (t - t_start) * 1e-9
            return 0.3 * np.sin(2 * np.pi * 2.0 * s) ** 2, 0.3 * 2 * np.pi * 2.0 * np.sin(2 * np.pi * 4.0 * s)

        def send(t, names=("elbow", "left_flap"), pos=None, vel=None):
            g, gd = sample(t)
            pos = [0.1, g] if pos is None else pos
            vel = [0.0, gd] if vel is None else vel
            pub.publish(joint_state(t, names, pos, vel))

        bad = [
            lambda t, last: send(t, pos=[0.1, float("nan")]),
            lambda t, last: send(t, vel=[0.0, float("inf")]),
            lambda t, last: send(t, names=("elbow", "right_flap")),
            lambda t, last: send(t, pos=[0.2]),
            lambda t, last: send(last, pos=[0.1, 0.25]),               # duplicate stamp, another angle
            lambda t, last: send(last - 3_000_000, pos=[0.1, -0.2]),     # older than the newest
        ]
        # at rest until the wing's modal state reaches this process (its publisher matched)
        while len(modal) < 3:
            t = time.time_ns()
            pub.publish(joint_state(t, ("elbow", "left_flap"), [0.1, 0.0], [0.0, 0.0]))
            good.append((t, 0.0, 0.0))
            ref.add(t, 0.0, 0.0)
            assert len(good) < 2000, wing.output()
            time.sleep(0.005)
        n_rest = len(good)
        t_start = time.time_ns()                 # the motion from here: γ = γ̇ = 0 at its start
        t_gap = None
        for k in range(160):
            t = time.time_ns()
            if k == 100:                                               # the gap
                time.sleep(0.25)
                t_gap = (good[-1][0], time.time_ns())
                t = t_gap[1]
            if k in (30, 40, 50, 60, 70, 80):
                bad[(k - 30) // 10](t + 1, good[-1][0])
            g, gd = sample(t)
            send(t)
            good.append((t, g, gd))
            ref.add(t, g, gd)
            time.sleep(0.005)
        time.sleep(0.3)
        assert ros.wait_for(lambda: diagnostics_values(diag).get("joint_states samples taken") == str(160 + n_rest),
                            3), diagnostics_values(diag)
        v = diagnostics_values(diag)
        assert v["joint_states samples rejected"] == "6" and v["modes restarted at rest"] == "1", v
        out = wing.output()
        assert "rejected" in out and "restarting the modes at rest" in out and wing.alive()
        tm = np.array([stamp_ns(m.header.stamp) for m in modal.messages], dtype=np.int64)
        eta = np.array([list(m.position) for m in modal.messages]).T
        eta_dot = np.array([list(m.velocity) for m in modal.messages]).T
        assert len(tm) >= 60 and np.all(np.diff(tm) % PERIOD == 0)
        assert not np.any((tm > t_gap[0]) & (tm < t_gap[1]))           # nothing across the gap
        assert np.sum(tm >= t_gap[1]) >= 25 and tm[-1] <= good[-1][0]
        st = ref.state(tm)
        np.testing.assert_allclose(eta, st.eta, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(eta_dot, st.eta_dot, rtol=1e-9, atol=1e-13)
        # after the gap the modes started at rest: the first stamps' η is small against the run's
        after = tm >= t_gap[1]
        assert np.abs(eta[:, after][:, 0]).max() < 0.2 * np.abs(eta[:, after]).max()
        assert np.abs(eta).max() > 1e-4
    finally:
        ros.close()
        wing.close()


def test_sim_time_clock_jump_back_restarts_at_rest(model, cache_dir):
    """Sim time: the clock and the samples' stamps advance together in 5 ms steps, then the clock
    jumps back 0.2 s (into the kept samples) and the samples follow it: the wing warns, restarts
    the modes at rest from the first sample after the jump (not rejected as old), its grid
    restarts there, and its modal state equals a follower fed with the samples after the jump;
    never NaN."""
    from nodetools import ClockDriver
    ros = RosHarness("wing_js_clock_test")
    wing = None
    try:
        clock = ClockDriver(ros)
        pub = ros.publisher("joint_states", JointState, QoSProfile(depth=1000))
        modal = ros.subscribe("wing/modal_state", JointState, 1000)
        t = 1_000_000_000_000
        clock.set(t)
        wing = start_node("efw_ros.ros.wing_node", {"cache_dir": cache_dir, "input": "joint_states",
                                                    "use_sim_time": True})
        assert ros.wait_for(lambda: pub.get_subscription_count() >= 1, 40), wing.output()
        time.sleep(0.5)

        def gamma(t):
            s = t * 1e-9
            return 0.2 * np.sin(2 * np.pi * 3.0 * s), 0.2 * 2 * np.pi * 3.0 * np.cos(2 * np.pi * 3.0 * s)

        def run(t, n, follower=None):
            for _ in range(n):
                clock.set(t)
                time.sleep(0.002)
                g, gd = gamma(t)
                pub.publish(joint_state(t, ("flap",), [g], [gd]))
                if follower is not None:
                    follower.add(t, g, gd)
                time.sleep(0.006)
                t += 5_000_000
            return t

        t = run(t, 80)
        assert ros.wait_for(lambda: len(modal) >= 20, 5), wing.output()
        k = len(modal)
        t_back = t - 200_000_000
        after = JointStateFollower.from_model(model)
        run(t_back, 60, after)
        time.sleep(0.2)
        out = wing.output()
        assert "clock jumped back" in out and "rejected" not in out, out
        msgs = modal.messages[k:]
        s = [stamp_ns(m.header.stamp) for m in msgs]
        jump = next((j for j in range(1, len(s)) if s[j] < s[j - 1]), 0)    # a pre-jump message arriving late
        msgs = [m for m in msgs[jump:] if stamp_ns(m.header.stamp) < t]
        tm = np.array([stamp_ns(m.header.stamp) for m in msgs], dtype=np.int64)
        assert len(tm) >= 20 and tm[0] >= t_back and np.all(np.diff(tm) == PERIOD)
        eta = np.array([list(m.position) for m in msgs]).T
        assert np.all(np.isfinite(eta)) and np.abs(eta).max() > 1e-5
        st = after.state(tm)
        np.testing.assert_allclose(eta, st.eta, rtol=1e-9, atol=1e-15)
        assert wing.alive()
    finally:
        ros.close()
        if wing is not None:
            wing.close()


def test_a_recorded_joint_state_driven_run_is_reanalysed(tmp_path, model, cache_dir):
    """efw record of a wing_node with input joint_states (no servo_node, no servo/segment): efw
    analyze replays the recorded joint_states through the node's rules and finds every cloud,
    modal state and wrench equal to it (float32 / 1e-9), the gap's restart included; with another
    damping the same bag does not match (the check can fail)."""
    from nodetools import NodeProcess

    from efw_ros.analysis.bag import read_bag
    from efw_ros.analysis.reevaluation import POINT_TOL, W_TOL, reevaluate
    from efw_ros.analysis.report import analyze
    bag = tmp_path / "bag"
    ros = RosHarness("wing_js_record_test")
    rec = NodeProcess("efw_ros.cli", args=["record", "--out", str(bag), "joint_states", "wing/points",
                                           "wing/modal_state", "wing/hinge_wrench"])
    wing = start_node("efw_ros.ros.wing_node", {"cache_dir": cache_dir, "input": "joint_states", "mesh_rate_hz": 0.0})
    try:
        assert ros.wait_for(lambda: "recording into" in rec.output() or not rec.alive(), 30), rec.output()
        pub = ros.publisher("joint_states", JointState, QoSProfile(depth=1000))
        outs = ("/wing/points", "/wing/modal_state", "/wing/hinge_wrench")     # the recorder subscribed to them
        assert ros.wait_for(lambda: pub.get_subscription_count() >= 2 and
                            all(ros.node.count_subscribers(o) >= 1 for o in outs), 40), (wing.output(), rec.output())
        # the wing at rest until its outputs reach this process, and 0.5 s more (the recorder's
        # subscriptions are matched by then: clouds published before that would be lost)
        seen = ros.subscribe("wing/modal_state", JointState, 1000)
        sent, t_warm = 0, None
        while t_warm is None or time.monotonic() < t_warm + 0.5:
            pub.publish(joint_state(time.time_ns(), ("flap",), [0.0], [0.0]))
            sent += 1
            if t_warm is None and len(seen) >= 5:
                t_warm = time.monotonic()
            assert sent < 2000, wing.output()
            time.sleep(0.005)
        t0 = time.time_ns()
        for k in range(300):
            if k == 200:
                time.sleep(0.2)                                        # a gap: restart at rest
            t = time.time_ns()
            s = (t - t0) * 1e-9
            g, gd = 0.4 * np.sin(np.pi * 2.0 * s) ** 2, 0.4 * 2 * np.pi * np.sin(2 * np.pi * 2.0 * s)
            pub.publish(joint_state(t, ("flap",), [g], [gd]))
            sent += 1
            time.sleep(0.005)
        time.sleep(1.0)
        assert rec.stop() == 0, rec.output()
    finally:
        ros.close()
        rec.close()
        wing.close()
    a = analyze(bag, tmp_path / "out", model, gif=False)
    r = a.reevaluation
    assert (r.input, r.n_samples, r.n_samples_rejected, r.n_restarts) == ("joint_states", sent, 0, 1)
    # (the recorder, a Python process, can lag on a loaded machine and lose the oldest clouds of a
    # burst: every one it wrote is checked)
    assert a.recording.points_t_ns.size >= 50 and r.n_wrench >= 50, (a.recording.points_t_ns - t0) * 1e-9
    assert r.points_xyz <= POINT_TOL and r.points_w <= W_TOL and r.eta_rel <= 1e-9, r
    assert r.wrench_settled <= 1e-9 * np.abs(a.recording.wrench).max() and r.n_unexplained == 0, r
    assert np.abs(a.recording.eta).max() > 1e-4                   # a moving wing
    text = (tmp_path / "out" / "report.md").read_text()
    assert "## Input: measured joint_states" in text and f"from the {sent} recorded samples" in text
    assert "1 restart(s) at rest after a gap" in text and "messages equal to neither: 0" in text
    other = reevaluate(read_bag(bag), model.with_damping([0.05] * model.n_modes))
    assert other.n_unexplained > 50 and other.eta_rel > 1e-3


@pytest.mark.parametrize("params, text", [
    ({"input": "joints"}, "input"),
    ({"input": "joint_states", "max_sample_gap_s": 0.0}, "max_sample_gap_s"),
    ({"publish_delay_ms": -1.0}, "publish_delay_ms"),
])
def test_bad_input_parameters_exit_nonzero(cache_dir, params, text):
    rc, out = run_to_exit("efw_ros.ros.wing_node", dict(params, cache_dir=cache_dir), timeout=60)
    assert rc == 2, out
    fatal = [ln for ln in out.splitlines() if "[FATAL]" in ln]
    assert len(fatal) == 1 and text in fatal[0], out
