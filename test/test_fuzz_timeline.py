"""Fuzzing the core timeline with hypothesis: random command streams (holds, sines, polynomial
pieces, random timing, live servo changes with the command continued, re-synchronised servo
states, commands at an equal time) interleaved with bad input (NaN, inf, huge, negative, wrong
types and lengths, times before the last command).

- every accepted stream equals an independent DOP853 integration (rtol 1e-12) of the servo
  (Eq. 17) and the modes (Eq. 15) at random instants, γ_in evaluated here from the command's fields;
- every rejected input raises InputError and leaves the timeline unchanged (segments and the
  state at the sampled instants compared before/after);
- no accepted output is ever non-finite;
- ``SegmentFollower`` fed with a servo's segments, some lost, some bad, a new servo: the same;
- ``decode_segment`` of random malformed messages: a ServoSegment or InputError, nothing else.

Examples per test: the hypothesis profile ``efw`` (test/conftest.py; ``HYPOTHESIS_PROFILE=efw_long``
or bench/fuzz_long.py for longer runs)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import List, Optional

import numpy as np
import pytest
from hypothesis import given, note
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from efw_ros.core.errors import InputError
from efw_ros.core.servo import FlapCommand, Servo
from efw_ros.core.timeline import NEW_SERVO, RESTARTED, SegmentFollower, Timeline
from efw_ros.interfaces.wire import SEGMENT_FIELDS, SEGMENT_LABEL, SEGMENT_V1_FIELDS, SEGMENT_V1_LABEL, ServoSegment, decode_segment

LAYOUTS = [(SEGMENT_LABEL, len(SEGMENT_FIELDS)), (SEGMENT_V1_LABEL, len(SEGMENT_V1_FIELDS))]

MS = 1_000_000
TWO_PI = 2.0 * math.pi
REL_TOL = 1e-8      # closed form vs DOP853 (rtol 1e-12), relative to each row's peak over the run


# -- the independent reference -------------------------------------------------------------------
def gamma_in(cmd: FlapCommand, tau: float) -> float:
    """γ_in(τ) from the command's fields (not FlapCommand.angle)."""
    v = cmd.offset + sum(c * tau ** (k + 1) for k, c in enumerate(cmd.coefficients))
    return v + cmd.amplitude * math.sin(TWO_PI * cmd.frequency_hz * tau + cmd.phase)


@dataclass
class RefSegment:
    t0_ns: int
    cmd: FlapCommand           # γ_in = gamma_in(cmd, t − cmd_t0) (a continued command: an earlier cmd_t0)
    cmd_t0_ns: int
    servo: Servo
    gamma0: Optional[float]    # re-synchronised servo state at t0 (None: carried over)
    gamma_dot0: Optional[float]


def integrate_chain(modes, x0, segs: List[RefSegment], t_end_ns: int, t_eval_ns: np.ndarray):
    """Rows γ, γ̇, γ̈, η, η̇ at ``t_eval_ns`` of the chained ODE, DOP853 per segment, each component
    rescaled by a coarse pass first so that every mode is resolved at rtol 1e-12; and each row's
    largest |value| over the whole run (50 instants per segment)."""
    omega, zeta, gim = modes
    n = omega.size
    bounds = [s.t0_ns for s in segs] + [t_end_ns]
    x = np.array(x0, dtype=float)
    out = np.full((3 + 2 * n, t_eval_ns.size), np.nan)
    peak = np.abs(np.concatenate([x[:2], [0.0], x[2:]]))
    for k, s in enumerate(segs):
        a, b = bounds[k], bounds[k + 1]
        if s.gamma0 is not None:
            x[0] = s.gamma0
        if s.gamma_dot0 is not None:
            x[1] = s.gamma_dot0
        zc, wc = s.servo.zeta_c, s.servo.omega_c
        lag = (a - s.cmd_t0_ns) * 1e-9                  # local time τ = (t − a) from 0: exact at any epoch

        def rhs(t, y, s=s, zc=zc, wc=wc, lag=lag):
            gdd = wc * wc * (gamma_in(s.cmd, lag + t) - y[0]) - 2 * zc * wc * y[1]
            eta, ed = y[2:2 + n], y[2 + n:]
            return np.concatenate([[y[1], gdd], ed, -omega ** 2 * eta - 2 * zeta * omega * ed + gim * gdd])

        def rows(te, sol, scale, s=s, zc=zc, wc=wc, lag=lag):
            y = sol.sol(te) * scale[:, None]
            gdd = wc * wc * (np.array([gamma_in(s.cmd, lag + t) for t in te]) - y[0]) - 2 * zc * wc * y[1]
            return np.vstack([y[:2], gdd, y[2:]])
        sel = (t_eval_ns >= a) & (t_eval_ns < b) if k < len(segs) - 1 else (t_eval_ns >= a)
        if b > a:
            ta, tb = 0.0, (b - a) * 1e-9
            coarse = solve_ivp(rhs, (ta, tb), x, method="DOP853", rtol=1e-7, atol=1e-14)
            scale = np.maximum(np.abs(coarse.y).max(axis=1), 1e-30)
            sol = solve_ivp(lambda t, z, scale=scale: rhs(t, z * scale) / scale, (ta, tb), x / scale,
                            method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True)
            assert sol.success, sol.message
            if sel.any():
                out[:, sel] = rows((t_eval_ns[sel] - a) * 1e-9, sol, scale)
            peak = np.maximum(peak, np.abs(rows(np.linspace(ta, tb, 50), sol, scale)).max(axis=1))
            x = sol.sol(tb) * scale
    assert np.isfinite(out).all()
    return out, peak


def row_units(modes, segs: List[RefSegment], peak: np.ndarray) -> np.ndarray:
    """The natural size of each row's rounding: γ's unit (the largest angle of the run and of the
    commands' terms) times ω^k (ω the fastest rate: servos, sines, modes) for γ̇, γ̈; for η_r the
    modal response to that γ̈ (|Γ_r| γ̈ / ω_r²) and its rate. The closed form sums terms of this
    size, so its rounding is ~1e-16 of them even where the state itself is near zero."""
    omega, _, gim = modes
    w = max([10.0] + [float(omega.max())] + [s.servo.omega_c for s in segs])
    ang = max(1e-3, float(peak[0]))
    gdd = max(ang * w * w, float(peak[2]))
    eta = np.maximum(np.abs(gim) * gdd / omega ** 2, peak[3:3 + omega.size])
    return np.concatenate([[ang, ang * w, gdd], eta, np.maximum(eta * omega, peak[3 + omega.size:])])


def assert_matches(mine: np.ndarray, ref: np.ndarray, peak: np.ndarray, units: np.ndarray):
    """|closed form − integration| ≤ REL_TOL of each row's peak over the run + 1e-11 of its unit."""
    err = np.abs(mine - ref).max(axis=1)
    tol = REL_TOL * peak + 1e-11 * units
    bad = err > tol
    assert not bad.any(), f"rows {np.flatnonzero(bad)}: error {err[bad]}, peak {peak[bad]}, unit {units[bad]}"


# -- strategies ----------------------------------------------------------------------------------
def floats(lo, hi):
    """Floats in [lo, hi] without subnormals (they only test the reference's own underflow)."""
    return st.floats(lo, hi, allow_subnormal=False)


def zero_or(lo, hi):
    """0, or ±[lo, hi]."""
    return st.one_of(st.just(0.0), floats(lo, hi), floats(-hi, -lo))


finite = st.floats(allow_nan=False, allow_infinity=False)
nonfinite = st.sampled_from([math.nan, math.inf, -math.inf])
huge = st.sampled_from([1e30, -1e30, 1e300, -1e300, 1.7e308, 5e-324])


@st.composite
def wing_modes(draw):
    n = draw(st.integers(1, 3))
    omega = np.sort(np.array(draw(st.lists(floats(3.0, 150.0), min_size=n, max_size=n, unique=True))))
    zeta = np.array(draw(st.lists(st.one_of(st.just(0.0), floats(0.0, 0.3)), min_size=n, max_size=n)))
    gim = np.array(draw(st.lists(st.one_of(st.just(0.0), floats(1e-3, 0.3), floats(-0.3, -1e-3)),
                                 min_size=n, max_size=n)))
    return omega, zeta, gim


@st.composite
def servos(draw, modes=None):
    """ζ_c anywhere in [0, 3] (0 and critical 1 included), ω_c in [0.5, 60] rad/s or equal to a mode's ω."""
    zc = draw(st.one_of(st.sampled_from([0.0, 1.0]), floats(0.0, 3.0)))
    choices = [floats(0.5, 60.0)]
    if modes is not None:
        choices.append(st.sampled_from([float(w) for w in modes[0] if w <= 60.0] or [6.0]))
    return Servo(zeta_c=zc, omega_c=draw(st.one_of(*choices)))


@st.composite
def commands(draw, resonances=()):
    """A hold, a sine (sometimes at a mode's or the servo's frequency) or a polynomial piece."""
    kind = draw(st.sampled_from(["hold", "sine", "poly", "poly_sine"]))
    if kind == "hold":
        return FlapCommand.hold(draw(floats(-1.5, 1.5)))
    if kind == "poly":
        return FlapCommand.polynomial(draw(st.lists(floats(-2.0, 2.0), min_size=1, max_size=6)))
    freqs = [floats(0.0, 20.0)] + ([st.sampled_from([w / TWO_PI for w in resonances])] if resonances else [])
    cmd = FlapCommand.sine(draw(floats(0.0, 1.0)), draw(st.one_of(*freqs)), offset=draw(floats(-0.5, 0.5)),
                           phase=draw(floats(-10.0, 10.0)))
    if kind == "poly_sine":
        cmd = FlapCommand(cmd.offset, cmd.amplitude, cmd.frequency_hz, cmd.phase,
                          tuple(draw(st.lists(floats(-2.0, 2.0), min_size=1, max_size=5))))
    return cmd


def bad_calls(draw, tl: Timeline):
    """A call on ``tl`` that must raise InputError (a description and a thunk)."""
    last = tl.last.t0_ns
    kind = draw(st.sampled_from(["past", "time_type", "gamma0", "gamma_dot0", "command_type", "servo_type",
                                 "freq_huge", "servo_huge"]))
    if kind == "past":
        t = last - draw(st.integers(1, 10 ** 12))
        return kind, lambda: tl.command(t, FlapCommand.hold(0.1))
    t = last + draw(st.integers(0, 300 * MS))
    if kind == "time_type":
        v = draw(st.sampled_from([float(t), str(t), True, None, np.float64(t), [t]]))
        return kind, lambda: tl.command(v, FlapCommand.hold(0.1))
    if kind == "gamma0":
        v = draw(st.one_of(nonfinite, st.sampled_from([[0.1, 0.2], {"gamma": 0.1}])))
        return kind, lambda: tl.command(t, FlapCommand.hold(0.1), gamma0=v)
    if kind == "gamma_dot0":
        v = draw(nonfinite)
        return kind, lambda: tl.command(t, FlapCommand.hold(0.1), gamma_dot0=v)
    if kind == "command_type":
        v = draw(st.sampled_from([0.1, "hold", (0.0, 0.1), None]))
        return kind, lambda: tl.command(t, v)
    if kind == "servo_type":
        v = draw(st.sampled_from([(0.5, 6.0), "servo", 6.0]))
        return kind, lambda: tl.command(t, FlapCommand.hold(0.1), v)
    if kind == "freq_huge":       # finite fields whose response is not: rejected with a clear error
        v = draw(st.sampled_from([1e200, 1e300, 1.7e308]))
        return kind, lambda: tl.command(t, FlapCommand.sine(1.0, v))
    v = draw(st.sampled_from([1e160, 1e300]))
    return kind, lambda: tl.command(t, FlapCommand.hold(0.1), Servo(0.5, v))


def snapshot(tl: Timeline, t_ns: np.ndarray):
    y, _ = tl.evaluate(t_ns)
    return ([(s.t0_ns, s.command, s.servo, s.gamma0, s.gamma_dot0, s.eta0.tobytes(), s.eta_dot0.tobytes())
             for s in tl.segments], y)


# -- the timeline ----------------------------------------------------------------------------------
@given(st.data())
def test_random_command_streams_equal_the_integration_and_bad_input_changes_nothing(data):
    draw = data.draw
    modes = draw(wing_modes(), label="modes")
    servo = draw(servos(modes), label="servo")
    n = modes[0].size
    t0 = draw(st.integers(0, 2 ** 62), label="t0_ns")
    g0, gd0 = draw(floats(-1.0, 1.0)), draw(floats(-3.0, 3.0))
    # 0 or at least 1e-4 of the range: a 1e-112 modal state only tests the reference's atol
    eta0 = np.array(draw(st.lists(zero_or(1e-7, 1e-3), min_size=n, max_size=n)))
    ed0 = np.array(draw(st.lists(zero_or(1e-6, 1e-2), min_size=n, max_size=n)))
    first = draw(commands(tuple(modes[0]) + (servo.omega_c,)), label="initial command")
    tl = Timeline(servo, *modes, t0_ns=t0, gamma0=g0, gamma_dot0=gd0, eta0=eta0, eta_dot0=ed0,
                  initial_command=first)
    ref = [RefSegment(t0, first, t0, servo, None, None)]
    rejected = 0
    for _ in range(draw(st.integers(1, 7), label="n_ops")):
        op = draw(st.sampled_from(["command", "command", "servo_change", "resync", "bad"]))
        last = tl.last
        if op == "bad":
            kind, call = bad_calls(draw, tl)
            probe = last.t0_ns + np.array([0, 1, 7 * MS, 400 * MS], dtype=np.int64)
            before = snapshot(tl, probe)
            with pytest.raises(InputError):
                call()
            after = snapshot(tl, probe)
            assert before[0] == after[0] and np.array_equal(before[1], after[1]), kind
            rejected += 1
            continue
        dt = draw(st.one_of(st.just(0), st.integers(1, 1000), st.integers(1, 400 * MS)), label="dt_ns")
        t = last.t0_ns + dt
        sv = None
        g, gd = None, None
        if op == "servo_change":          # what servo_node does on a live zeta_c/omega_c change
            sv = draw(servos(modes))
            cmd = last.command.continued(dt)
            gin = ref[-1].cmd, ref[-1].cmd_t0_ns
        else:
            cmd = draw(commands(tuple(modes[0]) + (last.servo.omega_c,)))
            gin = cmd, t
            if op == "resync":
                g, gd = draw(floats(-1.0, 1.0)), draw(floats(-3.0, 3.0))
        note(f"{op} at +{dt} ns: {cmd} {sv} γ0={g} γ̇0={gd}")
        tl.command(t, cmd, sv, gamma0=g, gamma_dot0=gd)
        if dt == 0:                        # replaces the last command, from that segment's initial state
            prev = ref.pop()
            if op == "servo_change":
                gin = prev.cmd, prev.cmd_t0_ns
            ref.append(RefSegment(t, *gin, sv or prev.servo, g if g is not None else prev.gamma0,
                                  gd if gd is not None else prev.gamma_dot0))
        else:
            ref.append(RefSegment(t, *gin, sv or ref[-1].servo, g, gd))
    # random instants in every segment and after the last one
    starts = [s.t0_ns for s in ref]
    t_end = starts[-1] + draw(st.integers(1, 500 * MS))
    t_eval = np.unique(np.concatenate([np.array(starts, dtype=np.int64),
                                       np.array(draw(st.lists(st.integers(starts[0], t_end), min_size=5,
                                                              max_size=25)), dtype=np.int64)]))
    x0 = np.concatenate([[g0, gd0], eta0, ed0])
    expected, peak = integrate_chain(modes, x0, ref, t_end, t_eval)
    y, _ = tl.evaluate(t_eval)
    assert np.isfinite(y).all()
    units = row_units(modes, ref, peak)
    assert_matches(y, expected, peak, units)
    # scalar queries (the fast path) agree with the array ones to rounding
    k = int(draw(st.integers(0, t_eval.size - 1)))
    s = tl.state(int(t_eval[k]))
    one = np.array([s.gamma, s.gamma_dot, s.gamma_ddot, *s.eta, *s.eta_dot])
    assert np.all(np.abs(one - y[:, k]) <= 1e-12 * np.abs(y[:, k]) + 1e-11 * units), (one, y[:, k])
    note(f"{len(ref)} segments, {rejected} rejected calls")


@given(st.data())
def test_huge_finite_values_are_rejected_or_give_finite_outputs(data):
    """Finite but absurd values (1e30 … 1.7e308 angles, rates, coefficients, frequencies): InputError
    with the timeline unchanged, or accepted with every output finite."""
    draw = data.draw
    modes = draw(wing_modes())
    tl = Timeline(Servo(0.5, 6.0), *modes)
    tl.command(100 * MS, FlapCommand.sine(0.3, 2.0))
    field = draw(st.sampled_from(["offset", "amplitude", "frequency_hz", "phase", "coefficient", "gamma0",
                                  "gamma_dot0", "omega_c", "zeta_c"]))
    v = abs(draw(huge)) if field in ("amplitude", "frequency_hz", "omega_c", "zeta_c") else draw(huge)
    probe = np.array([0, 100 * MS, 150 * MS, 10 ** 9], dtype=np.int64)
    before = snapshot(tl, probe)
    t = 200 * MS
    try:
        if field == "coefficient":
            cmd = FlapCommand.polynomial([0.0] * draw(st.integers(1, 5)) + [v])
        elif field in ("offset", "amplitude", "frequency_hz", "phase"):
            cmd = FlapCommand(**{"amplitude": 0.1, "frequency_hz": 1.0, field: v})
        else:
            cmd = FlapCommand.hold(0.1)
        sv = Servo(**{"zeta_c": 0.5, "omega_c": 6.0, field: v}) if field in ("omega_c", "zeta_c") else None
        kw = {field: v} if field in ("gamma0", "gamma_dot0") else {}
        tl.command(t, cmd, sv, **kw)
    except InputError:
        after = snapshot(tl, probe)
        assert before[0] == after[0] and np.array_equal(before[1], after[1])
        return
    horizon = np.array([t, t + 1, t + MS, t + 100 * MS, t + 10 ** 9], dtype=np.int64)
    y, _ = tl.evaluate(horizon)
    assert np.isfinite(y).all(), (field, v, y)


def test_huge_values_known_cases():
    """The cases the fuzzing found: a sine at 1e300 Hz (NaN modal response) and ω_c = 1e300
    (a ValueError from the plan's eigen-decomposition) are InputErrors, the timeline unchanged."""
    tl = Timeline(Servo(0.5, 6.0), [20.0, 90.0], 0.05, [0.2, -0.05])
    for call in (lambda: tl.command(MS, FlapCommand.sine(1.0, 1e300)),
                 lambda: tl.command(MS, FlapCommand.hold(1.0), Servo(0.5, 1e300))):
        with pytest.raises(InputError, match="finite"):
            call()
        assert len(tl.segments) == 1 and tl.last.t0_ns == 0


# -- the follower --------------------------------------------------------------------------------------
def servo_stream(draw, servo, n):
    """A servo's published segments (a servo-only Timeline): commands at random times."""
    tl = Timeline(servo, np.zeros(0), np.zeros(0), np.zeros(0), t0_ns=draw(st.integers(0, 10 ** 15)))
    for _ in range(n):
        tl.command(tl.last.t0_ns + draw(st.integers(1, 300 * MS)), draw(commands()))
    return [ServoSegment(s.t0_ns, s.command, s.servo, s.gamma0, s.gamma_dot0) for s in tl.segments]


@given(st.data())
def test_follower_lost_bad_and_new_servo_segments(data):
    """Segments of a servo, some lost (the follower re-synchronises γ, γ̇ from the next one), bad
    ones in between (InputError, follower unchanged), then optionally a new servo (another source:
    a fresh start at rest from its first segment): the follower's timeline equals the chained
    integration with the servo state taken from every received segment."""
    draw = data.draw
    modes = draw(wing_modes())
    servo = draw(servos(modes))
    stream = servo_stream(draw, servo, draw(st.integers(1, 6)))
    keep = [stream[0]] + [s for s in stream[1:] if draw(st.booleans())]
    f = SegmentFollower(*modes)
    for s in keep:
        f.follow(s, source="A")
        if draw(st.integers(0, 3)) == 0:
            tl = f.timeline
            probe = tl.last.t0_ns + np.array([0, 5 * MS, 300 * MS], dtype=np.int64)
            before = snapshot(tl, probe), f.resynchronised
            field = draw(st.sampled_from(["t0_ns", "gamma0", "gamma_dot0", "command", "servo"]))
            bad_value = {"t0_ns": draw(st.sampled_from([1.5, "1", None, True])), "gamma0": draw(nonfinite),
                         "gamma_dot0": draw(nonfinite), "command": None, "servo": (0.5, 6.0)}[field]
            past = draw(st.booleans()) and len(tl.segments) > 1     # a bad one from the past must not truncate
            t_bad = tl.segments[-2].t0_ns + 1 if past else tl.last.t0_ns + 1
            seg = ServoSegment(t_bad, FlapCommand.hold(0.2), servo, 0.0, 0.0)
            seg = ServoSegment(**dict(vars(seg), **{field: bad_value}))
            with pytest.raises(InputError):
                f.follow(seg, source="A")
            assert f.timeline is tl and (snapshot(tl, probe), f.resynchronised)[1] == before[1]
            after = snapshot(tl, probe)
            assert before[0][0] == after[0] and np.array_equal(before[0][1], after[1])
    refs = [RefSegment(s.t0_ns, s.command, s.t0_ns, s.servo,
                       s.gamma0, s.gamma_dot0) for s in keep]
    x0 = np.concatenate([[keep[0].gamma0, keep[0].gamma_dot0], np.zeros(2 * modes[0].size)])
    if draw(st.booleans()):          # the servo restarted: its first segment, a hold at rest, later
        t_new = keep[-1].t0_ns + draw(st.integers(1, 300 * MS))
        a = draw(floats(-0.5, 0.5))
        new = ServoSegment(t_new, FlapCommand.hold(a), draw(servos(modes)), a, 0.0)
        assert f.follow(new, source="B") == (NEW_SERVO,)
        refs = [RefSegment(t_new, new.command, t_new, new.servo, a, 0.0)]
        x0 = np.concatenate([[a, 0.0], np.zeros(2 * modes[0].size)])
    starts = [r.t0_ns for r in refs]
    t_end = starts[-1] + 300 * MS
    t_eval = np.unique(np.array(starts + draw(st.lists(st.integers(starts[0], t_end), min_size=5, max_size=20)),
                                dtype=np.int64))
    expected, peak = integrate_chain(modes, x0, refs, t_end, t_eval)
    y, _ = f.timeline.evaluate(t_eval)
    assert np.isfinite(y).all()
    assert_matches(y, expected, peak, row_units(modes, refs, peak))


def test_follower_new_servo_restarts_at_rest_and_counts():
    """Another source's segment (a restarted servo) restarts the timeline from it, modes at rest,
    counted in ``new_servos``; the same source continues as before; no source (bag analysis) never
    restarts."""
    omega, zeta, gim = np.array([20.0]), np.array([0.05]), np.array([0.2])
    f = SegmentFollower(omega, zeta, gim)
    sv = Servo(0.5, 6.0)
    f.follow(ServoSegment(0, FlapCommand.hold(0.0), sv, 0.0, 0.0), source=1)
    f.follow(ServoSegment(100 * MS, FlapCommand.sine(0.3, 2.0), sv, 0.0, 0.0), source=1)
    assert f.follow(ServoSegment(900 * MS, FlapCommand.hold(0.0), sv, 0.0, 0.0), source=2) == (NEW_SERVO,)
    assert f.new_servos == 1 and len(f.timeline.segments) == 1
    st_ = f.timeline.state(900 * MS)
    assert st_.gamma == 0.0 and np.all(st_.eta == 0.0) and np.all(st_.eta_dot == 0.0)
    assert f.follow(ServoSegment(950 * MS, FlapCommand.hold(0.1), sv, 0.0, 0.0), source=2) == ()
    # an older segment from a new source before the kept history: still a restart, named as such
    assert f.follow(ServoSegment(10 * MS, FlapCommand.hold(0.0), sv, 0.0, 0.0), source=3) == (NEW_SERVO,)
    g = SegmentFollower(omega, zeta, gim)
    for s in (ServoSegment(0, FlapCommand.hold(0.0), sv, 0.0, 0.0),
              ServoSegment(900 * MS, FlapCommand.hold(0.0), sv, 0.0, 0.0)):
        g.follow(s)
    assert g.new_servos == 0 and len(g.timeline.segments) == 2
    assert RESTARTED != NEW_SERVO


# -- the segment decoder -------------------------------------------------------------------------------
def _msg(dims, offset, data):
    return SimpleNamespace(layout=SimpleNamespace(dim=[SimpleNamespace(label=l, size=s, stride=s) for l, s in dims],
                                                  data_offset=offset), data=data)


value = st.one_of(finite, nonfinite, huge, st.integers(-2 ** 40, 2 ** 40).map(float))


@st.composite
def malformed_segments(draw):
    dims = draw(st.one_of(st.sampled_from(LAYOUTS).map(lambda d: [d]), st.lists(st.tuples(
        st.one_of(st.sampled_from([SEGMENT_LABEL, SEGMENT_V1_LABEL]), st.text(max_size=12)),
        st.integers(0, 2 ** 32 - 1)), max_size=3)))
    offset = draw(st.one_of(st.just(0), st.integers(0, 2 ** 32 - 1)))
    data = draw(st.lists(value, max_size=24))
    if draw(st.booleans()) and len(data) >= 4:    # plausible times, to reach the later checks
        for k in (0, 2):
            data[k] = float(draw(st.integers(-5, 2 ** 33)))
            data[k + 1] = float(draw(st.integers(-5, 10 ** 9 + 5)))
    return _msg(dims, offset, data)


@given(malformed_segments())
def test_decode_segment_of_malformed_messages_raises_input_error_only(msg):
    try:
        seg = decode_segment(msg)
    except InputError:
        return
    assert isinstance(seg.t0_ns, int) and 0 <= seg.t0_ns < 2 ** 63
    assert all(math.isfinite(v) for v in (seg.gamma0, seg.gamma_dot0, seg.command.offset, seg.servo.omega_c))


@given(st.sampled_from(LAYOUTS), st.integers(0, 2 ** 33), st.integers(0, 10 ** 9 - 1), st.data())
def test_decoded_segments_either_fail_or_follow_with_finite_outputs(layout, sec, nsec, data):
    """Any values in a segment layout (version 2 or 1), valid times: InputError from the decoder or
    the follower, or a timeline whose outputs are finite (what wing_node publishes)."""
    label, n = layout
    times = [float(sec), float(nsec)] * (2 if n == len(SEGMENT_FIELDS) else 1)     # t0 (and issued)
    values = data.draw(st.lists(value, min_size=n - len(times), max_size=n - len(times)))
    msg = _msg([(label, n)], 0, times + values)
    f = SegmentFollower(np.array([20.0, 90.0]), np.array([0.05, 0.05]), np.array([0.2, -0.05]))
    try:
        f.follow(decode_segment(msg))
    except InputError:
        assert f.timeline is None
        return
    t0 = f.timeline.last.t0_ns
    y, _ = f.timeline.evaluate(t0 + np.array([0, MS, 100 * MS, 10 ** 9], dtype=np.int64))
    assert np.isfinite(y).all()
