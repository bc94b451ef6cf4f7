"""The modes under a point force (the paper's Fig. 8 check, ``efw_ros.paper.verification``).

η_r'' + 2ζ_rω_rη_r' + ω_r²η_r = φ_r(node)·F(τ) (Eq. 9 with the generalised force of Eq. 10 for a
point force), F(τ) [N] any ``FlapCommand`` value (a sine, a constant, a polynomial), no servo. The
same spectral machinery as the flapping path (``spectral``): y = p_c + p_sine + F_q +
H(τ)(x0 − p(0)), with the static deflection φ_r c/ω_r² of the constant part, the sine's complex
amplitudes φ_r F̂/(ω_r² − Ω² + 2iζ_rω_rΩ), and the free modes H; a sine within ``CLUSTER_TOL`` of
a loaded mode's pole (resonance, ζ_r ≈ 0) uses the generator + modes plan instead (cluster blocks).
"""
from __future__ import annotations

import math

import numpy as np

from .closed_form import ClosedForm, input_response
from .errors import require_array
from .servo import FlapCommand, require_command
from .spectral import Plan, cached_plan, free_modes_plan, model_key, near_poles


class PointForceResponse(ClosedForm):
    """Exact modal response to the point force F(τ) = ``force`` [N] applied where the modes'
    shapes are ``phi`` (φ_r at the loaded node), from (η0, η̇0) at τ = 0.

    Rows γ, γ̇, γ̈ (zero: the wing does not flap), η_1..η_n, η̇_1..η̇_n, like ``SegmentResponse``,
    so the same output code (``eta_rows``, kinematics) applies. ``state_at(tau)`` → (η, η̇)."""

    def __init__(self, force: FlapCommand, omega, zeta, phi, eta0=None, eta_dot0=None):
        cmd = self.force = require_command("force", force)
        om = self.omega = require_array("omega", omega, None, positive=True)
        n = self.n_modes = om.shape[0]
        z = self.zeta = require_array("zeta", zeta, n, broadcast=True, nonnegative=True)
        phi = self.phi = require_array("phi", phi, n, broadcast=True)
        self.eta0 = np.zeros(n) if eta0 is None else require_array("eta0", eta0, n, broadcast=True)
        self.eta_dot0 = np.zeros(n) if eta_dot0 is None else require_array("eta_dot0", eta_dot0, n, broadcast=True)
        self.eta_rows, self.eta_dot_rows = slice(3, 3 + n), slice(3 + n, 3 + 2 * n)
        rows = 3 + 2 * n
        a = cmd.amplitude
        sine = a != 0.0 and cmd.frequency_hz != 0.0
        c = cmd.offset if (sine or a == 0.0) else cmd.offset + a * math.sin(cmd.phase)
        W = cmd.omega if sine else 0.0
        free = free_modes_plan(om, z)
        loaded = phi != 0.0
        self.resonant = sine and bool(np.any(near_poles(np.concatenate([free.mu_p[loaded], free.mu_m[loaded]]), 1j * W)))
        const = np.zeros(rows)
        const[3:3 + n] = phi * c / om ** 2                      # the static deflection under c
        if self.resonant:
            G = np.array([[0.0, W], [-W, 0.0]])                 # F − c = s, [s, k] = a [sin, cos](Ωτ + φ)
            plan = cached_plan(("force-sine", W) + model_key(om, z, phi),
                               lambda: Plan(G, np.array([1.0, 0.0]), np.zeros((3, 2)), om, z, phi))
            x = np.concatenate([[a * math.sin(cmd.phase), a * math.cos(cmd.phase)],
                                self.eta0 - const[3:3 + n], self.eta_dot0])
            RR, lam = plan.residues(x), plan.lam
        else:
            plan = free
            x = np.concatenate([self.eta0 - const[3:3 + n], self.eta_dot0])
            if sine:
                f_hat = -1j * a * complex(math.cos(cmd.phase), math.sin(cmd.phase))
                eta_hat = phi * f_hat / (om ** 2 - W * W + 2j * z * om * W)
                x[:n] -= eta_hat.real
                x[n:] -= (1j * W * eta_hat).real
                RR = plan.residues(x)
                M, nc = plan.M, plan.n_cols
                RR[3:3 + n, M], RR[3:3 + n, nc + M] = eta_hat.real, -eta_hat.imag
                v = 1j * W * eta_hat
                RR[3 + n:, M], RR[3 + n:, nc + M] = v.real, -v.imag
                lam = plan.lam.copy()
                lam[M] = 1j * W
            else:
                RR, lam = plan.residues(x), plan.lam
        y0 = np.zeros(rows)
        y0[3:3 + n], y0[3 + n:] = self.eta0, self.eta_dot0
        if cmd.coefficients:
            u = np.zeros(cmd.degree + 1)
            u[1:] = cmd.coefficients
            b_in = np.concatenate([np.zeros(n), phi])
            self._set(plan, RR, lam, x, const, y0, input_response(free, b_in), u)
        else:
            self._set(plan, RR, lam, x, const, y0)

    def state_at(self, tau: float):
        """(η, η̇) at τ [s]: the initial state of a force segment that starts there."""
        y = self.evaluate_one(float(tau))
        n = self.n_modes
        return y[3:3 + n].copy(), y[3 + n:].copy()
