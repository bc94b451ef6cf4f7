"""The hinge loads of the modal model (``efw_ros.hinge``) against the full-order finite-element
model under the same prescribed flapping rotation γ(t) (docs/dynamics.md §12).

Full order, independent of the modal closed form at every step:

- the servo: γ(t) of the scenario's commands by ``solve_ivp`` DOP853 (rtol 1e-12), segment by
  segment from rest, γ̈ = ω_c²(γ_in − γ) − 2ζ_cω_cγ̇ (Eq. 17); not ``response.py``;
- the wing: every free DOF of ``fem.assemble`` (K, M) in coordinates relative to the rotating
  hinge, M ẅ + C ẇ + K w = (M_full r)_free γ̈ (r the rigid rotation on all DOF, the clamped DOF
  included), from rest, Newmark average acceleration (β = 1/4, γ = 1/2) on t = i·dt. At a command
  change the load jumps (γ̈ jumps by ω_c²Δγ_in): the step lands there with the left limit and the
  acceleration restarts from the right limit, a = M⁻¹(f₊ − C ẇ − K w), so the rule stays second
  order;
- the loads: the momentum rates from the FE mass matrix and the displacements, velocities and
  accelerations of all DOF (zero on the fixed DOF), to first order in w as in ``efw_ros.hinge``
  (body axes; e, r, s of ``fem.rigid_fields``): the body-z acceleration a = ẅ − r γ̈ − γ̇² w gives
  F_Z = eᵀM_full a, M_X = M_h = −rᵀM_full (ẅ − r γ̈), M_Y = −sᵀM_full a; in plane
  F_Y = S_y γ̇² − γ̈ eᵀM_full w − 2γ̇ eᵀM_full ẇ, M_Z = −P_xy γ̇² − γ̈ sᵀM_full w − 2γ̇ sᵀM_full ẇ.
  No modal truncation, no closed form.

Damping (the modal side then uses the ζ_r it gives each mode):

- ``"rayleigh"``: C = αM + βK with ζ = ``zeta`` at the first and the last kept mode
  (ζ_r = α/2ω_r + βω_r/2 in between, smaller), sparse: fast on the paper's mesh;
- ``"modal"``: C = M Φ diag(2ζω) Φᵀ M over the complete dense eigenbasis (every mode ζ): the
  model's damping exactly, dense (a coarse mesh in the tests, the paper's in bench/hinge_check.py);
- ``"none"``: C = 0, ζ_r = 0.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
import scipy.linalg
import scipy.sparse.linalg as spla
from scipy.integrate import solve_ivp

from .errors import InputError, require_finite
from .fem import assemble, rigid_fields, solve_modes
from .hinge import HingeLoads
from .resources import installed_config
from .scenario import load_scenario, seconds_to_ns
from .timeline import Timeline

DAMPING = ("rayleigh", "modal", "none")
ROWS = ("force_y", "force_z", "torque_x", "torque_y", "torque_z")   # body axes (F_X ≡ 0)


@dataclass(frozen=True)
class HingeCheck:
    """Result of ``full_order_hinge_check``: the body-axis components ``ROWS`` (F_Y, F_Z [N];
    M_X = M_h, M_Y, M_Z [N·m]) at the times ``t`` [s], full order and modal (``n_modes`` modes,
    damping ``zeta``)."""

    t: np.ndarray
    gamma_ddot: np.ndarray        # the full-order side's (DOP853) servo acceleration
    full_order: np.ndarray        # (5, n_t), rows ROWS
    modal: np.ndarray             # (5, n_t)
    rigid_moment: np.ndarray      # I_xx γ̈ (the modal model's I_xx)
    damping: str
    zeta: np.ndarray              # ζ_r of the modal side
    n_modes: int
    n_dof: int
    dt: float

    @property
    def peak(self) -> np.ndarray:
        """Peak |value| of each full-order row."""
        return np.max(np.abs(self.full_order), axis=1)

    @property
    def relative_difference(self) -> np.ndarray:
        """Largest |modal − full order| over the full-order peak, per row (``ROWS``)."""
        return np.max(np.abs(self.modal - self.full_order), axis=1) / self.peak


def servo_response(scenario, t: np.ndarray, rtol: float = 1e-12) -> np.ndarray:
    """Rows γ, γ̇, γ̈ (right limit), γ̈ (left limit at a command change) of the scenario's servo at
    the times ``t`` [s], by DOP853 segment by segment from rest at ``initial_angle`` (Eq. 17)."""
    wc, zc = scenario.servo.omega_c, scenario.servo.zeta_c
    cmds = [(t0_ns * 1e-9, cmd) for t0_ns, cmd in scenario.pieces()]   # trajectories as their pieces
    t = np.asarray(t, dtype=float)
    t_ns = np.round(t * 1e9).astype(np.int64)
    starts_ns = [seconds_to_ns("t", c[0]) for c in cmds]
    out = np.zeros((4, t.shape[0]))
    left = []
    x = np.array([scenario.initial_angle, 0.0])
    for k, (t0, cmd) in enumerate(cmds):
        last = k + 1 == len(cmds)
        t1 = max(float(t[-1]), t0) if last else cmds[k + 1][0]
        sel = (t_ns >= starts_ns[k]) & (True if last else t_ns < starts_ns[k + 1])

        def rhs(tt, z, cmd=cmd, t0=t0):
            return [z[1], wc * wc * (float(cmd.angle(tt - t0)) - z[0]) - 2.0 * zc * wc * z[1]]

        if t1 > t0:
            sol = solve_ivp(rhs, (t0, t1), x, method="DOP853", rtol=rtol, atol=1e-14, dense_output=True)
            z, x_end = sol.sol(t[sel]), sol.y[:, -1]
        else:
            z, x_end = np.repeat(x[:, None], int(sel.sum()), axis=1), x
        acc = wc * wc * (cmd.angle(t[sel] - t0) - z[0]) - 2.0 * zc * wc * z[1]
        out[0, sel], out[1, sel], out[2, sel], out[3, sel] = z[0], z[1], acc, acc
        if not last:                         # the left limit at the next start: this command there
            left.append((t_ns == starts_ns[k + 1],
                         wc * wc * (float(cmd.angle(t1 - t0)) - x_end[0]) - 2.0 * zc * wc * x_end[1]))
        x = x_end
    for where, value in left:
        out[3, where] = value
    return out


def full_order_hinge_check(cfg, scenario=None, n_modes: int = 10, damping: str = "rayleigh",
                           zeta: Optional[float] = None, dt: float = 1e-3,
                           t_end: Optional[float] = None) -> HingeCheck:
    """The hinge loads over ``scenario`` (default: the installed paper scenario, to its t_end or
    10 s), modal (``n_modes`` modes, closed form, ``efw_ros.hinge``) against the full-order FE
    transient (module docstring). ``zeta``: the damping ratio (default: the scenario's
    modal_damping, else the config's first mode's). Command times must lie on the dt grid."""
    if damping not in DAMPING:
        raise InputError("damping", f"expected one of {DAMPING}, got {damping!r}")
    dt = require_finite("dt", dt, positive=True)
    if scenario is None:
        scenario = load_scenario(installed_config("scenario_paper.yaml"))
    t_end = require_finite("t_end", t_end if t_end is not None else (scenario.t_end or 10.0), positive=True)
    n_steps = int(round(t_end / dt))
    switch = []
    for tc_ns, _ in scenario.pieces():      # every segment start (a trajectory's pieces too)
        tc = tc_ns * 1e-9
        k = tc / dt
        if abs(k - round(k)) > 1e-9 * max(1.0, k):
            raise InputError("dt", f"a command (or trajectory piece) at {tc} s is not on the {dt} s grid")
        if 0 < round(k) <= n_steps:
            switch.append(int(round(k)))
    if zeta is None:
        zeta = scenario.modal_damping if scenario.modal_damping is not None else cfg.modes.damping_per_mode(1)[0]
    zeta = require_finite("zeta", zeta, nonnegative=True)
    if zeta >= 1.0:
        raise InputError("zeta", f"must be < 1, got {zeta}")

    fe = assemble(cfg)
    model = solve_modes(cfg, n_modes=n_modes, fe=fe)
    K, M = fe.K.tocsc(), fe.M.tocsc()
    e, r, s = rigid_fields(fe.nodes)
    me, mr, ms = fe.M_full @ e, fe.M_full @ r, fe.M_full @ s
    b = mr[fe.free]                         # (M_full r)_free: the load per unit γ̈
    inertia, s_y, p_xy = float(r @ mr), float(e @ mr), float(-(s @ mr))
    C = None
    if damping == "rayleigh":
        w1, wn = model.omega[0], model.omega[-1]
        alpha, beta = 2.0 * zeta * w1 * wn / (w1 + wn), 2.0 * zeta / (w1 + wn)
        C = (alpha * M + beta * K).tocsc()
        zeta_r = alpha / (2.0 * model.omega) + beta * model.omega / 2.0
    elif damping == "modal":
        lam, phi = scipy.linalg.eigh(fe.K.toarray(), fe.M.toarray(), check_finite=False)
        mphi = fe.M @ phi
        C = (mphi * (2.0 * zeta * np.sqrt(np.maximum(lam, 0.0)))) @ mphi.T
        zeta_r = np.full(model.n_modes, zeta)
    else:
        zeta_r = np.zeros(model.n_modes)

    t = np.arange(n_steps + 1) * dt
    servo = servo_response(scenario, t)
    gdd, gdd_left = servo[2], servo[3]

    # Newmark average acceleration, relative coordinates, from rest
    a0, a1 = 4.0 / dt ** 2, 2.0 / dt
    if isinstance(C, np.ndarray):
        lu = scipy.linalg.lu_factor(K.toarray() + a0 * M.toarray() + a1 * C, check_finite=False)

        def solve(rhs):
            return scipy.linalg.lu_solve(lu, rhs, check_finite=False)
    else:
        solve = spla.splu((K + a0 * M + (a1 * C if C is not None else 0.0)).tocsc()).solve
    mass_solve = spla.splu(M).solve
    me_f, ms_f = me[fe.free], ms[fe.free]
    u, v = np.zeros(b.shape[0]), np.zeros(b.shape[0])
    a = mass_solve(b * gdd[0])
    proj = np.zeros((3, 3, n_steps + 1))     # [(M e)ᵀ, (M r)ᵀ, (M s)ᵀ] × [w, ẇ, ẅ]
    basis = np.vstack([me_f, b, ms_f])
    proj[:, 2, 0] = basis @ a
    jumps = set(switch)
    for i in range(1, n_steps + 1):
        rhs = M @ (a0 * u + 2.0 * a1 * v + a) + b * (gdd_left[i] if i in jumps else gdd[i])
        if C is not None:
            rhs += C @ (a1 * u + v)
        un = solve(rhs)
        vn = a1 * (un - u) - v
        a = a0 * (un - u) - 2.0 * a1 * v - a
        u, v = un, vn
        if i in jumps:                       # restart the acceleration from the right limit
            a = mass_solve(b * gdd[i] - K @ u - (C @ v if C is not None else 0.0))
        proj[:, 0, i], proj[:, 1, i], proj[:, 2, i] = basis @ u, basis @ v, basis @ a
    # momentum rates, body axes: a_abs = ẅ − r γ̈ on all DOF (ẅ = 0 on the fixed DOF)
    gd = servo[1]
    (ew, ev, ea), (_, _, ra), (sw, sv, sa) = proj
    full = np.vstack([s_y * gd ** 2 - gdd * ew - 2.0 * gd * ev,     # F_Y
                      ea - s_y * gdd - gd ** 2 * ew,                 # F_Z = eᵀM a
                      inertia * gdd - ra,                            # M_X = −rᵀM (ẅ − rγ̈)
                      -sa - p_xy * gdd + gd ** 2 * sw,               # M_Y = −sᵀM a  (sᵀMr = −P_xy)
                      -p_xy * gd ** 2 - gdd * sw - 2.0 * gd * sv])   # M_Z

    # the modal side: closed form, n modes with ζ_r
    mdl = model.with_damping(zeta_r)
    tl = Timeline.from_model(mdl, scenario.servo, gamma0=scenario.initial_angle)
    for tc, cmd in scenario.commands:
        tl.command(int(round(tc * 1e9)), cmd)
    t_ns = np.round(t * 1e9).astype(np.int64)
    y, _ = tl.evaluate(t_ns)
    loads = HingeLoads.from_model(mdl)
    nm = mdl.n_modes
    body = loads.wrench_body(y[1], y[2], y[3:3 + nm], y[3 + nm:3 + 2 * nm])
    return HingeCheck(t=t, gamma_ddot=gdd, full_order=full, modal=body[1:],
                      rigid_moment=loads.rigid_moment(y[2]), damping=damping, zeta=zeta_r,
                      n_modes=nm, n_dof=fe.n_free, dt=dt)
