"""servo_node's ``joint_trajectory`` (trajectory_msgs/JointTrajectory) with the nodes as separate
processes: the segments (every piece one segment, the first published at arrival, each later one
shortly before it starts, a later command replacing the rest), joint_states against DOP853 (rtol 1e-12) of Eq. 17 driven by the same spline
built here with scipy (np.interp, CubicHermiteSpline, BPoly), wing_node's wing/modal_state against
DOP853 of the servo and the modes, and every rejection leaving the outputs unchanged."""
import math
import time

import numpy as np
from builtin_interfaces.msg import Duration
from nodetools import RosHarness, reference_timeline, start_node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from scipy.integrate import solve_ivp
from scipy.interpolate import BPoly, CubicHermiteSpline
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from efw_ros.core.model_sources import wing_modal_model
from efw_ros.core.servo import FlapCommand
from efw_ros.core.timeline import SegmentFollower
from efw_ros.interfaces.wire import decode_segment, stamp_ns
from efw_ros.ros.messages import time_msg

SEGMENT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
ZC, WC = 0.5, 6.0
S = 1_000_000_000
E = np.zeros(0)


def trajectory(times, pos, vel=None, acc=None, stamp_ns_=0, names=("elbow", "flap"), other=9.0):
    """A JointTrajectory with the flap joint last; the other joints get ``other`` everywhere."""
    msg = JointTrajectory()
    msg.header.stamp = time_msg(stamp_ns_)
    msg.joint_names = list(names)
    k = len(names) - 1
    for i, t in enumerate(times):
        pt = JointTrajectoryPoint()
        pt.positions = [other] * k + [float(pos[i])]
        if vel is not None:
            pt.velocities = [other] * k + [float(vel[i])]
        if acc is not None:
            pt.accelerations = [other] * k + [float(acc[i])]
        ns = int(round(t * S))
        pt.time_from_start = Duration(sec=ns // S, nanosec=ns % S)
        msg.points.append(pt)
    return msg


class Rig:
    def __init__(self, servo_params, wing_params=None):
        self.ros = RosHarness("traj_test")
        self.servo = start_node("efw_ros.ros.servo_node", servo_params)
        self.wing = None if wing_params is None else start_node("efw_ros.ros.wing_node", wing_params)
        self.segs = self.ros.subscribe("servo/segment", Float64MultiArray, SEGMENT_QOS)
        self.joints = self.ros.subscribe("joint_states", JointState, 1000)
        self.modal = self.ros.subscribe("wing/modal_state", JointState, 1000)
        self.traj = self.ros.publisher("joint_trajectory", JointTrajectory, QoSProfile(depth=100))
        self.angle = self.ros.publisher("flap_angle_cmd", Float64, QoSProfile(depth=100))
        self.sine = self.ros.publisher("flap_sine_cmd", Float64MultiArray, QoSProfile(depth=100))
        ok = self.ros.wait_for(lambda: len(self.segs) >= 1 and len(self.joints) >= 3, 30) and \
            self.ros.wait_for_subscribers(self.traj) and self.ros.wait_for_subscribers(self.angle)
        assert ok, self.servo.output()
        if self.wing is not None:
            assert self.ros.wait_for(lambda: len(self.modal) >= 2, 60), self.wing.output()

    def segments(self):
        return [decode_segment(m) for m in self.segs.messages]

    def wait_segments(self, n, timeout=10):
        assert self.ros.wait_for(lambda: len(self.segs) >= n, timeout), \
            f"{len(self.segs)} segments, expected {n}:\n{self.servo.output()}"

    def samples(self, box):
        msgs = box.messages
        t = np.array([stamp_ns(m.header.stamp) for m in msgs], dtype=np.int64)
        return t, np.array([list(m.position) for m in msgs]), np.array([list(m.velocity) for m in msgs])

    def close(self):
        self.ros.close()
        for p in (self.servo, self.wing):
            if p is not None:
                p.close()


def integrate(gamma_in, edges, x0, t_eval, omega=E, zeta=0.0, gim=E):
    """DOP853 (rtol 1e-12) of γ'' + 2ζ_cω_cγ' + ω_c²γ = ω_c²γ_in(t) and η'' + 2ζω η' + ω²η = Γγ̈,
    knot to knot (``edges`` [s], where γ_in's derivatives may jump), each component rescaled;
    the rows γ, γ̇, η, η̇ at ``t_eval`` [s] (within [edges[0], edges[-1]])."""
    n = omega.size
    zeta = np.broadcast_to(np.asarray(zeta, float), (n,))

    def rhs(t, x):
        gdd = WC * WC * (gamma_in(t) - x[0]) - 2 * ZC * WC * x[1]
        return np.concatenate([[x[1], gdd], x[2 + n:], -omega ** 2 * x[2:2 + n] - 2 * zeta * omega * x[2 + n:] + gim * gdd])
    scale = np.concatenate([[0.5, 5.0], 1e-3 / (1 + omega / 20.0) ** 2, 1e-1 / (1 + omega / 20.0)])
    out = np.full((2 + 2 * n, t_eval.size), np.nan)
    x = np.asarray(x0, float)
    for a, b in zip(edges[:-1], edges[1:]):
        if b <= a:
            continue
        sol = solve_ivp(lambda s, z: rhs(s, z * scale) / scale, (a, b), x / scale, method="DOP853", rtol=1e-12,
                        atol=1e-14, dense_output=True)
        assert sol.success
        sel = (t_eval >= a) & (t_eval <= b)
        if sel.any():                   # a knot interval can be shorter than the sample period
            out[:, sel] = sol.sol(t_eval[sel]) * scale[:, None]
        x = sol.y[:, -1] * scale
    return out


def piecewise(parts):
    """γ_in(t): ``parts`` = [(t_from [s], f)], the last one started at or before t."""
    starts = np.array([p[0] for p in parts])

    def g(t):
        k = int(np.searchsorted(starts, t, side="right")) - 1
        return 0.0 if k < 0 else float(parts[k][1](t))
    return g


def const(v):
    return lambda t: v


LEAD_NS, PERIOD_NS = 0, 5_000_000    # servo_node's default trajectory_lead_ms, joint_states period


def test_trajectories_are_scheduled_replaced_and_followed_exactly():
    """T1: stamp 0 (starts at arrival), cubic (velocities), an other joint ignored; a hold 0.85 s
    later replaces its rest (the 6 pieces not yet begun are never published); T2: a stamp 2 s in
    the past (starts at arrival, one warning), positions only (linear from the hold's input).
    joint_states ≤ 1e-9 rad of DOP853."""
    rig = Rig({"zeta_c": ZC, "omega_c": WC})
    try:
        from diagnostic_msgs.msg import DiagnosticArray
        diags = rig.ros.subscribe("/diagnostics", DiagnosticArray, 10)
        t1 = np.arange(1, 16) * 0.1
        p1, v1 = 0.3 * np.sin(2 * np.pi * 1.2 * t1), 0.3 * 2 * np.pi * 1.2 * np.cos(2 * np.pi * 1.2 * t1)
        rig.traj.publish(trajectory(t1, p1, v1))
        rig.wait_segments(1 + 1)
        start = rig.segments()[1].t0_ns           # node clock = system time here
        time.sleep(max(0.0, (start + 850_000_000 - time.time_ns()) * 1e-9))
        rig.angle.publish(Float64(data=0.1))
        rig.wait_segments(1 + 9 + 1)
        time.sleep(0.4)
        t2, p2 = np.array([0.2, 0.5, 0.6]), np.array([-0.2, 0.25, 0.0])
        rig.traj.publish(trajectory(t2, p2, stamp_ns_=time.time_ns() - 2 * S, names=("flap",)))
        rig.wait_segments(11 + 4)
        time.sleep(0.9)

        def current_commands():
            return [kv.value for m in diags.messages for st in m.status for kv in st.values if kv.key == "current command"]
        assert rig.ros.wait_for(lambda: "trajectory of 3 points" in current_commands(), 3), current_commands()
        segs = rig.segments()
        out = rig.servo.output()
        assert "Traceback" not in out and sum("in the past" in ln for ln in out.splitlines()) == 1, out
        traj1, hold, traj2 = segs[1:10], segs[10], segs[11:15]
        assert len(segs) == 15
        # T1: the first piece issued at its arrival, starting then; each later one released by the
        # tick shortly before it starts (less than trajectory_lead_ms + one period ahead), up to
        # the hold, which replaced the rest before they began
        early = [s.t0_ns - s.issued_ns for s in traj1[1:]]
        print(f"T1's later pieces issued {min(early) * 1e-6:.2f}..{max(early) * 1e-6:.2f} ms before their start")
        assert traj1[0].issued_ns == traj1[0].t0_ns and max(early) < LEAD_NS + PERIOD_NS
        assert [s.t0_ns - traj1[0].t0_ns for s in traj1] == [0] + [int(round(x * S)) for x in t1[:8]]
        assert [s.command.degree for s in traj1] == [3] * 9
        assert hold.command == FlapCommand.hold(0.1) and hold.issued_ns == hold.t0_ns
        assert traj1[8].t0_ns < hold.t0_ns < traj1[8].t0_ns + S // 10     # replaced mid-trajectory
        assert traj2[0].t0_ns == traj2[0].issued_ns                      # past stamp: at arrival
        assert [s.t0_ns - traj2[0].t0_ns for s in traj2] == [0] + [int(round(x * S)) for x in t2]
        assert [s.command.degree for s in traj2] == [1, 1, 1, 0]
        fol = SegmentFollower(E, E, E)
        for s in segs:
            fol.follow(s)
        assert fol.resynchronised == 0

        a, h, b = traj1[0].t0_ns, hold.t0_ns, traj2[0].t0_ns
        k1 = np.concatenate([[0.0], t1])
        cubic = CubicHermiteSpline(k1, np.concatenate([[0.0], p1]), np.concatenate([[0.0], v1]))
        k2 = np.concatenate([[0.0], t2])
        base = a
        gin = piecewise([(0.0, lambda t: float(cubic(min(t, k1[-1])))), ((h - base) * 1e-9, const(0.1)),
                         ((b - base) * 1e-9, lambda t: float(np.interp(t - (b - base) * 1e-9, k2, np.concatenate([[0.1], p2]))))])
        t, pos, vel = rig.samples(rig.joints)
        sel = t >= a
        ts = (t[sel] - base) * 1e-9
        knots = np.unique(np.concatenate([k1[k1 < (h - base) * 1e-9], [(h - base) * 1e-9], (b - base) * 1e-9 + k2,
                                          [max(ts[-1], ((b - base) * 1e-9 + k2[-1])) + 1e-3]]))
        ref = integrate(gin, knots, [0.0, 0.0], ts)
        print(f"joint_states vs DOP853: |Δγ| ≤ {np.abs(pos[sel, 0] - ref[0]).max():.2e} rad, "
              f"|Δγ̇| ≤ {np.abs(vel[sel, 0] - ref[1]).max():.2e} rad/s over {ts.size} samples")
        assert np.abs(pos[sel, 0] - ref[0]).max() <= 1e-9
        assert np.abs(vel[sel, 0] - ref[1]).max() <= 1e-8
        assert np.all(pos[~sel, 0] == 0.0) and ts.size > 400
    finally:
        rig.close()


def bad_trajectories():
    ok_t, ok_p = [0.1, 0.2], [0.1, 0.2]
    m_nan = trajectory(ok_t, [0.1, math.nan])
    m_inf = trajectory(ok_t, ok_p, [0.0, math.inf])
    m_len = trajectory(ok_t, ok_p)
    m_len.points[1].positions = [0.2]
    m_some = trajectory(ok_t, ok_p, [0.0, 0.0])
    m_some.points[1].velocities = []
    m_empty = trajectory([], [])
    m_neg = trajectory(ok_t, ok_p)
    m_neg.points[0].time_from_start = Duration(sec=-1, nanosec=0)
    return [
        ("beyond max_angle", trajectory(ok_t, [0.1, 1.6])),
        ("non-finite position", m_nan),
        ("non-finite velocity", m_inf),
        ("equal times", trajectory([0.1, 0.1], ok_p)),
        ("decreasing times", trajectory([0.2, 0.1], ok_p)),
        ("inconsistent lengths", m_len),
        ("velocities for some points", m_some),
        ("accelerations without velocities", trajectory(ok_t, ok_p, None, [0.0, 0.0])),
        ("more than max_trajectory_points", trajectory(np.arange(1, 7) * 0.1, np.zeros(6))),
        ("no flap joint", trajectory(ok_t, ok_p, names=("elbow", "wrist"))),
        ("no points", m_empty),
        ("negative time", m_neg),
    ]


def test_bad_trajectories_are_rejected_with_one_warning_and_change_nothing():
    rig = Rig({"zeta_c": ZC, "omega_c": WC, "max_trajectory_points": 5})
    try:
        rig.sine.publish(Float64MultiArray(data=[0.3, 2.0]))
        rig.wait_segments(2)
        time.sleep(0.3)
        bad = bad_trajectories()
        for _, msg in bad:
            rig.traj.publish(msg)
            time.sleep(0.05)
        time.sleep(0.8)
        out = rig.servo.output()
        lines = [ln for ln in out.splitlines() if "joint_trajectory rejected" in ln]
        assert len(lines) == len(bad) and all("[WARN]" in ln for ln in lines), out
        assert "Traceback" not in out and rig.servo.alive()
        segs = rig.segments()
        assert len(segs) == 2                                   # the sine runs on, unchanged
        tl = reference_timeline(segs)
        t, pos, vel = rig.samples(rig.joints)
        assert t.size > 150 and t[-1] > segs[1].t0_ns + 9 * S // 10
        np.testing.assert_allclose(pos[:, 0], tl.state(t).gamma, rtol=0, atol=1e-9)
        np.testing.assert_allclose(vel[:, 0], tl.state(t).gamma_dot, rtol=0, atol=1e-9)
        # and it still obeys a good one (5 points: the limit), with trajectory_lead_ms set live to
        # 250 ms: the pieces starting within 255 ms published at its arrival, each later one
        # 250–255 ms before it starts (on time; a tick late by a few ms makes it less)
        rig.ros.set_parameters("servo_node", {"trajectory_lead_ms": 250.0})
        rig.traj.publish(trajectory(np.arange(1, 6) * 0.1, np.zeros(5)))
        rig.wait_segments(2 + 6)
        new = rig.segments()[2:]
        early = [s.t0_ns - s.issued_ns for s in new]
        assert len(new) == 6 and {s.issued_ns for s in new[:3]} == {new[0].t0_ns}, early
        assert all(200_000_000 < e <= 255_000_000 for e in early[3:]), early      # a late tick: less
    finally:
        rig.close()


def test_wing_modal_state_follows_scheduled_and_replacing_trajectories_exactly(cache_dir):
    """A default wing_node (own process) next to the servo (trajectory_lead_ms 50): A (positions
    only) stamped 0.5 s ahead, then B (quintic) stamped inside A, replacing its rest; every piece
    published 50–55 ms before it begins, so every wing/modal_state is fresh: η within 1e-8 of
    each mode's peak of DOP853 of the servo and the modes driven by the same spline, joint_states
    within 1e-9 rad."""
    model = wing_modal_model(cache_dir=cache_dir)
    rig = Rig({"zeta_c": ZC, "omega_c": WC, "trajectory_lead_ms": 50.0}, {"cache_dir": cache_dir})
    try:
        ta = np.arange(1, 11) * 0.1
        pa = 0.25 * np.sin(2 * np.pi * 1.5 * ta)
        a = time.time_ns() + S // 2
        rig.traj.publish(trajectory(ta, pa, stamp_ns_=a))
        rig.wait_segments(1 + 1)
        time.sleep(max(0.0, (a + 200_000_000 - time.time_ns()) * 1e-9))
        tb = np.arange(1, 9) * 0.1
        w = 2 * np.pi * 2.0
        pb, vb, ab = 0.2 * np.sin(w * tb), 0.2 * w * np.cos(w * tb), -0.2 * w * w * np.sin(w * tb)
        b = time.time_ns() + 300_000_000
        rig.traj.publish(trajectory(tb, pb, vb, ab, stamp_ns_=b))
        assert rig.ros.wait_for(lambda: any(s.t0_ns == b + 800_000_000 for s in rig.segments()), 10), \
            rig.servo.output()
        time.sleep(0.3 + 0.5)
        segs = rig.segments()
        n_a = sum(1 for s in segs[1:] if s.t0_ns < b)                 # A's pieces begun before B replaced it
        assert a < b < a + S and len(segs) == 1 + n_a + 9 and segs[1].t0_ns == a and segs[1 + n_a].t0_ns == b
        assert [s.t0_ns - a for s in segs[1:1 + n_a]] == [0] + [int(round(x * S)) for x in ta[:n_a - 1]]
        early = [s.t0_ns - s.issued_ns for s in segs[1:]]
        assert min(early) > 0 and max(early) < 55_000_000, early       # all ahead of time, none earlier
        assert [s.command.degree for s in segs[1 + n_a:]] == [5] * 8 + [0]
        assert "Traceback" not in rig.wing.output() + rig.servo.output()
        assert "clock jumped back" not in rig.wing.output()                   # a replacement, not a jump

        ka = np.concatenate([[0.0], ta])
        fa = np.concatenate([[0.0], pa])
        tb0 = (b - a) * 1e-9
        j = int(np.searchsorted(ka, tb0, side="right")) - 1
        slope = (fa[j + 1] - fa[j]) / (ka[j + 1] - ka[j])
        kb = np.concatenate([[0.0], tb])
        quintic = BPoly.from_derivatives(kb, np.column_stack([np.concatenate([[np.interp(tb0, ka, fa)], pb]),
                                                             np.concatenate([[slope], vb]),
                                                             np.concatenate([[0.0], ab])]))
        gin = piecewise([(0.0, lambda t: float(np.interp(t, ka, fa))),
                         (tb0, lambda t: float(quintic(min(t - tb0, kb[-1]))))])
        tm, eta, eta_dot = rig.samples(rig.modal)
        tj, pos, _ = rig.samples(rig.joints)
        sel_m, sel_j = tm >= a, tj >= a
        t_all = np.unique(np.concatenate([tm[sel_m], tj[sel_j]]))
        ts = (t_all - a) * 1e-9
        knots = np.unique(np.concatenate([ka[ka < tb0], tb0 + kb, [ts[-1] + 1e-3]]))
        ref = integrate(gin, knots, np.zeros(2 + 2 * model.n_modes), ts, model.omega, model.zeta, model.gim)
        im = np.searchsorted(t_all, tm[sel_m])
        ij = np.searchsorted(t_all, tj[sel_j])
        assert np.abs(pos[sel_j, 0] - ref[0, ij]).max() <= 1e-9
        n = model.n_modes
        eta_ref = ref[2:2 + n, im]
        peak = np.abs(eta_ref).max(axis=1)
        err = np.abs(eta[sel_m].T - eta_ref).max(axis=1)
        print(f"wing/modal_state vs DOP853: max |Δη_r|/peak_r = {(err / peak).max():.2e} over {sel_m.sum()} samples; "
              f"joint_states |Δγ| ≤ {np.abs(pos[sel_j, 0] - ref[0, ij]).max():.2e} rad")
        assert peak[0] > 1e-3 and np.all(err <= 1e-8 * peak), err / peak
        assert np.all(eta[~sel_m] == 0.0) and sel_m.sum() > 150
    finally:
        rig.close()


def test_a_trajectory_of_max_trajectory_points_is_kept_whole_by_both_nodes(cache_dir):
    """1000 points (the default max_trajectory_points, 1001 segments: twice each node's history of
    512) stamped 2 s ahead: the servo publishes them all, the default wing_node keeps them all
    (the pieces scheduled ahead are not counted against its history), publishes every sample
    through the trajectory, and its modal state equals the core chained through the published
    segments. (trajectory_lead_ms 100: every piece reaches the wing long before it starts, even on
    a loaded machine; the default publishes it 0–5 ms ahead.)"""
    model = wing_modal_model(cache_dir=cache_dir)
    rig = Rig({"zeta_c": ZC, "omega_c": WC, "trajectory_lead_ms": 100.0}, {"cache_dir": cache_dir})
    try:
        t = np.arange(1, 1001) * 1e-3
        start = time.time_ns() + 2 * S
        rig.traj.publish(trajectory(t, 0.3 * np.sin(2 * np.pi * 2.0 * t), stamp_ns_=start, names=("flap",)))
        rig.wait_segments(1 + 1001, timeout=20)
        assert rig.ros.wait_for(lambda: any(stamp_ns(m.header.stamp) > start + 1_300_000_000
                                            for m in rig.modal.messages), 30), rig.wing.output()
        segs = rig.segments()
        assert len(segs) == 1002 and segs[1].t0_ns == start and segs[-1].t0_ns == start + S
        out = rig.wing.output() + rig.servo.output()
        assert "not published" not in out and "Traceback" not in out and "[WARN]" not in rig.wing.output(), out
        tl = reference_timeline(segs, model)
        tm, eta, _ = rig.samples(rig.modal)
        sel = tm >= start
        # every sample on the 100 Hz grid from 0.5 s before the start (at the arrival, 2 s before,
        # building and chaining the 1001 segments holds each node's thread for a few 0.1 s: its
        # grid catches up at most 0.25 s of samples; the gaps are printed)
        tj, _, _ = rig.samples(rig.joints)
        for name, ts, period in (("wing/modal_state", tm, 10_000_000), ("joint_states", tj, 5_000_000)):
            gaps = [(round((a - start) * 1e-9, 3), round((b - a) * 1e-9, 3)) for a, b in zip(ts[:-1], ts[1:])
                    if b - a != period]
            print(f"{name}: gaps (s before the start, length s) {gaps}")
            late = ts[ts >= start - S // 2]
            assert np.all(np.diff(late) == period), (name, gaps)
        np.testing.assert_allclose(eta[sel].T, tl.state(tm[sel]).eta, rtol=1e-9, atol=1e-15)
        assert np.all(eta[~sel] == 0.0) and sel.sum() >= 130
    finally:
        rig.close()
