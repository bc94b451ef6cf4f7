"""Polynomial command pieces (trajectory splines): the servo (Eq. 17) and every mode (Eq. 9/15)
driven by γ_in(τ) = Σ_k p_k τ^k, degree ≤ 5, against a DOP853 integration (rtol 1e-12, state
rescaled per component) of the same ODEs with the polynomial written out here; degenerate
servo/mode combinations; the short-time power series against the spectral form; chaining."""
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from test_response import rel_err

from efw_ros.core.response import SegmentResponse, WingModes
from efw_ros.core.servo import FlapCommand, Servo
from efw_ros.core.timeline import Timeline

PAPER_F = np.array([2.56, 6.81, 16.57, 27.11, 44.33, 57.50, 59.24, 68.65, 71.97, 102.52])
PAPER_GIM = np.array([0.1837, -0.0334, -0.0178, 0.0092, 0.0064, 0.0000, 0.0007, 0.0027, -0.0011, -0.0032])
OMEGA = 2 * math.pi * PAPER_F


def integrate(servo, gamma_in, omega, zeta, gim, tau, x0):
    """Rows γ, γ̇, γ̈, η, η̇ by DOP853 (rtol 1e-12) of γ'' + 2ζ_cω_cγ' + ω_c²γ = ω_c²γ_in(τ),
    η'' + 2ζω η' + ω²η = Γγ̈, each component rescaled by its magnitude (coarse pass)."""
    omega, gim = np.asarray(omega, float), np.asarray(gim, float)
    n = omega.size
    zeta = np.broadcast_to(np.asarray(zeta, float), (n,))
    zc, wc = servo.zeta_c, servo.omega_c

    def rhs(t, x):
        gdd = wc * wc * (gamma_in(t) - x[0]) - 2 * zc * wc * x[1]
        return np.concatenate([[x[1], gdd], x[2 + n:], -omega ** 2 * x[2:2 + n] - 2 * zeta * omega * x[2 + n:] + gim * gdd])
    T = float(tau[-1])
    coarse = solve_ivp(rhs, (0, T), x0, method="DOP853", rtol=1e-7, atol=1e-16, max_step=T / 20)
    scale = np.maximum(np.abs(coarse.y).max(axis=1), 1e-300)
    sol = solve_ivp(lambda t, z: rhs(t, z * scale) / scale, (0, T), x0 / scale, method="DOP853", rtol=1e-12,
                    atol=1e-14, t_eval=tau, max_step=T / 20)
    assert sol.success
    y = sol.y * scale[:, None]
    gdd = wc * wc * (np.array([gamma_in(t) for t in tau]) - y[0]) - 2 * zc * wc * y[1]
    return np.vstack([y[:2], gdd, y[2:]])


def horner(p):
    def f(t):
        acc = 0.0
        for c in reversed(p):
            acc = acc * t + c
        return acc
    return f


CASES = {
    "paper servo": (Servo(0.5, 6.0), OMEGA, 0.07, PAPER_GIM),
    "critically damped servo (double pole)": (Servo(1.0, 6.0), OMEGA[:4], 0.07, PAPER_GIM[:4]),
    "mode at the servo's poles": (Servo(0.07, 2 * math.pi * 2.56), OMEGA[:3], 0.07, PAPER_GIM[:3]),
    "undamped servo and mode": (Servo(0.0, 9.0), [30.0, 9.0 * 1.7], 0.0, [0.2, -0.05]),
    "overdamped servo, critical mode": (Servo(2.5, 6.0), [20.0, 70.0], [1.0, 0.3], [0.2, -0.05]),
    "fourfold pole (ζ_c = ζ_r = 1, ω_c = ω_r)": (Servo(1.0, 8.0), [8.0], 1.0, [0.18]),
}
PIECES = [[0.1, -0.8], [0.05, 0.3, -2.0, 4.0], [-0.1, 0.4, 1.5, -3.0, 2.0, -0.7]]


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("p", PIECES, ids=["linear", "cubic", "quintic"])
def test_polynomial_piece_vs_integrator(case, p):
    """0–1.2 s (the spectral form) from a non-rest state: every row within 1e-9 of its peak."""
    servo, om, zeta, gim = CASES[case]
    n = len(om)
    rng = np.random.default_rng(len(p) + n)
    x0 = np.concatenate([[0.02, -0.3], rng.normal(0, 1e-4, n), rng.normal(0, 1e-3, n)])
    tau = np.linspace(0, 1.2, 601)
    r = SegmentResponse(servo, FlapCommand.polynomial(p), x0[0], x0[1], om, zeta, gim, x0[2:2 + n], x0[2 + n:])
    err = rel_err(r.evaluate(tau), integrate(servo, horner(p), om, zeta, gim, tau, x0))
    assert err.max() <= 1e-9, err
    one = np.array([r.evaluate_one(t) for t in tau[::50]]).T
    assert rel_err(one, r.evaluate(tau[::50])).max() <= 1e-12


@pytest.mark.parametrize("case", list(CASES))
def test_short_rough_quintic_has_no_cancellation(case):
    """A quintic over 5 ms that moves 0.3 rad and back with large interior curvature (p_5 ~ 1e12):
    the polynomial particular solution would cancel to 1e-6 … 1e-2 of the peak here (|γ_p(0)| is
    1e8 … 1e14 rad); the closed form (short-time power series, and the spectral form beyond it)
    stays within 1e-9 of the peak of every row."""
    servo, om, zeta, gim = CASES[case]
    T = 5e-3
    # the quintic through (0, 0, 0) at τ = 0 and (0, 0, 0) at T with γ_in(T/2) = 0.3
    p = np.array([0.0, 0.0, 0.0, 1.0, -2.0 / T, 1.0 / T ** 2])
    p *= 0.3 / horner(p)(T / 2)
    n = len(om)
    tau = np.linspace(0, 3 * T, 301)
    r = SegmentResponse(servo, FlapCommand.polynomial(p), 0.0, 0.0, om, zeta, gim)
    ref = integrate(servo, horner(p), om, zeta, gim, tau, np.zeros(2 + 2 * n))
    err = rel_err(r.evaluate(tau), ref)
    assert err.max() <= 1e-9, err


def test_power_series_and_spectral_form_agree_at_the_switch():
    """Both exact forms of the response from rest, just below and above τ = TAYLOR_RADIUS/ρ."""
    for servo, om, zeta, gim in CASES.values():
        modes = WingModes(om, zeta, gim)
        sp = modes.servo_plan(servo)
        ir = sp.input
        u = np.array([0.0, 0.4, -1.5, 3.0, 2.0, -0.7])
        t0 = ir.t_taylor
        t = np.array([t0 * (1 - 1e-12), t0 * (1 + 1e-12)])
        below, above = np.zeros((sp.plan.rows, 1)), np.zeros((sp.plan.rows, 1))
        ir.add(below, t[:1], u)
        ir.add(above, t[1:], u)
        scale = np.maximum(np.abs(below), 1e-300)
        assert np.all(np.abs(below - above) <= 1e-12 * scale + 1e-11 * np.abs(below).max(axis=0))


def test_chained_cubic_spline_vs_integration():
    """A cubic spline through 12 points 5 ms apart (a flapping trajectory), each piece one
    segment chained from the exact state, then a hold: vs one DOP853 run over the whole spline."""
    servo = Servo(0.5, 6.0)
    h_ns = 5_000_000
    times = np.arange(13) * h_ns
    pos = 0.4 * np.sin(2 * np.pi * 8.0 * times * 1e-9)
    vel = 0.4 * 2 * np.pi * 8.0 * np.cos(2 * np.pi * 8.0 * times * 1e-9)
    h = h_ns * 1e-9
    pieces = []
    for k in range(12):
        d = pos[k + 1] - pos[k]
        pieces.append([pos[k], vel[k], (3 * d - (2 * vel[k] + vel[k + 1]) * h) / h ** 2,
                       (-2 * d + (vel[k] + vel[k + 1]) * h) / h ** 3])
    tl = Timeline(servo, OMEGA, 0.07, PAPER_GIM, initial_command=FlapCommand.polynomial(pieces[0]))
    for k in range(1, 12):
        tl.command(int(times[k]), FlapCommand.polynomial(pieces[k]))
    tl.command(int(times[12]), FlapCommand.hold(pos[12]))

    def gamma_in(t):
        k = min(int(t / h), 12)
        return horner(pieces[k])(t - k * h) if k < 12 else pos[12]
    t_ns = np.linspace(0, 0.1e9, 1001).round().astype(np.int64)
    x0 = np.zeros(22)
    # integrate piece by piece (the input has kinks in γ_in'' at the knots)
    refs, mine = [], []
    edges = list(times) + [t_ns[-1]]
    for k in range(13):
        sel = (t_ns >= edges[k]) & ((t_ns < edges[k + 1]) | (k == 12))
        tt = np.union1d(t_ns[sel], [edges[k], edges[k + 1]])
        ref = integrate(servo, lambda t, k=k: gamma_in(t + edges[k] * 1e-9), OMEGA, 0.07, PAPER_GIM,
                        (tt - edges[k]) * 1e-9, x0)
        x0 = np.concatenate([ref[:2, -1], ref[3:, -1]])
        refs.append(ref[:, np.searchsorted(tt, t_ns[sel])])
        mine.append(tl.evaluate(t_ns[sel])[0])
    err = rel_err(np.hstack(mine), np.hstack(refs))
    assert err.max() <= 1e-9, err
    assert np.all(np.hstack(mine)[3 + 5] == 0.0)                 # Γ_6 = 0: exactly at rest


def test_continued_polynomial_is_the_same_input_and_the_same_response():
    """continued(Δ) re-expresses p(τ + Δ) exactly: a new segment with it at Δ (servo change mid-
    piece) continues the same γ, η to rounding."""
    cmd = FlapCommand.polynomial([0.1, 0.5, -3.0, 8.0, -4.0])
    d_ns = 3_000_001
    new = cmd.continued(d_ns)
    tau = np.linspace(0, 0.01, 11)
    ref = horner([0.1, 0.5, -3.0, 8.0, -4.0])
    assert np.allclose(new.angle(tau), [ref(t + d_ns * 1e-9) for t in tau], rtol=0, atol=1e-15)
    assert np.allclose(new.rate(0.0), cmd.rate(d_ns * 1e-9), rtol=1e-14)
    a = Timeline(Servo(0.5, 6.0), OMEGA, 0.07, PAPER_GIM, initial_command=cmd)
    b = Timeline(Servo(0.5, 6.0), OMEGA, 0.07, PAPER_GIM, initial_command=cmd)
    b.command(d_ns, new)
    t = np.array([d_ns + 1_000_000, d_ns + 4_000_000])
    ya, yb = a.evaluate(t)[0], b.evaluate(t)[0]
    assert np.all(np.abs(ya - yb) <= 1e-12 * np.abs(ya).max(axis=1, keepdims=True))


def test_polynomial_command_validation_and_values():
    from efw_ros.core.errors import InputError
    c = FlapCommand.polynomial([1.0, 2.0, 3.0, 0.0])
    assert c.degree == 2 and c == FlapCommand(offset=1.0, coefficients=(2.0, 3.0)) and not c.is_constant
    assert c.angle(2.0) == 17.0 and c.rate(2.0) == 14.0 and c.acceleration(2.0) == 6.0
    assert FlapCommand.polynomial([0.3]) == FlapCommand.hold(0.3)
    assert FlapCommand.polynomial([0.2] + [0.0] * 6).is_constant          # trailing zeros: the same function
    for bad, field in (([], "coefficients"), ([0.0] * 6 + [1.0], "coefficients"), ([0.0, math.nan], "coefficients[1]"),
                       (3.0, "coefficients")):
        with pytest.raises(InputError) as exc:
            FlapCommand.polynomial(bad)
        assert exc.value.field == field


@settings(max_examples=25, deadline=None)
@example(p=[0.5, 0.5], zc=0.0, wc=2.0, g0=0.5, gd0=0.5, t_end=2e-3)   # γ̈ ≡ 0: found by hypothesis in CI
@given(p=st.lists(st.floats(-5, 5), min_size=2, max_size=6), zc=st.floats(0.0, 2.0), wc=st.floats(2.0, 40.0),
       g0=st.floats(-0.5, 0.5), gd0=st.floats(-2, 2), t_end=st.sampled_from([2e-3, 0.05, 0.8]))
def test_property_polynomial_pieces_vs_integrator(p, zc, wc, g0, gd0, t_end):
    """Random pieces, servos and initial states (two modes, one near the servo): within 1e-9."""
    servo = Servo(zc, wc)
    om, gim = [wc * 1.01, 3.0 * wc + 20.0], [0.18, -0.04]
    tau = np.linspace(0, t_end, 41)
    x0 = np.array([g0, gd0, 1e-4, -1e-5, 1e-3, 2e-3])
    r = SegmentResponse(servo, FlapCommand.polynomial(p), g0, gd0, om, 0.05, gim, x0[2:4], x0[4:])
    y, ref = r.evaluate(tau), integrate(servo, horner(p), om, 0.05, gim, tau, x0)
    err = rel_err(y, ref)
    # γ̈ = ω_c²(γ_in − γ) − 2ζ_cω_cγ̇ is a difference of terms of size ω_c²|γ| + 2ζ_cω_c|γ̇|: where the
    # servo follows the input exactly (ζ_c = 0 started on a ramp: γ̈ ≡ 0) both sides hold only the
    # rounding of those terms, so the γ̈ row is measured against them, not against its own ~1e-16
    terms = wc * wc * np.abs(ref[0]).max() + 2 * zc * wc * np.abs(ref[1]).max()
    if terms > 0:
        err[2] = np.abs(y[2] - ref[2]).max() / max(np.abs(ref[2]).max(), terms)
    assert err.max() <= 1e-9, err
