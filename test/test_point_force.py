"""PointForceResponse (the Fig. 8 load: the modes under a point force, no servo) against exact
resonance forms and a DOP853 integration of Eq. 9 with N_r = φ_r F(τ) (Eq. 10)."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from test_response import check, reference, rel_err

from efw_ros.core.errors import InputError
from efw_ros.core.point_force import PointForceResponse
from efw_ros.core.servo import FlapCommand

OMEGA = 2 * math.pi * np.array([2.56, 6.81])


def test_undamped_mode_at_resonance_point_force_exact():
    """η'' + ω²η = φF0 sin ωτ from rest: η = φF0/(2ω²)(sin ωτ − ωτ cos ωτ), η̇ = φF0 τ sin(ωτ)/2."""
    w, phi, F0 = 2 * math.pi * 2.56, 0.7, 0.1
    cmd = FlapCommand.sine(F0, 2.56)
    tau = np.linspace(0, 5.0, 2001)
    r = PointForceResponse(cmd, [w], 0.0, [phi])
    assert r.resonant
    y = r.evaluate(tau)
    eta = phi * F0 / (2 * w * w) * (np.sin(w * tau) - w * tau * np.cos(w * tau))
    eta_dot = phi * F0 * tau * np.sin(w * tau) / 2
    check(y[3:], np.vstack([eta, eta_dot]), 1e-12)
    assert np.all(y[:3] == 0)


def test_point_force_resonance_near_exact_limit():
    """2πf = ω(1 + 1e-8): within 1e-7 of the exact resonance form (difference is O(rel·ωτ))."""
    w, phi, F0 = 2 * math.pi * 2.56, 0.7, 0.1
    cmd = FlapCommand.sine(F0, 2.56 * (1 + 1e-8))
    tau = np.linspace(0, 5.0, 2001)
    y = PointForceResponse(cmd, [w], 0.0, [phi]).evaluate(tau)
    eta = phi * F0 / (2 * w * w) * (np.sin(w * tau) - w * tau * np.cos(w * tau))
    assert rel_err(y[3:4], eta[None])[0] < 1e-6
    check(y, reference(None, cmd, [w], 0.0, None, tau, force_coeff=[phi]))


def test_constant_point_force_static_deflection():
    """F = F0 held: η → φF0/ω², oscillating about it from the initial state."""
    om, phi = np.array([16.0, 90.0]), np.array([0.7, -0.2])
    cmd = FlapCommand.hold(0.3)
    tau = np.linspace(0, 4.0, 2001)
    r = PointForceResponse(cmd, om, [0.05, 0.0], phi, eta0=[1e-4, 0.0], eta_dot0=[0.0, 1e-3])
    y = r.evaluate(tau)
    check(y, reference(None, cmd, om, [0.05, 0.0], None, tau, eta0=[1e-4, 0.0], eta_dot0=[0.0, 1e-3], force_coeff=phi))
    assert r.evaluate([200.0])[3, 0] == pytest.approx(0.7 * 0.3 / 16.0 ** 2, rel=1e-12)


@pytest.mark.parametrize("cmd", [FlapCommand.sine(0.1, 1.3, offset=0.02, phase=0.4),
                                 FlapCommand.polynomial([0.05, -0.2, 0.4, -0.1])])
def test_point_force_sine_and_polynomial_vs_integrator(cmd):
    om, phi, zeta = np.array([16.0, 43.0, 120.0]), np.array([0.7, -0.2, 0.05]), [0.07, 0.0, 1.0]
    tau = np.linspace(0, 2.0, 801)
    kw = dict(eta0=[1e-4, -2e-4, 0.0], eta_dot0=[0.0, 1e-3, 2e-3])
    y = PointForceResponse(cmd, om, zeta, phi, **kw).evaluate(tau)

    def rhs(t, x):
        return np.concatenate([x[3:], -om ** 2 * x[:3] - 2 * np.array(zeta) * om * x[3:] + phi * float(cmd.angle(t))])
    x0 = np.concatenate([kw["eta0"], kw["eta_dot0"]])
    sc = np.array([1e-3, 1e-4, 1e-5, 1e-2, 1e-2, 1e-3])
    sol = solve_ivp(lambda t, z: rhs(t, z * sc) / sc, (0, 2.0), x0 / sc, method="DOP853", rtol=1e-12, atol=1e-14,
                    t_eval=tau)
    check(y[3:], sol.y * sc[:, None])


def test_chained_point_force_fig8_load_vs_integration():
    """0.1 sin(2πt) N for 0 < t < 1 s, then off (the paper's Fig. 8 load), chained from the exact
    state at 1 s, against one DOP853 integration."""
    phi = np.array([0.8, -0.3])
    first = PointForceResponse(FlapCommand.sine(0.1, 1.0), OMEGA, 0.07, phi)
    eta1, eta_dot1 = first.state_at(1.0)
    second = PointForceResponse(FlapCommand.hold(0.0), OMEGA, 0.07, phi, eta1, eta_dot1)

    def rhs(t, x):
        F = 0.1 * math.sin(2 * math.pi * t) if t < 1.0 else 0.0
        return np.concatenate([x[2:], -OMEGA ** 2 * x[:2] - 2 * 0.07 * OMEGA * x[2:] + phi * F])
    tt = np.linspace(0, 2.0, 401)
    sc = np.array([1e-3, 1e-3, 1e-2, 1e-2])
    sol = solve_ivp(lambda t, z: rhs(t, z * sc) / sc, (0, 2.0), np.zeros(4), method="DOP853", rtol=1e-12,
                    atol=1e-14, t_eval=tt, max_step=1e-3)
    y = np.hstack([first.evaluate(tt[tt < 1.0]), second.evaluate(tt[tt >= 1.0] - 1.0)])
    ref_eta = sol.y[:2] * sc[:2, None]
    assert np.abs(y[first.eta_rows] - ref_eta).max() / np.abs(ref_eta).max() < 1e-9
    assert np.all(y[:3] == 0)


@pytest.mark.parametrize("kwargs, field", [(dict(force=0.1), "force"), (dict(omega=[-1.0]), "omega"),
                                           (dict(phi=[math.nan]), "phi"), (dict(eta0=[1.0, 2.0]), "eta0")])
def test_bad_input(kwargs, field):
    args = dict(force=FlapCommand.hold(0.1), omega=[16.0], zeta=0.07, phi=[0.5])
    args.update(kwargs)
    with pytest.raises(InputError) as exc:
        PointForceResponse(**args)
    assert exc.value.field == field
