"""servo_node as a separate process: joint_states against the closed form of Eq. 17 (analytic step
response, solve_ivp, the core Timeline chained from the published segments), command validation,
parameters, signals."""
import math
import signal
import time

import numpy as np
import pytest
from nodetools import ROOT, RosHarness, reference_timeline, run_to_exit, start_node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from scipy.integrate import solve_ivp
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray

from efw_ros.core.servo import FlapCommand, Servo
from efw_ros.interfaces.wire import decode_segment, stamp_ns

SEGMENT_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
ZETA_C, OMEGA_C = 0.5, 6.0


class ServoRig:
    """A servo_node process plus a harness subscribed to its outputs."""

    def __init__(self, params=None, **kwargs):
        self.node = start_node("efw_ros.ros.servo_node", params, **kwargs)
        self.ros = RosHarness("servo_test")
        self.joints = self.ros.subscribe("joint_states", JointState, 1000)
        self.segs = self.ros.subscribe("servo/segment", Float64MultiArray, SEGMENT_QOS)
        self.angle = self.ros.publisher("flap_angle_cmd", Float64, QoSProfile(depth=100))
        self.sine = self.ros.publisher("flap_sine_cmd", Float64MultiArray, QoSProfile(depth=100))
        ok = (self.ros.wait_for(lambda: len(self.segs) >= 1 and len(self.joints) >= 3, 30)
              and self.ros.wait_for_subscribers(self.angle) and self.ros.wait_for_subscribers(self.sine))
        assert ok, f"servo_node did not come up:\n{self.node.output()}"

    def segments(self):
        return [decode_segment(m) for m in self.segs.messages]

    def wait_segments(self, n, timeout=10):
        assert self.ros.wait_for(lambda: len(self.segs) >= n, timeout), \
            f"{len(self.segs)} segments, expected {n}:\n{self.node.output()}"

    def send_angle(self, a):
        self.angle.publish(Float64(data=float(a)))

    def send_sine(self, *values):
        self.sine.publish(Float64MultiArray(data=[float(v) for v in values]))

    def joint_samples(self, t_from=0):
        """(stamps ns int64, γ, γ̇) of the joint states stamped at or after t_from."""
        rows = [(stamp_ns(m.header.stamp), m.position[0], m.velocity[0]) for m in self.joints.messages]
        rows = [r for r in rows if r[0] >= t_from]
        t = np.array([r[0] for r in rows], dtype=np.int64)
        return t, np.array([r[1] for r in rows]), np.array([r[2] for r in rows])

    def close(self):
        self.ros.close()
        self.node.close()


@pytest.fixture
def rig():
    r = ServoRig({"zeta_c": ZETA_C, "omega_c": OMEGA_C})
    yield r
    r.close()


def step_response(tau, g0, gc, z=ZETA_C, w=OMEGA_C):
    """Eq. 17 from rest at g0 to a step gc: γ = gc + (g0-gc) e^{-ζωτ}(cos ω_d τ + ζ/√(1-ζ²) sin ω_d τ),
    γ̇ = (gc-g0) ω/√(1-ζ²) e^{-ζωτ} sin ω_d τ (underdamped)."""
    wd = w * math.sqrt(1 - z * z)
    e = np.exp(-z * w * tau)
    g = gc + (g0 - gc) * e * (np.cos(wd * tau) + z / math.sqrt(1 - z * z) * np.sin(wd * tau))
    gd = (gc - g0) * w / math.sqrt(1 - z * z) * e * np.sin(wd * tau)
    return g, gd


def test_step_joint_states_equal_the_analytic_step_response(rig):
    rig.send_angle(0.4)
    rig.wait_segments(2)
    time.sleep(1.2)
    init, step = rig.segments()[:2]
    assert init.command == FlapCommand.hold(0.0) and init.gamma0 == 0.0 and init.gamma_dot0 == 0.0
    assert step.command == FlapCommand.hold(0.4) and step.servo == Servo(ZETA_C, OMEGA_C)
    assert abs(step.gamma0) < 1e-15 and abs(step.gamma_dot0) < 1e-15  # from rest
    t, g, gd = rig.joint_samples(step.t0_ns)
    assert t.size > 100
    assert all(list(m.name) == ["flap"] and len(m.effort) == 0 for m in rig.joints.messages)
    g_ref, gd_ref = step_response((t - step.t0_ns) * 1e-9, 0.0, 0.4)
    np.testing.assert_allclose(g, g_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(gd, gd_ref, rtol=0, atol=1e-9)
    assert g.max() > 0.45  # the ζ=0.5 overshoot (16 %) is in the data
    tb, gb, gdb = rig.joint_samples()
    before = tb < step.t0_ns
    assert before.sum() >= 3 and np.all(gb[before] == 0.0) and np.all(gdb[before] == 0.0)


def test_sine_then_hold_follow_the_chained_closed_form_and_solve_ivp(rig):
    rig.send_sine(0.3, 2.0, 0.1)
    rig.wait_segments(2)
    time.sleep(0.7)
    rig.send_angle(0.2)
    rig.wait_segments(3)
    time.sleep(0.6)
    segs = rig.segments()
    assert [s.command for s in segs] == [FlapCommand.hold(0.0), FlapCommand.sine(0.3, 2.0, offset=0.1),
                                         FlapCommand.hold(0.2)]
    tl = reference_timeline(segs)  # also checks each segment starts where the previous one ended
    t, g, gd = rig.joint_samples()
    st = tl.state(t)
    np.testing.assert_allclose(g, st.gamma, rtol=0, atol=1e-9)
    np.testing.assert_allclose(gd, st.gamma_dot, rtol=0, atol=1e-9)

    # independent reference: integrate Eq. 17 under the commands sent, switched at the segments' t0
    t1, t2 = segs[1].t0_ns, segs[2].t0_ns

    T12 = (t2 - t1) * 1e-9

    def sine(ts, y):
        return [y[1], OMEGA_C ** 2 * (0.1 + 0.3 * math.sin(2 * math.pi * 2.0 * ts) - y[0]) - 2 * ZETA_C * OMEGA_C * y[1]]

    def hold(ts, y):
        return [y[1], OMEGA_C ** 2 * (0.2 - y[0]) - 2 * ZETA_C * OMEGA_C * y[1]]

    sel = t >= t1
    ts = (t[sel] - t1) * 1e-9
    opts = dict(rtol=1e-11, atol=1e-13, method="DOP853", dense_output=True)
    a = solve_ivp(sine, (0.0, T12), [0.0, 0.0], **opts)
    b = solve_ivp(hold, (T12, ts[-1] + 1e-3), a.y[:, -1], **opts)
    y = np.where(ts < T12, a.sol(ts), b.sol(ts))
    np.testing.assert_allclose(g[sel], y[0], rtol=0, atol=1e-8)
    np.testing.assert_allclose(gd[sel], y[1], rtol=0, atol=1e-7)


def test_sine_commands_keep_the_running_phase_and_an_equal_one_starts_nothing(rig):
    """From the hold a sine starts at phase 0; a new frequency, then a new amplitude and offset,
    keep the running phase 2π·f·(t_k − t_{k−1}) (the stamps of the published segments); an equal
    sine starts no segment (the next hold follows the last sine directly). joint_states equal the
    chained closed form and DOP853 of Eq. 17 under the analytic phase-continuous input."""
    requests = [(0.3, 2.0, 0.0), (0.3, 3.0, 0.0), (0.2, 3.0, 0.05)]
    for k, r in enumerate(requests):
        rig.send_sine(*r)
        rig.wait_segments(k + 2)
        time.sleep(0.35)
    rig.send_sine(*requests[-1])            # equal to the running sine: no segment
    time.sleep(0.3)
    rig.send_angle(0.1)
    rig.wait_segments(5)
    time.sleep(0.4)
    segs = rig.segments()
    assert len(segs) == 5 and segs[4].command == FlapCommand.hold(0.1)
    assert "Traceback" not in rig.node.output()
    phase = 0.0
    for k, (a, f, off) in enumerate(requests):
        c = segs[k + 1].command
        assert (c.amplitude, c.frequency_hz, c.offset) == (a, f, off)
        if k:
            prev = requests[k - 1][1]
            phase = math.fmod(phase + 2 * math.pi * prev * (segs[k + 1].t0_ns - segs[k].t0_ns) * 1e-9, 2 * math.pi)
        assert min(abs(c.phase - phase), 2 * math.pi - abs(c.phase - phase)) <= 1e-9, (k, c.phase, phase)
    tl = reference_timeline(segs)
    t, g, gd = rig.joint_samples()
    st = tl.state(t)
    np.testing.assert_allclose(g, st.gamma, rtol=0, atol=1e-9)
    np.testing.assert_allclose(gd, st.gamma_dot, rtol=0, atol=1e-9)
    # independent: DOP853 of Eq. 17 with γ_in = A_k sin(φ_k + 2πf_k(t − t_k)), φ_k summed above
    t0s = [s.t0_ns for s in segs[1:]]
    phases = [0.0]
    for k in range(1, len(requests)):
        phases.append(phases[-1] + 2 * math.pi * requests[k - 1][1] * (t0s[k] - t0s[k - 1]) * 1e-9)

    def gin(ts):  # ts [s] from the first sine
        k = int(np.searchsorted(np.array(t0s) - t0s[0], ts * 1e9, side="right")) - 1
        if k >= len(requests):
            return 0.1
        a, f, off = requests[k]
        return off + a * math.sin(phases[k] + 2 * math.pi * f * (ts - (t0s[k] - t0s[0]) * 1e-9))

    def rhs(ts, y):
        return [y[1], OMEGA_C ** 2 * (gin(ts) - y[0]) - 2 * ZETA_C * OMEGA_C * y[1]]

    sel = t >= t0s[0]
    ts = (t[sel] - t0s[0]) * 1e-9
    edges = [(x - t0s[0]) * 1e-9 for x in t0s] + [ts[-1] + 1e-3]
    y0, ys = [0.0, 0.0], []
    for a, b in zip(edges[:-1], edges[1:]):
        sol = solve_ivp(rhs, (a, b), y0, rtol=1e-12, atol=1e-14, method="DOP853", dense_output=True)
        inside = (ts >= a) & (ts < b)
        ys.append(sol.sol(ts[inside]))
        y0 = sol.y[:, -1]
    y = np.hstack(ys)
    np.testing.assert_allclose(g[sel], y[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(gd[sel], y[1], rtol=0, atol=1e-8)


BAD = [
    ("flap_angle_cmd", (math.nan,)), ("flap_angle_cmd", (math.inf,)), ("flap_angle_cmd", (1.6,)),
    ("flap_angle_cmd", (-2.0,)),
    ("flap_sine_cmd", (0.3,)), ("flap_sine_cmd", (0.3, 2.0, 0.1, 0.0)), ("flap_sine_cmd", (math.nan, 2.0)),
    ("flap_sine_cmd", (0.3, -1.0)), ("flap_sine_cmd", (0.3, 25.0)), ("flap_sine_cmd", (1.0, 2.0, 0.6)),
    ("flap_sine_cmd", (-0.2, 2.0)), ("flap_sine_cmd", (0.3, math.inf)),
]


def test_bad_commands_are_rejected_with_one_warning_each(rig):
    time.sleep(0.3)
    for topic, values in BAD:
        if topic == "flap_angle_cmd":
            rig.send_angle(values[0])
        else:
            rig.send_sine(*values)
        time.sleep(0.02)
    time.sleep(1.0)
    assert rig.node.alive()
    out = rig.node.output()
    lines = [ln for ln in out.splitlines() if "rejected" in ln]
    assert len(lines) == len(BAD), out
    assert all("[WARN]" in ln for ln in lines)
    assert sum("flap_angle_cmd rejected" in ln for ln in lines) == 4
    assert "Traceback" not in out
    assert len(rig.segs) == 1  # outputs unchanged: still the initial hold
    t, g, gd = rig.joint_samples()
    assert np.all(g == 0.0) and np.all(gd == 0.0) and t.size > 50
    rig.send_angle(0.1)  # and it still obeys a good command
    rig.wait_segments(2)
    assert rig.segments()[1].command == FlapCommand.hold(0.1)


def test_live_servo_change_continues_the_sine_from_the_current_state(rig):
    rig.send_sine(0.3, 2.0)
    rig.wait_segments(2)
    time.sleep(0.4)
    res = rig.ros.set_parameters("servo_node", {"zeta_c": 0.9})
    assert res[0].successful, res[0].reason
    rig.wait_segments(3)
    time.sleep(0.3)
    segs = rig.segments()
    old, new = segs[1], segs[2]
    assert new.servo == Servo(0.9, OMEGA_C) and old.servo == Servo(ZETA_C, OMEGA_C)
    # the same input signal: γ_in(new, 0) = 0.3 sin(2π·2·(t_new − t_old)) and same frequency/amplitude
    dt = (new.t0_ns - old.t0_ns) * 1e-9
    assert (new.command.amplitude, new.command.frequency_hz, new.command.offset) == (0.3, 2.0, 0.0)
    tau = np.linspace(0, 1, 11)
    np.testing.assert_allclose(new.command.angle(tau), 0.3 * np.sin(2 * np.pi * 2.0 * (tau + dt)), atol=1e-9)
    tl = reference_timeline(segs)  # γ0, γ̇0 of the new segment = the state the old one reached
    t, g, gd = rig.joint_samples()
    np.testing.assert_allclose(g, tl.state(t).gamma, rtol=0, atol=1e-9)

    for params, word in (({"omega_c": -1.0}, "range"), ({"zeta_c": 50.0}, "range"), ({"omega_c": math.nan}, "range"),
                         ({"zeta_c": 1}, "type"),
                         ({"publish_rate_hz": 50.0}, "read-only"), ({"initial_angle": 0.2}, "read-only")):
        r = rig.ros.set_parameters("servo_node", params)[0]
        assert not r.successful and word in r.reason.lower(), (params, r.reason)
    got = rig.ros.get_parameters("servo_node", ["zeta_c", "omega_c", "publish_rate_hz", "initial_angle"])
    assert got == {"zeta_c": 0.9, "omega_c": OMEGA_C, "publish_rate_hz": 200.0, "initial_angle": 0.0}
    time.sleep(0.2)
    assert len(rig.segs) == 3  # refused changes start no segment


def test_params_file_is_read(tmp_path):
    r = ServoRig(params_files=[ROOT / "config" / "servo_node.yaml"], params={"initial_angle": 0.25})
    try:
        got = r.ros.get_parameters("servo_node", ["zeta_c", "omega_c", "publish_rate_hz", "max_angle",
                                                  "max_frequency_hz", "max_trajectory_points", "trajectory_lead_ms",
                                                  "joint_name", "initial_angle"])
        import yaml
        cfg = yaml.safe_load((ROOT / "config" / "servo_node.yaml").read_text())["/**/servo_node"]["ros__parameters"]
        for k, v in cfg.items():
            if k != "initial_angle":
                assert got[k] == v, k
        assert got["initial_angle"] == 0.25
        first = r.segments()[0]
        assert first.command == FlapCommand.hold(0.25) and first.gamma0 == 0.25
        t, g, gd = r.joint_samples()
        assert np.all(g == 0.25)
    finally:
        r.close()


def test_integers_given_for_double_parameters_are_taken(tmp_path):
    """``-p publish_rate_hz:=250`` and ``omega_c: 7`` in a params file (integers, as people type
    them) set the double parameters: the stamps are 4 ms apart and the step follows ω_c = 7."""
    f = tmp_path / "ints.yaml"
    f.write_text("/**/servo_node:\n  ros__parameters:\n    omega_c: 7\n    zeta_c: 1\n")
    r = ServoRig(params={"publish_rate_hz": 250}, params_files=[f])
    try:
        got = r.ros.get_parameters("servo_node", ["publish_rate_hz", "omega_c", "zeta_c"])
        assert got == {"publish_rate_hz": 250.0, "omega_c": 7.0, "zeta_c": 1.0}
        assert all(isinstance(v, float) for v in got.values())
        t, _, _ = r.joint_samples()
        dt = np.diff(t)
        assert np.median(dt) == 4_000_000 and np.all(dt % 4_000_000 == 0), dt
        r.send_angle(0.2)
        r.wait_segments(2)
        seg = r.segments()[1]
        assert seg.servo == Servo(1.0, 7.0)
    finally:
        r.close()


@pytest.mark.parametrize("params, extra, field", [
    ({"zeta_c": 20.0}, None, "zeta_c"),
    ({"omega_c": 0.0}, None, "omega_c"),
    ({"publish_rate_hz": "fast"}, None, "publish_rate_hz"),
    ({"initial_angle": 1.0, "max_angle": 0.5}, None, "initial_angle"),
    ({}, "servo_node:\n  ros__parameters:\n    zeta_c: [0.5\n", "params-file"),
])
def test_bad_parameters_exit_nonzero_with_a_clear_message(tmp_path, params, extra, field):
    files = []
    if extra is not None:
        f = tmp_path / "bad.yaml"
        f.write_text(extra)
        files = [f]
    rc, out = run_to_exit("efw_ros.ros.servo_node", params, params_files=files, timeout=30)
    assert rc == 2, out
    assert "[FATAL]" in out and "Traceback" not in out
    fatal = [ln for ln in out.splitlines() if "[FATAL]" in ln]
    assert len(fatal) == 1 and (field in fatal[0] or (field == "params-file" and "bad.yaml" in fatal[0])), out


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_exits_zero_without_traceback(sig):
    r = ServoRig()
    try:
        rc = r.node.stop(sig)
        out = r.node.output()
        assert rc == 0, out
        assert "Traceback" not in out and "Exception" not in out
    finally:
        r.close()
