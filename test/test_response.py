"""SegmentResponse against independent references: a DOP853 integration of the ODEs (written out
here, state rescaled so that every component is resolved), and hand-derived exact forms for the
degenerate cases (resonance, critical/over-damped servo, undamped servo at its own frequency).
Every comparison is max|error| / max|value| per output row."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from efw_ros.core.errors import InputError
from efw_ros.core.response import SegmentResponse
from efw_ros.core.servo import FlapCommand, Servo

TOL = 1e-9


def reference(servo, cmd, omega, zeta, gim, tau, gamma0=0.0, gamma_dot0=0.0, eta0=None, eta_dot0=None,
              force_coeff=None):
    """Rows γ, γ̇, γ̈, η, η̇ by DOP853 (rtol 1e-12) of Eq. 17 + Eq. 9/15 (or the point force)."""
    omega = np.atleast_1d(np.asarray(omega, float))
    n = omega.size
    zeta = np.broadcast_to(np.asarray(zeta, float), (n,))
    eta0 = np.zeros(n) if eta0 is None else np.asarray(eta0, float)
    eta_dot0 = np.zeros(n) if eta_dot0 is None else np.asarray(eta_dot0, float)
    W = 2 * math.pi * cmd.frequency_hz

    def u_in(t):
        return cmd.offset + cmd.amplitude * math.sin(W * t + cmd.phase)

    if force_coeff is None:
        zc, wc = servo.zeta_c, servo.omega_c
        coup = np.asarray(gim, float)

        def rhs(t, x):
            g, gd = x[0], x[1]
            gdd = wc * wc * (u_in(t) - g) - 2 * zc * wc * gd
            eta, ed = x[2:2 + n], x[2 + n:]
            return np.concatenate([[gd, gdd], ed, -omega ** 2 * eta - 2 * zeta * omega * ed + coup * gdd])
        x0 = np.concatenate([[gamma0, gamma_dot0], eta0, eta_dot0])
    else:
        coup = np.asarray(force_coeff, float)

        def rhs(t, x):
            eta, ed = x[2:2 + n], x[2 + n:]
            return np.concatenate([[0.0, 0.0], ed, -omega ** 2 * eta - 2 * zeta * omega * ed + coup * u_in(t)])
        x0 = np.concatenate([[0.0, 0.0], eta0, eta_dot0])
    T = float(tau[-1])
    coarse = solve_ivp(rhs, (0, T), x0, method="DOP853", rtol=1e-7, atol=1e-14)
    scale = np.maximum(np.abs(coarse.y).max(axis=1), 1e-300)
    sol = solve_ivp(lambda t, z: rhs(t, z * scale) / scale, (0, T), x0 / scale, method="DOP853",
                    rtol=1e-12, atol=1e-14, t_eval=tau)
    assert sol.success
    y = sol.y * scale[:, None]
    if force_coeff is None:
        gdd = servo.omega_c ** 2 * (np.array([u_in(t) for t in tau]) - y[0]) - 2 * servo.zeta_c * servo.omega_c * y[1]
    else:
        gdd = np.zeros_like(tau)
    return np.vstack([y[0], y[1], gdd, y[2:]])


def rel_err(y, ref):
    """max|error|/max|value| per row; rows that are identically zero must be reproduced exactly."""
    out = []
    for a, b in zip(y, ref):
        m = np.abs(b).max()
        out.append(np.abs(a - b).max() / m if m > 0 else (0.0 if np.all(a == 0) else np.inf))
    return np.array(out)


def check(resp, ref, tol=TOL):
    err = rel_err(resp, ref)
    assert np.all(np.isfinite(resp))
    assert err.max() <= tol, err


PAPER_F = np.array([2.56, 6.81, 16.57, 27.11, 44.33, 57.50, 59.24, 68.65, 71.97, 102.52])
PAPER_GIM = np.array([0.1837, -0.0334, -0.0178, 0.0092, 0.0064, 0.0000, 0.0007, 0.0027, -0.0011, -0.0032])
SERVO = Servo(0.5, 6.0)


def test_paper_sine_segment_ten_modes_vs_integrator():
    om = 2 * math.pi * PAPER_F
    cmd = FlapCommand.sine(math.radians(30), 1.0)
    tau = np.linspace(0, 4.2, 2101)
    r = SegmentResponse(SERVO, cmd, 0.0, 0.0, om, 0.07, PAPER_GIM)
    y = r.evaluate(tau)
    ref = reference(SERVO, cmd, om, 0.07, PAPER_GIM, tau)
    check(y, ref)
    assert np.all(y[3 + 5] == 0) and np.all(y[3 + 10 + 5] == 0)  # Γ_6 = 0: η_6 ≡ 0 exactly


def test_arbitrary_initial_state_and_command():
    rng = np.random.default_rng(7)
    om = 2 * math.pi * np.array([3.1, 11.0, 40.0])
    zeta = np.array([0.02, 0.07, 0.3])
    gim = np.array([0.2, -0.05, 0.01])
    cmd = FlapCommand.sine(0.3, 1.7, offset=-0.1, phase=2.0)
    servo = Servo(0.7, 9.0)
    kw = dict(gamma0=0.2, gamma_dot0=-1.3, eta0=rng.normal(size=3) * 1e-3, eta_dot0=rng.normal(size=3) * 1e-2)
    tau = np.linspace(0, 3.0, 1501)
    y = SegmentResponse(servo, cmd, kw["gamma0"], kw["gamma_dot0"], om, zeta, gim, kw["eta0"], kw["eta_dot0"]).evaluate(tau)
    check(y, reference(servo, cmd, om, zeta, gim, tau, **kw))


def test_initial_state_reproduced_exactly_at_tau0():
    r = SegmentResponse(SERVO, FlapCommand.hold(0.1), 0.3, -2.0, [16.0, 50.0], 0.05, [0.1, 0.02], [1e-3, -2e-4], [0.05, 0.01])
    y = r.evaluate([0.0])[:, 0]
    assert y[0] == 0.3 and y[1] == -2.0
    assert y[2] == pytest.approx(6.0 ** 2 * (0.1 - 0.3) - 2 * 0.5 * 6.0 * (-2.0), rel=1e-15)
    assert list(y[3:5]) == [1e-3, -2e-4] and list(y[5:7]) == [0.05, 0.01]
    g, gd, eta, eta_dot = r.state_at(0.0)
    assert (g, gd) == (0.3, -2.0)


# -- degenerate and nearly degenerate parameters ------------------------------------------------------
@pytest.mark.parametrize("rel", [0.0, 1e-12, 1e-9, 1e-7, 1e-5, 1e-3, 2.9e-2, 3.1e-2, 1e-1])
def test_undamped_mode_near_resonance_servo_driven(rel):
    """ζ_r = 0 and 2πf = ω_r(1 + rel): secular growth at rel = 0; clusters near the threshold."""
    f = 2.56
    w = 2 * math.pi * f * (1 + rel)
    cmd = FlapCommand.sine(0.5, f)
    tau = np.linspace(0, 4.0, 2001)
    r = SegmentResponse(SERVO, cmd, 0.0, 0.0, [w], 0.0, [0.18])
    assert r.resonant == (rel < 3e-2)   # both sides of the cluster (near-resonance) threshold are exercised
    check(r.evaluate(tau), reference(SERVO, cmd, [w], 0.0, [0.18], tau))


@pytest.mark.parametrize("dz", [0.0, 1e-9, -1e-9, 1e-6, -1e-4])
def test_critically_damped_servo_step(dz):
    """ζ_c = 1: γ = θ − Δ(1 + ωτ)e^{−ωτ} exactly (dz = 0), near versions vs the integrator."""
    wc, g0, th = 6.0, 0.1, -0.2
    servo = Servo(1.0 + dz, wc)
    cmd = FlapCommand.hold(th)
    om, gim = [2 * math.pi * 2.56, 40.0], [0.18, -0.03]
    tau = np.linspace(0, 3.0, 1501)
    y = SegmentResponse(servo, cmd, g0, 0.0, om, 0.07, gim).evaluate(tau)
    if dz == 0.0:
        d, e = th - g0, np.exp(-wc * tau)
        exact = np.vstack([th - d * (1 + wc * tau) * e, d * wc * wc * tau * e, d * wc * wc * (1 - wc * tau) * e])
        check(y[:3], exact, 1e-12)
    check(y, reference(servo, cmd, om, 0.07, gim, tau, gamma0=g0))


def test_overdamped_servo_step_exact():
    wc, z, g0, th = 6.0, 2.5, 0.0, 0.3
    p1, p2 = -wc * (z - math.sqrt(z * z - 1)), -wc * (z + math.sqrt(z * z - 1))
    tau = np.linspace(0, 3.0, 1501)
    servo = Servo(z, wc)
    cmd = FlapCommand.hold(th)
    y = SegmentResponse(servo, cmd, g0, 0.0, [16.0], 0.07, [0.18]).evaluate(tau)
    d = th - g0
    gamma = th - d * (p2 * np.exp(p1 * tau) - p1 * np.exp(p2 * tau)) / (p2 - p1)
    gamma_dot = -d * p1 * p2 * (np.exp(p1 * tau) - np.exp(p2 * tau)) / (p2 - p1)
    check(y[:2], np.vstack([gamma, gamma_dot]), 1e-12)
    check(y, reference(servo, cmd, [16.0], 0.07, [0.18], tau))


@pytest.mark.parametrize("rel", [0.0, 1e-8, -1e-8, 1e-5])
def test_mode_equal_to_servo_poles(rel):
    """ω_r = ω_c(1 + rel) with ζ_r = ζ_c: γ̈ excites the mode at its own (double) poles."""
    servo = Servo(0.07, 6.0)
    w = 6.0 * (1 + rel)
    for cmd in (FlapCommand.hold(0.2), FlapCommand.sine(0.3, 1.0)):
        tau = np.linspace(0, 6.0, 1501)
        y = SegmentResponse(servo, cmd, 0.0, 0.0, [w], 0.07, [0.18]).evaluate(tau)
        check(y, reference(servo, cmd, [w], 0.07, [0.18], tau))


def test_undamped_servo_driven_at_its_frequency_exact():
    """ζ_c = 0, ω_c = 2πf: γ = (a/2)(sin ωτ − ωτ cos ωτ) from rest."""
    f, a = 1.0, 0.4
    wc = 2 * math.pi * f
    servo = Servo(0.0, wc)
    cmd = FlapCommand.sine(a, f)
    tau = np.linspace(0, 4.0, 2001)
    y = SegmentResponse(servo, cmd, 0.0, 0.0, [30.0], 0.05, [0.1]).evaluate(tau)
    gamma = a / 2 * (np.sin(wc * tau) - wc * tau * np.cos(wc * tau))
    check(y[:1], gamma[None], 1e-12)
    check(y, reference(servo, cmd, [30.0], 0.05, [0.1], tau))


@pytest.mark.parametrize("rel", [0.0, 1e-9, 1e-6])
def test_triple_pole_undamped_servo_mode_and_command(rel):
    """ζ_c = ζ_r = 0 and ω_c = ω_r = 2πf (1 + rel): triple poles ±iω, growth ∝ τ²."""
    f = 1.5
    w = 2 * math.pi * f
    servo = Servo(0.0, w * (1 + rel))
    cmd = FlapCommand.sine(0.2, f)
    tau = np.linspace(0, 3.0, 1501)
    y = SegmentResponse(servo, cmd, 0.0, 0.0, [w * (1 - rel)], 0.0, [0.18]).evaluate(tau)
    check(y, reference(servo, cmd, [w * (1 - rel)], 0.0, [0.18], tau))


@pytest.mark.parametrize("zeta_r", [1.0, 1.0 - 1e-9, 1.0 + 1e-6, 1.0 + 1e-4, 1.0 + 1e-3, 1.01, 3.0])
def test_critically_and_over_damped_mode_with_critical_servo(zeta_r):
    """ζ_r ≈ 1 and ζ_c = 1 with ω_r = ω_c: a (nearly) fourfold real pole."""
    servo = Servo(1.0, 8.0)
    cmd = FlapCommand.sine(0.2, 0.5, offset=0.1)
    tau = np.linspace(0, 3.0, 1501)
    kw = dict(gamma0=0.05, gamma_dot0=0.3, eta0=[1e-3], eta_dot0=[-1e-2])
    y = SegmentResponse(servo, cmd, 0.05, 0.3, [8.0], zeta_r, [0.18], [1e-3], [-1e-2]).evaluate(tau)
    check(y, reference(servo, cmd, [8.0], zeta_r, [0.18], tau, **kw))


def test_free_critically_damped_mode_exact():
    """Γ = 0, ζ = 1: η = (η0 + (η̇0 + ωη0)τ)e^{−ωτ}."""
    w = 20.0
    tau = np.linspace(0, 1.0, 501)
    y = SegmentResponse(SERVO, FlapCommand.sine(0.5, 1.0), 0.0, 0.0, [w], 1.0, [0.0], [2e-3], [0.1]).evaluate(tau)
    eta = (2e-3 + (0.1 + w * 2e-3) * tau) * np.exp(-w * tau)
    check(y[3:4], eta[None], 1e-12)


def test_random_parameters_vs_integrator():
    rng = np.random.default_rng(11)
    for _ in range(4):
        servo = Servo(rng.uniform(0.0, 2.0), rng.uniform(2.0, 30.0))
        cmd = FlapCommand.sine(rng.uniform(0, 0.5), rng.uniform(0, 5), offset=rng.normal(0, 0.2), phase=rng.uniform(-3, 3))
        om = rng.uniform(5, 300, 3)
        zeta = rng.uniform(0, 0.9, 3)
        gim = rng.normal(0, 0.1, 3)
        kw = dict(gamma0=rng.normal(0, 0.2), gamma_dot0=rng.normal(0, 1), eta0=rng.normal(0, 1e-3, 3),
                  eta_dot0=rng.normal(0, 1e-2, 3))
        tau = np.linspace(0, 2.0, 801)
        y = SegmentResponse(servo, cmd, kw["gamma0"], kw["gamma_dot0"], om, zeta, gim, kw["eta0"], kw["eta_dot0"]).evaluate(tau)
        check(y, reference(servo, cmd, om, zeta, gim, tau, **kw))


def test_zero_frequency_sine_is_a_constant_command():
    cmd = FlapCommand(offset=0.1, amplitude=0.2, frequency_hz=0.0, phase=0.3)
    tau = np.linspace(0, 10.0, 2001)
    y = SegmentResponse(SERVO, cmd, 0.0, 0.0, [16.0, 90.0], 0.07, [0.18, 0.02]).evaluate(tau)
    check(y, reference(SERVO, cmd, [16.0, 90.0], 0.07, [0.18, 0.02], tau))
    assert abs(y[0, -1] - (0.1 + 0.2 * math.sin(0.3))) < 1e-11  # e^{-30}: settled


def test_zero_gim_mode_is_exactly_zero_or_free_decay():
    w, z = 30.0, 0.05
    tau = np.linspace(0, 2.0, 1001)
    r = SegmentResponse(SERVO, FlapCommand.sine(0.5, 1.0), 0.0, 0.0, [w, w], z, [0.0, 0.0], [0.0, 2e-3], [0.0, -0.1])
    y = r.evaluate(tau)
    assert np.all(y[3] == 0.0) and np.all(y[5] == 0.0)
    wd = w * math.sqrt(1 - z * z)
    eta = np.exp(-z * w * tau) * (2e-3 * np.cos(wd * tau) + (-0.1 + z * w * 2e-3) / wd * np.sin(wd * tau))
    check(y[4:5], eta[None], 1e-12)


def test_rest_and_hold_at_rest_angle_gives_exact_rest():
    y = SegmentResponse(SERVO, FlapCommand.hold(0.0), 0.0, 0.0, [16.0], 0.07, [0.18]).evaluate(np.linspace(0, 1, 11))
    assert np.all(y == 0.0)


@pytest.mark.parametrize("servo, omega", [(SERVO, 2 * math.pi * PAPER_F), (Servo(1.0, 6.0), [6.0, 16.0]),
                                           (Servo(0.07, 16.0), [16.0, 16.5])])
def test_long_segment_stays_finite_and_settles(servo, omega):
    """A hold lasting 1e5 s (cluster blocks included): settled on the held angle, modes at rest."""
    n = len(omega)
    r = SegmentResponse(servo, FlapCommand.hold(0.2), -0.1, 0.5, omega, 0.07, PAPER_GIM[:n], np.full(n, 1e-4), np.zeros(n))
    y = r.evaluate(np.array([1000.0, 1e5]))
    assert np.all(np.isfinite(y))
    assert np.all(np.abs(y[0] - 0.2) < 1e-14) and np.all(np.abs(y[1:]) < 1e-14)
    assert np.allclose(r.evaluate_one(1e5), y[:, 1], rtol=0, atol=1e-15)


# -- bad input --------------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, field", [
    (dict(omega=[16.0, math.nan]), "omega"),
    (dict(omega=[-1.0]), "omega"),
    (dict(zeta=-0.1), "zeta"),
    (dict(zeta=[0.1, 0.2, 0.3]), "zeta"),
    (dict(gim=[math.inf]), "gim"),
    (dict(gamma0=math.nan), "gamma0"),
    (dict(gamma_dot0=math.inf), "gamma_dot0"),
    (dict(eta0=[0.0, 1.0]), "eta0"),
    (dict(eta_dot0=[math.nan]), "eta_dot0"),
    (dict(servo="fast"), "servo"),
    (dict(command=0.3), "command"),
])
def test_bad_input_names_the_field(kwargs, field):
    args = dict(servo=SERVO, command=FlapCommand.hold(0.1), gamma0=0.0, gamma_dot0=0.0, omega=[16.0], zeta=0.07,
                gim=[0.18], eta0=None, eta_dot0=None)
    args.update(kwargs)
    with pytest.raises(InputError) as exc:
        SegmentResponse(**args)
    assert exc.value.field == field


def test_bad_tau():
    r = SegmentResponse(SERVO, FlapCommand.hold(0.1), 0.0, 0.0, [16.0], 0.07, [0.18])
    with pytest.raises(InputError) as exc:
        r.evaluate([0.0, math.nan])
    assert exc.value.field == "tau"


# -- the cached plan (x-independent part) ------------------------------------------------------------
@pytest.mark.parametrize("servo", [SERVO, Servo(1.0, 6.0)])
def test_cached_plan_serves_new_amplitude_phase_offset_and_initial_state(servo):
    """A second segment with the same servo, frequency and modes reuses the first one's plan (the
    poles are the same object) and is as exact for its own amplitude, phase, offset and initial
    state (vs DOP853); a hold reuses one plan for any angle."""
    om = 2 * math.pi * PAPER_F
    rng = np.random.default_rng(5)
    tau = np.linspace(0, 1.5, 601)
    first = None
    for _ in range(3):
        cmd = FlapCommand.sine(rng.uniform(0.05, 0.4), 2.0, offset=rng.uniform(-0.3, 0.3), phase=rng.uniform(-3, 3))
        kw = dict(gamma0=rng.normal(0, 0.2), gamma_dot0=rng.normal(0, 1), eta0=rng.normal(0, 1e-3, 10),
                  eta_dot0=rng.normal(0, 1e-2, 10))
        kw["eta0"][5] = kw["eta_dot0"][5] = 0.0               # Γ_6 = 0 at rest: exactly zero
        r = SegmentResponse(servo, cmd, kw["gamma0"], kw["gamma_dot0"], om, 0.07, PAPER_GIM, kw["eta0"], kw["eta_dot0"])
        first = first or r
        assert r.poles is first.poles
        y = r.evaluate(tau)
        check(y, reference(servo, cmd, om, 0.07, PAPER_GIM, tau, **kw))
        assert np.all(y[3 + 5] == 0) and np.all(y[3 + 10 + 5] == 0)
    holds = [SegmentResponse(servo, FlapCommand.hold(a), 0.1, -0.2, om, 0.07, PAPER_GIM, np.full(10, 1e-4), np.zeros(10))
             for a in (0.3, -0.2)]
    assert holds[0].poles is holds[1].poles
    check(holds[1].evaluate(tau), reference(servo, FlapCommand.hold(-0.2), om, 0.07, PAPER_GIM, tau, gamma0=0.1,
                                            gamma_dot0=-0.2, eta0=np.full(10, 1e-4), eta_dot0=np.zeros(10)))
