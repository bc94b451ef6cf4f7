"""The basis functions of the closed form (efw_ros.core.spectral) against mpmath at 40 digits: φ_k(z),
their divided differences φ_k[x, y] (x ≈ y, every branch), τ·exp[aτ, dτ]; and a plan's free
response and input response against scipy's expm of the same block-triangular system."""
import math

import mpmath as mp
import numpy as np
import pytest
import scipy.linalg

from efw_ros.core import spectral
from efw_ros.core.closed_form import ClosedForm, input_response
from efw_ros.core.phi_functions import exp_dd, exp_dd_one, phi_dd_table, phi_table
from efw_ros.core.spectral import Plan

mp.mp.dps = 40


def phi_ref(z, k):
    z = mp.mpc(z)
    if abs(z) < 8:
        return sum(z ** i / mp.factorial(i + k) for i in range(90))
    return (mp.exp(z) - sum(z ** i / mp.factorial(i) for i in range(k))) / z ** k


def phi_dd_ref(x, y, k):
    """The difference quotient at 80 digits (x ≠ y: the inputs differ by ≥ 1e-16 relative), or
    φ_k'(x) = φ_k(x) − kφ_{k+1}(x) at x = y."""
    with mp.workdps(80):
        x, y = mp.mpc(x), mp.mpc(y)
        if x == y:
            return phi_ref(x, k) - k * phi_ref(x, k + 1)
        return (phi_ref(x, k) - phi_ref(y, k)) / (x - y)


def left_half_plane(radii):
    return np.array([r * np.exp(1j * a) for r in radii for a in np.linspace(np.pi / 2, 3 * np.pi / 2, 9)])


def test_phi_table_vs_mpmath():
    """k ≤ 6 (the polynomial inputs) everywhere on the closed left half-plane; k ≤ 9 (the Taylor
    form of the divided differences) for |z| ≤ 3, where that form is used."""
    z = left_half_plane(np.concatenate([np.linspace(0.01, 12, 14), [2.99, 3.01, 40.0, 300.0, 5e3]]))
    got = phi_table(z, 9)
    worst = 0.0
    for i, zi in enumerate(z):
        for k in range(7 if abs(zi) > 3 else 10):
            ref = complex(phi_ref(zi, k))
            if ref != 0:
                worst = max(worst, abs(got[i, k] - ref) / abs(ref))
    assert worst < 5e-15, worst


@pytest.mark.parametrize("rel", [0.0, 1e-13, 1e-6, 2e-4, 3e-2])
def test_phi_dd_table_vs_mpmath(rel):
    """Every branch: the Taylor form (|h| ≤ 1e-4), the double series (|x| ≤ 3), the recurrence
    (worst: 7e-14 at x = ±9i, k = 2, where φ_2' is small against the recurrence's terms)."""
    rng = np.random.default_rng(int(rel * 1e15) % 1000)
    x = left_half_plane([0.05, 0.7, 2.9, 3.1, 9.0, 60.0])
    y = x * (1 + rel * np.exp(1j * rng.uniform(0, 2 * np.pi, x.size)))
    K = 6
    got = phi_dd_table(x, y, K)
    worst = 0.0
    for i in range(x.size):
        for k in range(K + 1):
            ref = complex(phi_dd_ref(x[i], y[i], k))
            worst = max(worst, abs(got[i, k] - ref) / abs(ref))
    assert worst < 1e-13, worst


def test_exp_dd_vs_mpmath():
    a = np.array([-6.0 + 0j, -3.0 + 5.2j, -0.01 + 16j, -6.0 + 0j])
    d = np.array([-6.0 + 0j, -3.0 * (1 + 1e-9) + 5.2j, -0.011 + 16.3j, -6.5 + 0j])
    t = np.array([1e-4, 0.01, 0.5, 3.0, 40.0])
    got = exp_dd(a, d, t)
    for j, tau in enumerate(t):
        one = exp_dd_one(list(zip(a.tolist(), d.tolist())), float(tau))
        for i in range(a.size):
            ref = complex(mp.mpf(tau) * phi_dd_ref(a[i] * tau, d[i] * tau, 0))
            assert abs(got[j, i] - ref) <= 1e-14 * abs(ref) + 1e-300
            assert abs(one[i] - ref) <= 1e-14 * abs(ref) + 1e-300


def _system(servo_zc, servo_wc, omega, zeta, gim):
    """The real 2 + 2n state matrix [γ, γ̇, η, η̇] written out independently of Plan.markov."""
    n = len(omega)
    A = np.zeros((2 + 2 * n, 2 + 2 * n))
    A[0, 1] = 1.0
    A[1, :2] = [-servo_wc ** 2, -2 * servo_zc * servo_wc]
    for r in range(n):
        A[2 + r, 2 + n + r] = 1.0
        A[2 + n + r, 2 + r] = -omega[r] ** 2
        A[2 + n + r, 2 + n + r] = -2 * zeta[r] * omega[r]
        A[2 + n + r, :2] = gim[r] * A[1, :2]
    return A


@pytest.mark.parametrize("zc, omega, zeta", [(0.5, [16.0, 90.0], [0.07, 0.0]), (1.0, [6.0, 40.0], [1.0, 0.02]),
                                             (0.07, [6.0, 30.0], [0.07, 0.3])])
def test_plan_free_and_input_response_vs_expm(zc, omega, zeta):
    """e^{Aτ}x0 and ∫e^{A(τ−s)}B u(s)ds (the augmented expm) against the plan's forms."""
    wc = 6.0
    omega, zeta, gim = np.array(omega), np.array(zeta), np.array([0.18, -0.04])
    n = 2
    G = np.array([[0.0, 1.0], [-wc * wc, -2 * zc * wc]])
    Cg = np.array([[1.0, 0.0], [0.0, 1.0], G[1]])
    plan = Plan(G, G[1].copy(), Cg, omega, zeta, gim)
    A = _system(zc, wc, omega, zeta, gim)
    C = np.zeros((3 + 2 * n, 2 + 2 * n))
    C[:2, :2] = np.eye(2)
    C[2] = A[1]
    C[3:, 2:] = np.eye(2 * n)
    x0 = np.array([0.1, -0.4, 1e-3, -2e-3, 0.02, 0.05])
    B = np.concatenate([[0.0, wc * wc], np.zeros(n), gim * wc * wc])
    u = np.array([0.0, 0.7, -2.0, 3.0])
    free_form = ClosedForm()
    free_form._set(plan, plan.residues(x0), plan.lam, x0, np.zeros(plan.rows), None)
    ir = input_response(plan, B)
    assert np.allclose(plan.markov(B, 6), np.array([C @ np.linalg.matrix_power(A, i) @ B for i in range(6)]).T,
                       rtol=1e-13, atol=0)
    for tau in (1e-4, 0.003, ir.t_taylor * 1.5, 0.4, 2.5):
        free = free_form.evaluate_one(tau)
        ref = C @ scipy.linalg.expm(A * tau) @ x0
        assert np.all(np.abs(free - ref) <= 1e-12 * np.abs(ref).max() + 1e-13 * np.abs(x0).max())
        assert np.allclose(free_form.evaluate([tau])[:, 0], free, rtol=1e-13, atol=1e-16)
        # augmented: [x; ξ] with ξ = [u, u', u'', u'''](s), ξ(0) = j! u_j
        Aa = np.zeros((6 + 4, 6 + 4))
        Aa[:6, :6] = A
        Aa[:6, 6] = B
        Aa[6:9, 7:10] = np.eye(3)
        xi0 = u * np.array([1.0, 1.0, 2.0, 6.0])
        ref_f = C @ (scipy.linalg.expm(Aa * tau) @ np.concatenate([np.zeros(6), xi0]))[:6]
        got = np.zeros((plan.rows, 1))
        ir.add(got, np.array([tau]), u)
        one = np.zeros(plan.rows)
        ir.add_one(one, tau, u)
        for row in range(plan.rows):
            scale = np.abs(ref_f[row]) + 1e-300
            assert abs(got[row, 0] - ref_f[row]) <= 1e-11 * scale + 1e-14 * np.abs(ref_f).max(), (tau, row)
            assert abs(one[row] - got[row, 0]) <= 1e-13 * scale + 1e-15 * np.abs(ref_f).max()


def test_near_poles_is_the_cluster_criterion():
    assert spectral.near_poles(np.array([16j]), 16j * (1 + 2.9e-2))[0]
    assert not spectral.near_poles(np.array([16j]), 16j * (1 + 3.1e-2))[0]
    assert spectral.near_poles(np.array([0.02]), 0.0)[0]                      # max(1, ·): absolute below 1
    assert math.isclose(spectral.CLUSTER_TOL, 3e-2)
