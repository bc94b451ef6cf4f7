"""The paper's verification (Section 5.3, Fig. 8): the elastic displacement of point c under the
point force f(t) = 0.1 sin(2πt) N, 0 < t < 1 s, from the truncated modal closed form against a
direct transient of the full-order finite-element model.

- Full order: M ẅ + C ẇ + K w = f(t) e_c on every free DOF of ``fem.assemble`` (K, M), integrated
  with Newmark's average-acceleration rule (β = 1/4, γ = 1/2). The damping is the same modal
  damping as the closed form, on *all* modes of the full model: C = M Φ diag(2ζω) Φᵀ M (Φ from a
  dense eigensolution, ΦᵀMΦ = I), or C = 0 with ``zeta=0``.
- Closed form: Eq. 9 with the generalised force N_r = φ_r(c) f(t) (Eq. 10 for a point force) on
  the first ``n_modes`` modes from rest (``point_force.PointForceResponse``),
  summed as w_c = Σ φ_r(c) η_r (Eq. 2).

Point c is the node of largest first-mode displacement (the trailing-edge tip of the paper's wing),
the most displaced point of the flapping scenario.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..core.errors import InputError, require_finite
from ..core.fem import assemble, solve_modes
from ..core.point_force import PointForceResponse
from ..core.servo import FlapCommand
from ..plotting import pyplot, save_figure

FORCE_AMPLITUDE = 0.1      # N  (Section 5.3)
FORCE_FREQUENCY_HZ = 1.0   # f(t) = 0.1 sin(2πt)
DURATION = 1.0             # s


@dataclass(frozen=True)
class PointForceCheck:
    """Result of ``point_force_check``: w at node ``node`` [m] at times ``t`` [s]."""

    t: np.ndarray
    w_closed_form: np.ndarray
    w_full_order: np.ndarray
    node: int
    node_xy: tuple
    n_modes: int
    zeta: float
    dt: float
    n_dof: int

    @property
    def peak(self) -> float:
        return float(np.max(np.abs(self.w_full_order)))

    @property
    def max_difference(self) -> float:
        return float(np.max(np.abs(self.w_closed_form - self.w_full_order)))

    @property
    def relative_difference(self) -> float:
        """Largest |closed form − full order| over the peak of the full-order response."""
        return self.max_difference / self.peak


def newmark_point_force(k, m, c, dof: int, force, t_end: float, dt: float) -> np.ndarray:
    """Displacement of ``dof`` of M ü + C u̇ + K u = force(t) e_dof from rest, Newmark average
    acceleration (unconditionally stable, second order), at t = 0, dt, …, t_end. ``k``, ``m``
    sparse or dense; ``c`` dense or None."""
    n_steps = int(round(t_end / dt))
    a0, a1 = 4.0 / dt**2, 2.0 / dt
    if c is None:   # sparse throughout
        kd, md = sp.csc_matrix(k), sp.csc_matrix(m)
        solve = spla.splu((kd + a0 * md).tocsc()).solve
    else:
        kd = k.toarray() if hasattr(k, "toarray") else np.asarray(k)
        md = m.toarray() if hasattr(m, "toarray") else np.asarray(m)
        lu = scipy.linalg.lu_factor(kd + a0 * md + a1 * c, check_finite=False)

        def solve(rhs):
            return scipy.linalg.lu_solve(lu, rhs, check_finite=False)
    n = kd.shape[0]
    u = np.zeros(n)
    v = np.zeros(n)
    a = np.zeros(n)   # f(0) = 0 and the wing is at rest: ü(0) = 0
    out = np.zeros(n_steps + 1)
    for i in range(1, n_steps + 1):
        rhs = md @ (a0 * u + 2.0 * a1 * v + a)
        if c is not None:
            rhs += c @ (a1 * u + v)
        rhs[dof] += force(i * dt)
        u_new = solve(rhs)
        v_new = a1 * (u_new - u) - v
        a = a0 * (u_new - u) - 2.0 * a1 * v - a
        u, v = u_new, v_new
        out[i] = u[dof]
    return out


def point_force_check(cfg, n_modes: int = 10, zeta: float = 0.07, dt: float = 1e-3,
                      node: int | None = None) -> PointForceCheck:
    """Fig. 8: w at point c under f(t) = 0.1 sin(2πt) N for 0 ≤ t ≤ 1 s, closed form on
    ``n_modes`` modes against the full-order Newmark transient (module docstring)."""
    zeta = require_finite("zeta", zeta, nonnegative=True)
    if zeta >= 1.0:
        raise InputError("zeta", f"must be < 1, got {zeta}")
    dt = require_finite("dt", dt, positive=True)
    fe = assemble(cfg)
    model = solve_modes(cfg, n_modes=n_modes, fe=fe)
    if node is None:
        node = int(np.argmax(np.abs(model.shapes[0])))
    if not 0 <= node < model.n_nodes:
        raise InputError("node", f"must be in [0, {model.n_nodes - 1}], got {node}")
    dof = int(fe.w_rows()[node])
    if dof < 0:
        raise InputError("node", f"node {node} has w fixed by the support")
    omega_f = 2.0 * math.pi * FORCE_FREQUENCY_HZ

    def force(t):
        return FORCE_AMPLITUDE * math.sin(omega_f * t)

    c = None
    if zeta > 0:
        lam, phi = scipy.linalg.eigh(fe.K.toarray(), fe.M.toarray(), check_finite=False)
        mphi = fe.M @ phi
        c = (mphi * (2.0 * zeta * np.sqrt(np.maximum(lam, 0.0)))) @ mphi.T
    w_full = newmark_point_force(fe.K, fe.M, c, dof, force, DURATION, dt)
    t = np.arange(w_full.shape[0]) * dt
    resp = PointForceResponse(FlapCommand.sine(FORCE_AMPLITUDE, FORCE_FREQUENCY_HZ), model.omega,
                              np.full(model.n_modes, zeta), model.shapes[:, node])
    w_cf = model.shapes[:, node] @ resp.evaluate(t)[resp.eta_rows]
    return PointForceCheck(t=t, w_closed_form=w_cf, w_full_order=w_full, node=node,
                           node_xy=tuple(float(v) for v in model.nodes[node]), n_modes=model.n_modes,
                           zeta=zeta, dt=dt, n_dof=fe.n_free)


def plot_point_force_check(check: PointForceCheck, path):
    """Fig. 8: closed form against the full-order transient at point c; returns the PNG path."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=100)
    ax.plot(check.t, 1e3 * check.w_full_order, "k-", lw=2.0, label=f"full-order FE transient ({check.n_dof} DOF)")
    ax.plot(check.t, 1e3 * check.w_closed_form, "r--", lw=1.4, label=f"closed form, {check.n_modes} modes")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("w at point c [mm]")
    x, y = check.node_xy
    ax.set_title(f"f(t) = 0.1 sin(2πt) N at c = node {check.node} (x={x:.3f}, y={y:.3f} m); "
                 f"max diff {100 * check.relative_difference:.2f} % of peak", fontsize=8)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)
