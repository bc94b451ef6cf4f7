"""Exact closed-form response of the servo and the wing modes over one command segment.

Within a segment (τ = time since it started) the servo (Eq. 17) follows the command
γ_in(τ) = c + q(τ) + a·sin(Ωτ + φ) (``servo.FlapCommand``: offset c, a polynomial q without
constant term, a sine), and every mode obeys Eq. 9 with the inertial load of Eq. 15,
η_r'' + 2ζ_rω_rη_r' + ω_r²η_r = Γ_r γ̈. By linearity the state is

    y(τ) = p_c + p_sine(τ) + F_q(τ) + H(τ)·(x0 − p_c − p_sine(0)),

- p_c: the exact equilibrium under c (γ = c, η = 0);
- p_sine: the sine's steady (particular) solution, complex amplitudes through the servo's
  transfer function G(iΩ) (Eq. 17) and each mode's 1/(ω_r² − Ω² + 2iζ_rω_rΩ) (vectorised);
- F_q: the exact response from rest to q (``closed_form.InputResponse``: φ-functions, no
  cancellation however short the piece);
- H(τ): the free response of servo + modes (``spectral.Plan``), which depends only on the servo
  and the modes: built once and cached, so a command at a new frequency costs no new plan.

Near resonance (iΩ within ``CLUSTER_TOL``·max(1, |λ|, Ω) of a servo pole or of a forced mode's
pole: ζ ≈ 0 with Ω ≈ ω) the split would cancel catastrophically; such a segment uses the
generator + servo + modes system instead (cluster blocks exact at coincidence; cached per
frequency). docs/dynamics.md has the derivations, the criterion and the measured accuracy.

Output rows: γ, γ̇, γ̈, η_1..η_n, η̇_1..η̇_n (``ROW_*`` and ``eta_rows``/``eta_dot_rows``).
"""
from __future__ import annotations

import math

import numpy as np

from .closed_form import ClosedForm, input_response
from .errors import InputError, require_array, require_finite
from .servo import FlapCommand, Servo, require_command, require_servo
from .spectral import CLUSTER_TOL, ROW_GAMMA, ROW_GAMMA_DDOT, ROW_GAMMA_DOT, Plan, cached_plan, model_key, near_poles

__all__ = ["ROW_GAMMA", "ROW_GAMMA_DOT", "ROW_GAMMA_DDOT", "CLUSTER_TOL", "WingModes", "SegmentResponse"]

class _ServoPlan:
    """The free servo + modes plan with what every segment on it needs: the polynomial input's
    vector B (γ_in enters as ω_c²γ_in in γ̈, hence Γ_rω_c²γ_in in each η̈_r) and the poles a sine
    can resonate with (the servo's and every forced mode's)."""

    __slots__ = ("plan", "servo", "wc2", "input", "resonant_poles")

    def __init__(self, servo: Servo, modes: "WingModes"):
        zc, wc = servo.zeta_c, servo.omega_c
        G = np.array([[0.0, 1.0], [-wc * wc, -2.0 * zc * wc]])
        Cg = np.array([[1.0, 0.0], [0.0, 1.0], G[1]])
        self.plan = Plan(G, G[1].copy(), Cg, modes.omega, modes.zeta, modes.gim)
        self.servo = servo
        self.wc2 = wc * wc
        n = modes.n_modes
        b_in = np.zeros(2 + 2 * n)
        b_in[1] = wc * wc
        b_in[2 + n:] = modes.gim * (wc * wc)
        self.input = input_response(self.plan, b_in)
        p = self.plan
        lam = np.concatenate([p.driver_poles, p.mu_p[p.forced], p.mu_m[p.forced]])
        # a pole can be near some iΩ (Ω ≥ 0) only if |Re λ| ≤ tol·max(1, |λ|, Ω) with
        # Ω ≤ (|Im λ| + tol·max(1, |λ|))/(1 − tol): keep those (usually none: ζ > tol·(1 + tol))
        reach = CLUSTER_TOL * np.maximum(1.0, np.abs(lam))
        w_max = (np.abs(lam.imag) + reach) / (1.0 - CLUSTER_TOL)
        self.resonant_poles = lam[np.abs(lam.real) <= CLUSTER_TOL * np.maximum(reach / CLUSTER_TOL, w_max)]

    def resonates(self, W: float) -> bool:
        """True if iΩ lies within the cluster tolerance of a servo pole or a forced mode pole
        (``spectral.near_poles``, the cluster criterion)."""
        return bool(self.resonant_poles.size) and bool(np.any(near_poles(self.resonant_poles, 1j * W)))


def _sine_plan(servo: Servo, W: float, modes: "WingModes") -> Plan:
    """Generator [s, k] (s = a sin(Ωτ+φ), k = a cos(Ωτ+φ)) + servo [γ − c, γ̇] + modes: the exact
    path near resonance (cluster blocks where iΩ meets a servo or mode pole)."""
    zc, wc = servo.zeta_c, servo.omega_c
    G = np.zeros((4, 4))
    G[0, 1], G[1, 0] = W, -W
    G[2, 3] = 1.0
    G[3] = [wc * wc, 0.0, -wc * wc, -2.0 * zc * wc]        # γ̈ = ω_c²(γ_in − γ) − 2ζ_cω_cγ̇ (Eq. 17)
    Cg = np.zeros((3, 4))
    Cg[ROW_GAMMA, 2] = Cg[ROW_GAMMA_DOT, 3] = 1.0
    Cg[ROW_GAMMA_DDOT] = G[3]
    return Plan(G, G[3].copy(), Cg, modes.omega, modes.zeta, modes.gim)


class WingModes:
    """The wing's modes as the closed form needs them: ω_r [rad/s] (> 0), ζ_r (≥ 0, a scalar
    applies to every mode), Γ_r [kg·m] (Eq. 16), validated once. ``segment(...)`` is the
    construction path of every ``SegmentResponse`` (``Timeline`` chains through it)."""

    def __init__(self, omega, zeta, gim):
        self.omega = require_array("omega", omega, None, positive=True)
        n = self.omega.shape[0]
        self.zeta = require_array("zeta", zeta, n, broadcast=True, nonnegative=True)
        if gim is None:
            raise InputError("gim", "needed (one Γ_r per mode)")
        self.gim = require_array("gim", gim, n, broadcast=True)
        self.n_modes = n
        self.key = model_key(self.omega, self.zeta, self.gim)
        self._om2 = self.omega * self.omega
        self._tzw = 2.0 * self.zeta * self.omega
        self._zeros = np.zeros(n)

    @classmethod
    def from_model(cls, model) -> "WingModes":
        """The modes of a ``ModalModel`` (its omega, zeta, gim)."""
        return cls(model.omega, model.zeta, model.gim)

    def servo_plan(self, servo: Servo) -> _ServoPlan:
        """The cached free servo + modes plan of ``servo``."""
        return cached_plan(("servo", servo.zeta_c, servo.omega_c) + self.key, lambda: _ServoPlan(servo, self))

    def _state(self, field: str, value) -> np.ndarray:
        if value is None:
            return self._zeros
        if (type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (self.n_modes,)
                and math.isfinite(value.sum())):
            return value
        return require_array(field, value, self.n_modes, broadcast=True)

    def segment(self, servo: Servo, command: FlapCommand, gamma0: float = 0.0, gamma_dot0: float = 0.0,
                eta0=None, eta_dot0=None) -> "SegmentResponse":
        """The exact response to ``command`` from the initial state (γ0, γ̇0, η0, η̇0) at τ = 0
        (η0, η̇0 default to rest). Bad input raises InputError naming the argument, finite values
        whose response is not (a sine at 1e300 Hz, ω_c = 1e300, a hold at 1e308) included."""
        self_ = SegmentResponse.__new__(SegmentResponse)
        args = (self, require_servo("servo", servo), require_command("command", command),
                require_finite("gamma0", gamma0), require_finite("gamma_dot0", gamma_dot0),
                self._state("eta0", eta0), self._state("eta_dot0", eta_dot0))
        try:
            with np.errstate(all="ignore"):
                self_._build(*args)
                finite = self_.finite
        except InputError:
            raise
        except (ValueError, ArithmeticError) as exc:   # the plan's eigen-decomposition of overflowed values
            raise InputError("command", f"{command} with {servo} has no finite response ({exc})") from None
        if not finite:
            raise InputError("command", f"{command} with {servo} from γ0={gamma0}, γ̇0={gamma_dot0} has no finite "
                                        "response (values out of range)")
        return self_


class SegmentResponse(ClosedForm):
    """Exact response over one segment with command ``command`` from the initial state
    (γ0, γ̇0, η0, η̇0) at τ = 0: Eq. 17 for γ, Eq. 9/15 η_r'' + 2ζ_rω_rη_r' + ω_r²η_r = Γ_r γ̈.

    ``SegmentResponse(servo, command, gamma0, gamma_dot0, omega, zeta, gim, eta0, eta_dot0)`` is
    ``WingModes(omega, zeta, gim).segment(servo, command, gamma0, gamma_dot0, eta0, eta_dot0)``.
    ``evaluate(tau)``, ``evaluate_one(tau)`` (``closed_form.ClosedForm``), ``state_at(tau)``;
    ``resonant``: the segment uses the near-resonance (generator + servo + modes) plan."""

    def __init__(self, servo: Servo, command: FlapCommand, gamma0: float = 0.0, gamma_dot0: float = 0.0,
                 omega=(), zeta=0.0, gim=None, eta0=None, eta_dot0=None):
        modes = WingModes(omega, zeta, gim)
        self._build(modes, require_servo("servo", servo), require_command("command", command),
                    require_finite("gamma0", gamma0), require_finite("gamma_dot0", gamma_dot0),
                    modes._state("eta0", eta0), modes._state("eta_dot0", eta_dot0))

    def _build(self, modes: WingModes, servo: Servo, cmd: FlapCommand, gamma0: float, gamma_dot0: float,
               eta0: np.ndarray, eta_dot0: np.ndarray) -> None:
        """Residues of this segment on the cached plans (validated values only)."""
        n = modes.n_modes
        self.modes, self.servo, self.command = modes, servo, cmd
        self.omega, self.zeta, self.gim = modes.omega, modes.zeta, modes.gim
        self.gamma0, self.gamma_dot0, self.eta0, self.eta_dot0 = gamma0, gamma_dot0, eta0, eta_dot0
        self.n_modes = n
        rows = 3 + 2 * n
        self.eta_rows = slice(3, 3 + n)
        self.eta_dot_rows = slice(3 + n, 3 + 2 * n)
        sp = modes.servo_plan(servo)
        wc2 = sp.wc2
        a = cmd.amplitude
        sine = a != 0.0 and cmd.frequency_hz != 0.0
        c = cmd.offset if (sine or a == 0.0) else cmd.offset + a * math.sin(cmd.phase)
        W = cmd.omega if sine else 0.0
        self.resonant = sine and sp.resonates(W)
        if self.resonant:
            plan = cached_plan(("sine", servo.zeta_c, servo.omega_c, W) + modes.key,
                               lambda: _sine_plan(servo, W, modes))
            x = np.empty(4 + 2 * n)
            x[0], x[1] = a * math.sin(cmd.phase), a * math.cos(cmd.phase)
            x[2], x[3] = gamma0 - c, gamma_dot0
            x[4:4 + n], x[4 + n:] = eta0, eta_dot0
            RR, lam = plan.residues(x), plan.lam
        else:
            plan = sp.plan
            x = np.empty(2 + 2 * n)
            x[0], x[1] = gamma0 - c, gamma_dot0
            x[2:2 + n], x[2 + n:] = eta0, eta_dot0
            if sine:
                # a sin(Ωτ+φ) = Re(â e^{iΩτ}), â = −i a e^{iφ}; γ̂ = G(iΩ) â (Eq. 17), γ̈̂ = −Ω²γ̂;
                # η̂_r = Γ_r γ̈̂ / (ω_r² − Ω² + 2iζ_rω_rΩ) (Eq. 9/15); the free part starts from x0 − p(0)
                g = complex(-1j * a * complex(math.cos(cmd.phase), math.sin(cmd.phase)) * wc2
                            / complex(wc2 - W * W, 2.0 * servo.zeta_c * servo.omega_c * W))
                gdd = -W * W * g
                # (a mode with Γ_r = 0 is not forced: η̂_r = 0, also where its undamped pole is iΩ)
                eta_hat = np.divide(gdd * modes.gim, modes._om2 - W * W + (1j * W) * modes._tzw,
                                    out=np.zeros(n, dtype=complex), where=modes.gim != 0.0)
                P = np.concatenate(((g, 1j * W * g, gdd), eta_hat, (1j * W) * eta_hat))
                x[0] -= g.real
                x[1] -= (1j * W * g).real
                x[2:] -= P[3:].real
                RR = plan.residues(x)
                M = plan.M
                RR[:, M] = P.real
                RR[:, plan.n_cols + M] = -P.imag
                lam = plan.lam.copy()
                lam[M] = 1j * W
            else:
                RR, lam = plan.residues(x), plan.lam
        const = np.zeros(rows)
        const[ROW_GAMMA] = c
        y0 = np.empty(rows)
        y0[ROW_GAMMA], y0[ROW_GAMMA_DOT] = gamma0, gamma_dot0
        y0[ROW_GAMMA_DDOT] = (wc2 * (cmd.offset + cmd.amplitude * math.sin(cmd.phase) - gamma0)       # γ_in(0)
                              - 2.0 * servo.zeta_c * servo.omega_c * gamma_dot0)
        y0[3:3 + n], y0[3 + n:] = eta0, eta_dot0
        if cmd.coefficients:
            # q(τ) = Σ_{j≥1} c_j τ^j: the exact response from rest, and ω_c² q(τ) directly in γ̈
            u = np.zeros(cmd.degree + 1)
            u[1:] = cmd.coefficients
            self._set(plan, RR, lam, x, const, y0, sp.input, u, [ROW_GAMMA_DDOT], (wc2 * u)[None, :])
        else:
            self._set(plan, RR, lam, x, const, y0)

    def state_at(self, tau: float):
        """(γ, γ̇, η, η̇) at τ [s]: the initial state of a segment that starts there."""
        y = self.evaluate_one(require_finite("tau", tau))
        n = self.n_modes
        return float(y[ROW_GAMMA]), float(y[ROW_GAMMA_DOT]), y[3:3 + n].copy(), y[3 + n:].copy()
