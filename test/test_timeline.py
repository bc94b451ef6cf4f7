"""Timeline: the paper's scenario (Table 1–3) against a chained DOP853 integration of the full ODE,
exact state continuity at command changes, integer-nanosecond time, history bounds and bad input."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from efw_ros.core.errors import InputError
from efw_ros.core.modal_model import ModalModel
from efw_ros.core.servo import FlapCommand, Servo
from efw_ros.core.timeline import State, Timeline

F_HZ = np.array([2.56, 6.81, 16.57, 27.11, 44.33, 57.50, 59.24, 68.65, 71.97, 102.52])
GIM = np.array([0.1837, -0.0334, -0.0178, 0.0092, 0.0064, 0.0000, 0.0007, 0.0027, -0.0011, -0.0032])
OMEGA = 2 * math.pi * F_HZ
SERVO = Servo(0.5, 6.0)
SINE = FlapCommand.sine(math.radians(30), 1.0)
HOLD = FlapCommand.hold(math.radians(5))
T_GLIDE = 4_200_000_000


def paper_timeline(**kw):
    tl = Timeline(SERVO, OMEGA, 0.07, GIM, initial_command=SINE, **kw)
    tl.command(T_GLIDE, HOLD)
    return tl


def integrate_segment(gamma_in, t0, t1, x0, t_eval):
    """DOP853 (rtol 1e-12) of γ'' + 2ζ_cω_cγ' + ω_c²γ = ω_c²γ_in, η'' + 2ζω η' + ω²η = Γ γ̈; the
    state is rescaled per component (from a coarse pass) so that every mode is resolved."""
    zc, wc, n = 0.5, 6.0, OMEGA.size

    def rhs(t, x):
        gdd = wc * wc * (gamma_in(t) - x[0]) - 2 * zc * wc * x[1]
        eta, ed = x[2:2 + n], x[2 + n:]
        return np.concatenate([[x[1], gdd], ed, -OMEGA ** 2 * eta - 2 * 0.07 * OMEGA * ed + GIM * gdd])
    coarse = solve_ivp(rhs, (t0, t1), x0, method="DOP853", rtol=1e-7, atol=1e-14)
    scale = np.maximum(np.abs(coarse.y).max(axis=1), 1e-300)
    sol = solve_ivp(lambda t, z: rhs(t, z * scale) / scale, (t0, t1), x0 / scale, method="DOP853",
                    rtol=1e-12, atol=1e-14, t_eval=t_eval, dense_output=True)
    y = sol.y * scale[:, None]
    gdd = wc * wc * (np.array([gamma_in(t) for t in t_eval]) - y[0]) - 2 * zc * wc * y[1]
    return np.vstack([y[:2], gdd, y[2:]]), sol.sol(t1) * scale


def test_paper_scenario_vs_chained_integration():
    tl = paper_timeline()
    t1 = np.linspace(0.0, 4.2, 2101)
    t2 = np.linspace(4.2, 10.0, 2901)
    ref1, end1 = integrate_segment(lambda t: SINE.angle(t), 0.0, 4.2, np.zeros(22), t1)
    ref2, _ = integrate_segment(lambda t: HOLD.offset, 4.2, 10.0, end1, t2)
    for tt, ref in ((t1[:-1], ref1[:, :-1]), (t2, ref2)):
        s = tl.state(np.round(tt * 1e9).astype(np.int64))
        mine = np.vstack([s.gamma, s.gamma_dot, s.gamma_ddot, s.eta, s.eta_dot])
        for row, (a, b) in enumerate(zip(mine, ref)):
            m = np.abs(b).max()
            if m == 0:                       # mode 6: Γ = 0, exactly at rest
                assert np.all(a == 0), row
            else:
                assert np.abs(a - b).max() / m <= 1e-9, row
    # the glide settles on 5° with the modes at rest
    s = tl.state(np.int64(60_000_000_000))
    assert s.gamma == pytest.approx(math.radians(5), abs=1e-14) and np.abs(s.eta).max() < 1e-15


def _expm_longdouble(A, tau):
    """e^{Aτ} in x87 extended precision (eps 1.1e-19): Taylor degree 30 after scaling, squaring."""
    LD = np.longdouble
    M = A * LD(tau)
    s = max(0, math.ceil(math.log2(max(float(np.abs(M).sum(axis=0).max()), 1e-30) / 0.25)))
    X = M / LD(2) ** s
    E = np.eye(A.shape[0], dtype=LD)
    term = np.eye(A.shape[0], dtype=LD)
    for k in range(1, 30):
        term = term.dot(X) / LD(k)
        E = E + term
    for _ in range(s):
        E = E.dot(E)
    return E


def test_paper_scenario_vs_extended_precision_matrix_exponential():
    """Each mode with generator + servo as one 7-state linear system x' = A x, exponentiated in long
    double (independent of the double-precision Schur/residue evaluation): agreement to 1e-11."""
    LD = np.longdouble
    assert np.finfo(LD).eps < 1e-18           # x87 80-bit (Linux x86-64) or IEEE quad
    tl = paper_timeline()
    t_ns = np.linspace(0, 10_000_000_000, 401).round().astype(np.int64)
    y, _ = tl.evaluate(t_ns)
    two_pi = 2 * LD("3.14159265358979323846264338327950288")
    wc, zc = LD(6.0), LD(0.5)
    for r in range(10):
        def system(sine, r=r):
            # states: c, s, k (γ_in = c + s), γ, γ̇, η_r, η̇_r
            A = np.zeros((7, 7), dtype=LD)
            if sine:
                A[1, 2], A[2, 1] = two_pi, -two_pi
            gdd = np.array([wc * wc, wc * wc, 0, -wc * wc, -2 * zc * wc, 0, 0], dtype=LD)
            A[3, 4], A[4], A[5, 6] = 1, gdd, 1
            A[6] = LD(GIM[r]) * gdd
            A[6, 5] -= LD(OMEGA[r]) ** 2
            A[6, 6] -= 2 * LD(0.07) * LD(OMEGA[r])
            return A
        A1, A2 = system(True), system(False)
        x0 = np.array([0, 0, LD(math.radians(30)), 0, 0, 0, 0], dtype=LD)
        xg = _expm_longdouble(A1, LD(42) / LD(10)).dot(x0)
        xg[:3] = [LD(math.radians(5)), 0, 0]
        ref = np.array([(_expm_longdouble(A1, LD(int(t)) / LD(10 ** 9)).dot(x0) if t < T_GLIDE else
                         _expm_longdouble(A2, LD(int(t - T_GLIDE)) / LD(10 ** 9)).dot(xg)) for t in t_ns]).T.astype(float)
        for mine, exact in ((y[0], ref[3]), (y[1], ref[4]), (y[3 + r], ref[5]), (y[13 + r], ref[6])):
            m = np.abs(exact).max()
            assert (np.all(mine == 0) if m == 0 else np.abs(mine - exact).max() / m <= 1e-11), r


def test_state_continuity_at_command_change():
    tl = paper_timeline()
    old, new = tl.segments
    y_old = old.response.evaluate([(T_GLIDE - old.t0_ns) * 1e-9])[:, 0]
    s = tl.state(T_GLIDE)
    new_state = np.concatenate([[s.gamma, s.gamma_dot], s.eta, s.eta_dot])
    old_state = np.concatenate([y_old[:2], y_old[3:]])
    # the new segment starts from the old one's end state, to rounding (the many-instant and the
    # one-instant evaluation differ in the last bit)
    assert np.all(np.abs(new_state - old_state) <= 2.3e-16 * np.abs(old_state)), new_state - old_state
    assert (new.gamma0, new.gamma_dot0) == (s.gamma, s.gamma_dot)
    assert np.array_equal(new.eta0, s.eta) and np.array_equal(new.eta_dot0, s.eta_dot)
    # 1 ns before and after: position-like rows differ by about rate × 1 ns only
    a, b = tl.state(T_GLIDE - 1), tl.state(T_GLIDE + 1)
    assert abs(b.gamma - a.gamma - 2e-9 * s.gamma_dot) < 1e-15
    assert np.abs(b.eta - a.eta - 2e-9 * s.eta_dot).max() < 1e-15
    # γ̈ jumps by ω_c²(γ_in⁺ − γ_in⁻) = ω_c²(5° − 30° sin(2π·4.2))
    jump = 36.0 * (math.radians(5) - SINE.angle(4.2))
    assert b.gamma_ddot - a.gamma_ddot == pytest.approx(jump, rel=1e-6)


def test_scalar_and_array_queries_agree_and_past_segments():
    tl = paper_timeline()
    ts = np.array([9_000_000_000, 100, 4_199_999_999, T_GLIDE, 0], dtype=np.int64)
    arr = tl.state(ts)
    assert isinstance(arr, State) and arr.eta.shape == (10, 5) and arr.gamma.shape == (5,)
    for i, t in enumerate(ts):
        one = tl.state(int(t))   # the scalar fast path: equal up to rounding on the scale of each row
        assert one.gamma == pytest.approx(arr.gamma[i], rel=1e-14, abs=1e-15)
        assert np.allclose(one.eta, arr.eta[:, i], rtol=1e-13, atol=1e-15 * 7.5e-3)
    assert tl.segment_at(4_199_999_999).command == SINE and tl.segment_at(T_GLIDE).command == HOLD


def test_out_of_order_command_rejected_state_intact():
    tl = paper_timeline()
    ts = np.arange(0, 8_000_000_000, 50_000_000)
    before = tl.state(ts)
    with pytest.raises(InputError) as exc:
        tl.command(T_GLIDE - 1, FlapCommand.hold(0.0))
    assert exc.value.field == "t_ns"
    after = tl.state(ts)
    assert len(tl.segments) == 2
    assert np.array_equal(before.gamma, after.gamma) and np.array_equal(before.eta, after.eta)


def test_equal_time_replaces_last_command():
    tl = paper_timeline()
    tl.command(T_GLIDE, FlapCommand.hold(0.0))
    ref = Timeline(SERVO, OMEGA, 0.07, GIM, initial_command=SINE)
    ref.command(T_GLIDE, FlapCommand.hold(0.0))
    assert len(tl.segments) == 2
    t = np.array([5_000_000_000, 7_000_000_000])
    assert np.array_equal(tl.state(t).gamma, ref.state(t).gamma)


def test_servo_change_and_many_commands_vs_integration():
    """Five commands, one with a new servo, from a non-rest initial state: chained integration."""
    eta0 = np.linspace(-1e-3, 1e-3, 10)
    tl = Timeline(SERVO, OMEGA, 0.07, GIM, gamma0=0.1, gamma_dot0=-0.5, eta0=eta0, eta_dot0=np.zeros(10))
    cmds = [(300_000_000, FlapCommand.sine(0.3, 2.0, offset=0.05, phase=1.0), None),
            (900_000_000, FlapCommand.hold(-0.1), None),
            (1_250_000_001, FlapCommand.sine(0.2, 0.5), Servo(0.5, 6.0)),
            (1_800_000_000, FlapCommand.hold(0.0), None)]
    for t, c, sv in cmds:
        tl.command(t, c, sv)
    assert len(tl.segments) == 5
    x = np.concatenate([[0.1, -0.5], eta0, np.zeros(10)])
    bounds = [0] + [t for t, _, _ in cmds] + [2_500_000_000]
    commands = [FlapCommand.hold(0.1)] + [c for _, c, _ in cmds]
    mine, refs = [], []
    for (a, b), c in zip(zip(bounds[:-1], bounds[1:]), commands):
        t_ns = np.linspace(a, b, 301).round().astype(np.int64)
        ref, x = integrate_segment(lambda t, c=c, a=a: c.angle(t - a * 1e-9), a * 1e-9, b * 1e-9, x, t_ns * 1e-9)
        s = tl.state(t_ns[:-1])                      # t_ns[-1] already belongs to the next segment
        mine.append(np.vstack([s.gamma, s.gamma_dot, s.gamma_ddot, s.eta, s.eta_dot]))
        refs.append(ref[:, :-1])
    mine, refs = np.hstack(mine), np.hstack(refs)
    err = np.abs(mine - refs).max(axis=1) / np.abs(refs).max(axis=1)
    assert err.max() <= 1e-9, err


def test_integer_nanoseconds_far_from_zero():
    """τ is computed in integer ns first: an epoch-like t0 gives the same response as t0 = 0."""
    t0 = 1_765_000_000_123_456_789
    a = Timeline(SERVO, OMEGA, 0.07, GIM, t0_ns=t0, initial_command=SINE)
    b = Timeline(SERVO, OMEGA, 0.07, GIM, initial_command=SINE)
    a.command(t0 + T_GLIDE, HOLD)
    b.command(T_GLIDE, HOLD)
    dt = np.array([1, 1_000_001, 4_300_000_007, 9_999_999_999], dtype=np.int64)
    sa, sb = a.state(t0 + dt), b.state(dt)
    assert np.array_equal(sa.gamma, sb.gamma) and np.array_equal(sa.eta, sb.eta)
    with pytest.raises(InputError):
        a.state(t0 - 1)


def test_max_segments_bounds_history():
    tl = Timeline(SERVO, OMEGA, 0.07, GIM, initial_command=SINE, max_segments=3)
    full = Timeline(SERVO, OMEGA, 0.07, GIM, initial_command=SINE)
    for k in range(1, 8):
        for t in (tl, full):
            t.command(k * 500_000_000, FlapCommand.hold(0.01 * k) if k % 2 else SINE)
    assert len(tl.segments) == 3 and tl.segments[0].t0_ns == 2_500_000_000
    ts = np.array([2_500_000_000, 3_000_000_001, 9_000_000_000])
    assert np.array_equal(tl.state(ts).gamma, full.state(ts).gamma)
    with pytest.raises(InputError) as exc:
        tl.state(2_499_999_999)
    assert exc.value.field == "t_ns" and "kept history" in str(exc.value)


def test_truncate_for_clock_jump_back():
    tl = paper_timeline()
    tl.command(6_000_000_000, FlapCommand.hold(0.0))
    tl.truncate(5_000_000_000)
    assert [s.t0_ns for s in tl.segments] == [0, T_GLIDE]
    ref = paper_timeline()
    t = np.array([7_000_000_000])
    assert np.array_equal(tl.state(t).gamma, ref.state(t).gamma)
    tl.command(5_000_000_000, FlapCommand.hold(0.0))     # allowed again after the truncation
    with pytest.raises(InputError):
        tl.truncate(-1)


def test_truncate_keeps_the_history_state_and_continues_the_segment_in_force():
    """After truncate(t) the state at t and later is the history's (the segment in force at t
    continued), bitwise; a new command then starts from that state."""
    tl = paper_timeline(max_segments=3)
    tl.command(6_000_000_000, FlapCommand.sine(0.2, 3.0))
    tl.command(7_000_000_000, FlapCommand.hold(0.0))
    assert tl.start_ns == T_GLIDE
    t = (5_500_000_000, 6_500_000_000, 9_000_000_000)
    before = [tl.state(x) for x in t]
    tl.truncate(6_500_000_000)
    after = [tl.state(x) for x in t]
    ref = paper_timeline()
    ref.command(6_000_000_000, FlapCommand.sine(0.2, 3.0))
    for i, x in enumerate(t):
        expected = before[i] if i < 2 else ref.state(x)      # 9 s: the sine continued, not the hold at 7 s
        assert after[i].gamma == expected.gamma and np.array_equal(after[i].eta, expected.eta)
        assert np.array_equal(after[i].eta_dot, expected.eta_dot)
    assert before[2].gamma != after[2].gamma
    seg = tl.command(6_600_000_000, HOLD)
    s = ref.state(6_600_000_000)
    assert seg.gamma0 == s.gamma and np.array_equal(seg.eta0, s.eta)
    with pytest.raises(InputError) as exc:
        tl.truncate(T_GLIDE - 1)
    assert exc.value.field == "t_ns"


def test_command_resynchronises_the_servo_state_and_carries_the_modes_over():
    """command(..., gamma0=, gamma_dot0=): the new segment starts from the given servo state with
    the modal state reached at t0 (a segment missed upstream): vs integration with the servo state
    replaced at t0."""
    tl = Timeline(SERVO, OMEGA, 0.07, GIM, initial_command=SINE)
    t1 = 700_000_000
    seg = tl.command(t1, HOLD, gamma0=0.2, gamma_dot0=-1.0)
    assert (seg.gamma0, seg.gamma_dot0) == (0.2, -1.0)
    t_a = np.linspace(0, t1, 141).round().astype(np.int64)
    ref1, x = integrate_segment(lambda t: SINE.angle(t), 0.0, t1 * 1e-9, np.zeros(22), t_a * 1e-9)
    x = x.copy()
    x[:2] = 0.2, -1.0
    t_b = np.linspace(t1, 2_000_000_000, 261).round().astype(np.int64)
    ref2, _ = integrate_segment(lambda t: HOLD.offset, t1 * 1e-9, 2.0, x, t_b * 1e-9)
    mine = tl.evaluate(np.concatenate([t_a[:-1], t_b]))[0]
    ref = np.hstack([ref1[:, :-1], ref2])
    ok = np.abs(ref).max(axis=1) > 0
    err = np.abs(mine - ref).max(axis=1)[ok] / np.abs(ref).max(axis=1)[ok]
    assert err.max() <= 1e-9, err
    # at an equal time: the replaced segment's modal state, the given servo state
    seg2 = tl.command(t1, SINE, gamma0=0.1)
    assert (seg2.gamma0, seg2.gamma_dot0) == (0.1, -1.0) and np.array_equal(seg2.eta0, seg.eta0)
    with pytest.raises(InputError) as exc:
        tl.command(t1 + 1, HOLD, gamma0=math.nan)
    assert exc.value.field == "gamma0" and len(tl.segments) == 2


def test_streaming_commands_at_1khz_vs_chained_integration():
    """300 commands 1 ms apart (holds at random angles and 2 Hz sines of random amplitude, phase,
    offset: the cached-plan path) from rest: every segment chained exactly (DOP853 per segment)."""
    rng = np.random.default_rng(3)
    tl = Timeline(SERVO, OMEGA, 0.07, GIM, max_segments=400)
    x = np.zeros(22)
    prev = FlapCommand.hold(0.0)
    mine, refs = [], []
    for k in range(1, 301):
        t0 = k * 1_000_000
        t_ns = np.array([t0 - 1_000_000, t0 - 500_000, t0])
        ref, x = integrate_segment(lambda t, c=prev, a=t0 - 1_000_000: c.angle(t - a * 1e-9), (t0 - 1_000_000) * 1e-9,
                                   t0 * 1e-9, x, t_ns * 1e-9)
        mine.append(tl.evaluate(t_ns[:2])[0])
        refs.append(ref[:, :2])
        prev = (FlapCommand.hold(float(rng.uniform(-0.5, 0.5))) if k % 2 else
                FlapCommand.sine(float(rng.uniform(0, 0.4)), 2.0, offset=float(rng.uniform(-0.3, 0.3)),
                                 phase=float(rng.uniform(-3, 3))))
        tl.command(t0, prev)
    assert len(tl.segments) == 301
    mine, refs = np.hstack(mine), np.hstack(refs)
    ok = np.abs(refs).max(axis=1) > 0
    err = np.abs(mine - refs).max(axis=1)[ok] / np.abs(refs).max(axis=1)[ok]
    assert err.max() <= 1e-9, err
    assert np.all(mine[~ok] == 0)                                    # mode 6 (Γ = 0) exactly at rest


def test_from_model():
    model = ModalModel(omega=OMEGA[:3], gim=GIM[:3], zeta=0.07)
    tl = Timeline.from_model(model, SERVO, initial_command=SINE)
    ref = Timeline(SERVO, OMEGA[:3], 0.07, GIM[:3], initial_command=SINE)
    assert np.array_equal(tl.state(np.array([123_456_789])).eta, ref.state(np.array([123_456_789])).eta)


@pytest.mark.parametrize("kwargs, field", [
    (dict(t0_ns=1.5), "t0_ns"),
    (dict(gamma0=math.nan), "gamma0"),
    (dict(eta0=np.zeros(3)), "eta0"),
    (dict(eta_dot0=np.full(10, math.inf)), "eta_dot0"),
    (dict(max_segments=0), "max_segments"),
    (dict(initial_command="sine"), "initial_command"),
])
def test_bad_construction(kwargs, field):
    with pytest.raises(InputError) as exc:
        Timeline(SERVO, OMEGA, 0.07, GIM, **kwargs)
    assert exc.value.field == field


def test_bad_commands_and_queries():
    tl = paper_timeline()
    for call, field in ((lambda: tl.command(5.0e9, HOLD), "t_ns"),
                        (lambda: tl.command(True, HOLD), "t_ns"),
                        (lambda: tl.command(5_000_000_000, "hold"), "command"),
                        (lambda: tl.command(5_000_000_000, HOLD, servo=0.5), "servo"),
                        (lambda: tl.state(np.array([1.5e9])), "t_ns"),
                        (lambda: tl.state(-5), "t_ns"),
                        (lambda: Timeline(SERVO, OMEGA, 0.07, GIM[:3]), "gim"),
                        (lambda: Timeline(None, OMEGA, 0.07, GIM), "servo")):
        with pytest.raises(InputError) as exc:
            call()
        assert exc.value.field == field
    assert len(tl.segments) == 2


def test_servo_only_timeline_without_modes():
    """Zero modes (servo_node's use): γ of a step from rest is Eq. 32 exactly."""
    empty = np.zeros(0)
    tl = Timeline(SERVO, empty, empty, empty, t0_ns=5, gamma0=0.0)
    tl.command(1_000_000_005, HOLD)
    t = np.array([1_000_000_005, 1_500_000_005, 3_000_000_005])
    s = tl.state(t)
    assert s.eta.shape == (0, 3)
    tau = (t - 1_000_000_005) * 1e-9
    zc, wc = 0.5, 6.0
    wd, psi = wc * math.sqrt(1 - zc * zc), math.atan(math.sqrt(1 - zc * zc) / zc)
    exact = HOLD.offset - np.exp(-zc * wc * tau) * HOLD.offset / math.sqrt(1 - zc * zc) * np.sin(wd * tau + psi)
    assert np.abs(s.gamma - exact).max() < 1e-16
    assert tl.state(500_000_000).gamma == 0.0


def _servo_segments():
    """A servo's segments as servo_node publishes them: sine from rest, hold at 0.3 s, 2 Hz sine
    at 0.6 s (servo-only timeline)."""
    servo = Timeline(SERVO, [], [], [], initial_command=SINE)
    servo.command(300_000_000, HOLD)
    servo.command(600_000_000, FlapCommand.sine(0.2, 2.0, offset=0.1))
    return servo.segments


def test_follower_chains_published_segments_vs_integration():
    """SegmentFollower (wing_node and the bag replay): all segments → the full history; the
    middle one missing → the third re-synchronises γ, γ̇ and η carries over (vs integration)."""
    from efw_ros.core.timeline import NOT_AT_REST, RESYNCHRONISED, STARTED, SegmentFollower
    segs = _servo_segments()
    fol = SegmentFollower(OMEGA, 0.07, GIM)
    # a sine's first segment from γ = γ̇ = 0: the servo may have moved before, so η there is unknown
    assert fol.follow(segs[0]) == (STARTED, NOT_AT_REST)
    # servo_node's first segment (holding its initial angle at rest): nothing unknown
    assert SegmentFollower(OMEGA, 0.07, GIM).follow(Timeline(SERVO, [], [], []).segments[0]) == (STARTED,)
    assert fol.follow(segs[1]) == () and fol.follow(segs[2]) == () and fol.resynchronised == 0
    t = np.linspace(0, 1_000_000_000, 201).round().astype(np.int64)
    full = fol.timeline.evaluate(t)[0]
    edges = [0, 300_000_000, 600_000_000, 1_000_000_000]
    cmds = [SINE, HOLD, segs[2].command]
    x = np.zeros(22)
    refs = []
    for k in range(3):
        sel = (t >= edges[k]) & ((t < edges[k + 1]) | (k == 2))
        c, t0 = cmds[k], edges[k] * 1e-9
        ref, x = integrate_segment(lambda tt, c=c, t0=t0: c.angle(tt - t0), t0, edges[k + 1] * 1e-9, x, t[sel] * 1e-9)
        refs.append(ref)
    ref = np.hstack(refs)
    ok = np.abs(ref).max(axis=1) > 0
    assert (np.abs(full - ref).max(axis=1)[ok] / np.abs(ref).max(axis=1)[ok]).max() <= 1e-9

    missed = SegmentFollower(OMEGA, 0.07, GIM)
    missed.follow(segs[0])
    assert missed.follow(segs[2]) == (RESYNCHRONISED,) and missed.resynchronised == 1
    ref1, x = integrate_segment(lambda tt: SINE.angle(tt), 0.0, 0.6, np.zeros(22), t[t < 600_000_000] * 1e-9)
    x = x.copy()
    x[:2] = segs[2].gamma0, segs[2].gamma_dot0                 # the servo's published state
    c = segs[2].command
    ref2, _ = integrate_segment(lambda tt: c.angle(tt - 0.6), 0.6, 1.0, x, t[t >= 600_000_000] * 1e-9)
    ref = np.hstack([ref1, ref2])
    got = missed.timeline.evaluate(t)[0]
    assert (np.abs(got - ref).max(axis=1)[ok] / np.abs(ref).max(axis=1)[ok]).max() <= 1e-9

    late = SegmentFollower(OMEGA, 0.07, GIM)
    assert late.follow(segs[1]) == (STARTED, NOT_AT_REST)      # joined late: η before it unknown
    assert np.all(late.timeline.state(300_000_000).eta == 0.0)


def test_follower_clock_jump_back_truncates_or_restarts():
    from efw_ros.core.timeline import RESTARTED, TRUNCATED, SegmentFollower
    segs = _servo_segments()
    fol = SegmentFollower(OMEGA, 0.07, GIM)
    for s in segs:
        fol.follow(s)
    before = fol.timeline.state(np.array([350_000_000, 450_000_000]))
    # the servo's clock went back to 0.4 s and it republishes the segment in force (the hold)
    again = Timeline(SERVO, [], [], [], initial_command=SINE)
    again.command(300_000_000, HOLD)
    assert fol.follow(again.segments[1]) == (TRUNCATED,)
    assert len(fol.timeline.segments) == 2
    after = fol.timeline.state(np.array([350_000_000, 450_000_000]))
    assert np.array_equal(after.eta, before.eta) and np.array_equal(after.gamma, before.gamma)
    early = Timeline(SERVO, [], [], [], t0_ns=-5, initial_command=HOLD).segments[0]
    assert fol.follow(early) == (RESTARTED,)
    assert fol.timeline.start_ns == -5 and np.all(fol.timeline.state(-5).eta == 0.0)


def test_input_angle_of_the_last_command():
    """γ_in of the last command: 0.2 + 0.3 sin(2π·2·0.1 + 0.5) at 0.1 s after its start; at its
    start for earlier times."""
    tl = Timeline(SERVO, [], [], [], initial_command=HOLD)
    tl.command(1_000_000_000, FlapCommand.sine(0.3, 2.0, offset=0.2, phase=0.5))
    assert tl.input_angle(1_100_000_000) == pytest.approx(0.2 + 0.3 * math.sin(2 * math.pi * 0.2 + 0.5), abs=1e-15)
    assert tl.input_angle(0) == pytest.approx(0.2 + 0.3 * math.sin(0.5), abs=1e-15)


def test_clock_jumped_back_keeps_the_history_or_restarts_at_rest():
    """What both nodes do when their clock goes back (Timeline.clock_jumped_back): inside the kept
    history the state at the new time is the history's (the later segments dropped); before it
    the timeline restarts at rest holding the last command's input angle at the last time,
    0.3 sin(2π·1·0.25) = 0.3 rad here, with the modes at rest."""
    from efw_ros.core.timeline import RESTARTED, TRUNCATED
    sine = FlapCommand.sine(0.3, 1.0)
    tl = Timeline(SERVO, OMEGA, 0.07, GIM, t0_ns=1_000_000_000, initial_command=HOLD)
    tl.command(2_000_000_000, sine)
    tl.command(3_000_000_000, HOLD)
    at = np.array([2_400_000_000, 2_900_000_000])
    before = tl.state(at)
    assert tl.clock_jumped_back(2_500_000_000, 3_600_000_000) == TRUNCATED
    assert [s.t0_ns for s in tl.segments] == [1_000_000_000, 2_000_000_000]
    after = tl.state(at)
    assert np.array_equal(after.gamma, before.gamma) and np.array_equal(after.eta, before.eta)
    assert tl.clock_jumped_back(500_000_000, 2_250_000_000) == RESTARTED
    assert tl.start_ns == 500_000_000 and len(tl.segments) == 1
    st = tl.state(500_000_000)
    assert st.gamma == pytest.approx(0.3, abs=1e-15) and st.gamma_dot == 0.0
    assert np.all(st.eta == 0.0) and np.all(st.eta_dot == 0.0)
    assert tl.last.command.is_constant and tl.last.servo == SERVO
    assert tl.state(1_500_000_000).gamma == pytest.approx(0.3, abs=1e-12)   # holds there at rest
