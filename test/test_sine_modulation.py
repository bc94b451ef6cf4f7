"""Phase-continuous sine modulation (``servo.modulated_sine``, ``Timeline.sine``): from a hold a
sine starts at phase 0, while a sine runs a new request keeps the running phase, an equal request
starts nothing; the servo under a 50 Hz frequency sweep against DOP853 of Eq. 17 driven by the
analytic input γ_in(t) = A(t)·sin(2π∫f dt) written out here."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from efw_ros.core.errors import InputError
from efw_ros.core.servo import FlapCommand, Servo, modulated_sine
from efw_ros.core.timeline import Timeline

S = 1_000_000_000
E = np.zeros(0)
SERVO = Servo(0.5, 6.0)


def servo_timeline(**kw):
    return Timeline(SERVO, E, E, E, t0_ns=0, **kw)


def test_from_a_hold_a_sine_starts_at_phase_zero():
    tl = servo_timeline(initial_command=FlapCommand.hold(0.1), gamma0=0.1)
    seg = tl.sine(2 * S, 0.3, 2.0, 0.05)
    assert seg.t0_ns == 2 * S and seg.command == FlapCommand.sine(0.3, 2.0, offset=0.05, phase=0.0)
    # after a trajectory piece (a polynomial) too
    tl.command(3 * S, FlapCommand.polynomial([0.1, 0.2, -0.3]))
    assert tl.sine(3 * S + 250_000_000, 0.2, 1.0).command.phase == 0.0
    # a "sine" of amplitude or frequency 0 is a hold: the next sine starts at phase 0
    assert modulated_sine(FlapCommand.sine(0.0, 3.0, phase=1.0), S, 0.3, 2.0).phase == 0.0
    assert modulated_sine(FlapCommand.sine(0.3, 0.0, phase=1.0), S, 0.3, 2.0).phase == 0.0


@pytest.mark.parametrize("elapsed_ns", [1, 123_456_789, 7 * S + 333_333_333, 3600 * S + 1])
def test_a_running_sine_keeps_its_phase(elapsed_ns):
    run = FlapCommand.sine(0.3, 2.7, offset=0.1, phase=0.4)
    new = modulated_sine(run, elapsed_ns, 0.2, 4.1, 0.05)
    # the analytic running phase, in exact rational arithmetic of the integer ns
    cycles = (27 * elapsed_ns) % (10 * S) / (10 * S)          # 2.7 Hz · elapsed, fractional part
    ref = math.fmod(0.4 + 2 * math.pi * cycles, 2 * math.pi)
    assert abs(new.phase - ref) <= 1e-12
    assert (new.amplitude, new.frequency_hz, new.offset) == (0.2, 4.1, 0.05)
    # same amplitude and offset: the commanded angle is continuous at the switch
    same_amp = modulated_sine(run, elapsed_ns, 0.3, 4.1, 0.1)
    assert abs(float(same_amp.angle(0.0)) - float(run.angle(elapsed_ns * 1e-9))) <= 1e-9


def test_an_equal_sine_starts_no_segment_and_the_timeline_is_unchanged():
    tl = servo_timeline()
    first = tl.sine(S, 0.3, 2.0)
    assert tl.sine(S + 400_000_000, 0.3, 2.0) is None
    assert tl.segments[-1] is first and len(tl.segments) == 2
    # a different offset is a new segment at the running phase 2π·2·0.5 = 2π ≡ 0 (mod 2π)
    seg = tl.sine(S + 500_000_000, 0.3, 2.0, 0.01)
    assert seg.command.offset == 0.01 and min(seg.command.phase, 2 * math.pi - seg.command.phase) <= 1e-12


def test_an_equal_sine_replaces_what_is_scheduled():
    tl = servo_timeline()
    tl.sine(S, 0.3, 2.0)
    tl.schedule(2 * S, [(0, FlapCommand.hold(0.2)), (S, FlapCommand.hold(0.0))])
    assert tl.scheduled_after(S + 100) == 2
    seg = tl.sine(S + 250_000_000, 0.3, 2.0)
    assert seg is not None and tl.scheduled_after(seg.t0_ns) == 0
    assert abs(seg.command.phase - math.pi) <= 1e-12               # 2π·2 Hz·0.25 s
    t = np.arange(S, 3 * S, 1_000_000, dtype=np.int64)
    ref = servo_timeline()
    ref.command(S, FlapCommand.sine(0.3, 2.0))
    np.testing.assert_allclose(tl.state(t).gamma, ref.state(t).gamma, rtol=0, atol=1e-12)


def test_bad_sine_requests_leave_the_timeline_unchanged():
    tl = servo_timeline()
    tl.sine(S, 0.3, 2.0)
    before = tl.segments
    for args in [(-0.1, 2.0), (0.3, -1.0), (math.nan, 2.0), (0.3, math.inf)]:
        with pytest.raises(InputError):
            tl.sine(2 * S, *args)
        assert tl.segments == before


def sweep(rate_hz=50.0, t_end=4.0, f0=1.0, f1=6.0, a0=0.2, a1=0.4):
    """The requests of a linear frequency and amplitude sweep sent at ``rate_hz``: [(t_ns, A, f)]."""
    n = int(round(t_end * rate_hz))
    dt_ns = int(round(S / rate_hz))
    return [(S + k * dt_ns, a0 + (a1 - a0) * k / n, f0 + (f1 - f0) * k / n) for k in range(n)]


def test_a_50_hz_frequency_sweep_follows_the_integrated_phase_and_dop853():
    reqs = sweep()
    tl = servo_timeline()
    for t, a, f in reqs:
        assert tl.sine(t, a, f) is not None
    last_t, _, _ = reqs[-1]
    # the analytic phase: 2π Σ f_k Δt_k (mod 2π), summed exactly here
    cycles = math.fsum(f * (t1 - t0) * 1e-9 for (t0, _, f), (t1, _, _) in zip(reqs[:-1], reqs[1:]))
    ref_phase = math.fmod(2 * math.pi * math.fmod(cycles, 1.0), 2 * math.pi)
    got = tl.last.command.phase
    assert min(abs(got - ref_phase), 2 * math.pi - abs(got - ref_phase)) <= 1e-9

    starts = np.array([t for t, _, _ in reqs]) * 1e-9
    amps = np.array([a for _, a, _ in reqs])
    freqs = np.array([f for _, _, f in reqs])
    phase0 = 2 * math.pi * np.concatenate([[0.0], np.cumsum(freqs[:-1] * np.diff(starts))])

    def gamma_in(t):
        if t < starts[0]:
            return 0.0
        k = np.searchsorted(starts, t, side="right") - 1
        return amps[k] * math.sin(phase0[k] + 2 * math.pi * freqs[k] * (t - starts[k]))

    zc, wc = SERVO.zeta_c, SERVO.omega_c
    edges = np.concatenate([starts, [starts[-1] + 0.5]])
    x = np.zeros(2)
    for a, b in zip(edges[:-1], edges[1:]):       # knot to knot (the input's rate jumps there)
        tt = np.linspace(a, b, 5)
        sol = solve_ivp(lambda s, y: [y[1], wc * wc * (gamma_in(s) - y[0]) - 2 * zc * wc * y[1]], (a, b), x,
                        method="DOP853", rtol=1e-12, atol=1e-14, t_eval=tt)
        st = tl.state(np.round(tt * 1e9).astype(np.int64))
        assert np.abs(st.gamma - sol.y[0]).max() <= 1e-9
        assert np.abs(st.gamma_dot - sol.y[1]).max() <= 1e-8
        x = sol.y[:, -1]
    # the commanded angle is continuous at every switch (the amplitude steps by 0.2/200 rad at most)
    segs = tl.segments[1:]
    for s0, s1 in zip(segs[:-1], segs[1:]):
        before = float(s0.command.angle((s1.t0_ns - s0.t0_ns) * 1e-9))
        assert abs(float(s1.command.angle(0.0)) - before) <= 0.2 / 200 + 1e-12
