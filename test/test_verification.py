"""Fig. 8: the modal closed form against a direct full-order transient of the FE model."""
import math

import numpy as np
import scipy.sparse as sp
from scipy.integrate import solve_ivp

from efw_ros.core.wing_config import load_wing_config
from efw_ros.paper.verification import newmark_point_force, point_force_check


def test_newmark_matches_numerical_integration_on_a_small_damped_system():
    k = np.array([[400.0, -150.0, 0.0], [-150.0, 300.0, -100.0], [0.0, -100.0, 100.0]])
    m = np.diag([1.0, 0.5, 0.2])
    c = 0.01 * k + 0.3 * m

    def force(t):
        return 0.1 * math.sin(2 * math.pi * t)

    dt = 1e-3
    w = newmark_point_force(sp.csr_matrix(k), sp.csr_matrix(m), c, 2, force, 1.0, dt)
    minv = np.linalg.inv(m)

    def rhs(t, y):
        u, v = y[:3], y[3:]
        f = np.array([0.0, 0.0, force(t)])
        return np.concatenate([v, minv @ (f - c @ v - k @ u)])

    t = np.arange(w.shape[0]) * dt
    sol = solve_ivp(rhs, (0.0, 1.0), np.zeros(6), t_eval=t, rtol=1e-11, atol=1e-14, method="DOP853")
    assert np.max(np.abs(w - sol.y[2])) < 1e-3 * np.max(np.abs(sol.y[2]))
    # and the sparse (undamped) path
    w0 = newmark_point_force(sp.csr_matrix(k), sp.csr_matrix(m), None, 2, force, 1.0, dt)
    sol0 = solve_ivp(lambda s, y: np.concatenate([y[3:], minv @ (np.array([0, 0, force(s)]) - k @ y[:3])]),
                     (0.0, 1.0), np.zeros(6), t_eval=t, rtol=1e-11, atol=1e-14, method="DOP853")
    assert np.max(np.abs(w0 - sol0.y[2])) < 1e-3 * np.max(np.abs(sol0.y[2]))


def test_fig8_ten_mode_closed_form_matches_full_order_transient(config_dir):
    """The paper's check: 0.1 sin(2πt) N at point c, ζ = 0.07 on every mode; measured 0.41 % of
    the 6.34 mm peak (4 s: a dense eigensolution of the 1659-DOF model)."""
    check = point_force_check(load_wing_config(config_dir / "rrs_wing.yaml"), n_modes=10, zeta=0.07, dt=1e-3)
    assert check.node == 415 and check.node_xy == (0.3, 0.5)   # trailing-edge tip
    assert check.n_dof == 1659
    assert 5e-3 < check.peak < 8e-3
    assert check.relative_difference <= 0.02


def test_fig8_check_separates_too_few_modes(config_dir):
    """Undamped variant (sparse, fast): 10 modes agree within 2 % (0.40 %), one mode does not
    (5.2 %): the comparison is able to fail."""
    cfg = load_wing_config(config_dir / "rrs_wing.yaml")
    assert point_force_check(cfg, n_modes=10, zeta=0.0).relative_difference <= 0.02
    assert point_force_check(cfg, n_modes=1, zeta=0.0).relative_difference > 0.04
