"""Hinge loads: the wrench the hinge (the servo) applies ON the wing, and the servo-sizing numbers.

The same linear model as the modes (docs/dynamics.md §12 has the derivation): the wing turns
rigidly by γ about the hinge (x) axis and bends by w = Σ η_r φ_r along its body z; no gravity,
no aerodynamics. The hinge load is the rate of the wing's linear and angular momentum about the
hinge point, exact in the rigid motion and to first order in the elastic coordinates. With η̈_r
from Eq. 15 (η̈_r = Γ_r γ̈ − 2ζ_rω_rη̇_r − ω_r²η_r) and Σp η = Σ_r p_r η_r etc., in the body axes B
(the ``wing_hinge`` REP 103 axes x forward, y left, z up, turned with the wing by γ about x):

    F_X = 0
    F_Y = S_y γ̇² − γ̈ Σp η − 2γ̇ Σp η̇        centrifugal (towards the body), tangential, Coriolis
    F_Z = Σp η̈ − S_y γ̈ − γ̇² Σp η
    M_X = M_h = I_xx γ̈ − Σ Γ_r η̈_r          the servo's moment, positive in the sense of positive γ
    M_Y = −Σc η̈ − P_xy γ̈ + γ̇² Σc η
    M_Z = −P_xy γ̇² − γ̈ Σc η − 2γ̇ Σc η̇

and in ``wing_hinge`` (the frame of ``wing/points``) F = R_x(γ) F_B, M = R_x(γ) M_B. Constants
(``ModalModel``): S_y = ∫y dm, P_xy = ∫xy dm, I_xx = ``inertia_hinge``, Γ_r (Eq. 16),
p_r = ``participation_z`` = ∫φ_r dm, c_r = ``participation_ry`` (the rotation about the wing's
+y, −∫xφ_r dm plus the rod's spin; wing frame x aft, y span). Neglected: terms quadratic in the
elastic coordinates (in M_X: γ̈∫w² dm + 2γ̇∫wẇ dm) and the rod's gyroscopic γ̇·ρJθ̇; the modal
equation itself neglects the centrifugal γ̇²w in bending (the paper's assumption, γ̇² ≪ ω_1²).
A table model (Γ_r and I_xx only) has M_h and F_x; the other components are nan
(``HingeLoads.available``).

Pure numpy: no ROS, no matplotlib (figures: ``efw_ros.hinge_figures``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from .errors import InputError, require_array, require_finite
from .servo import Servo, require_servo

_SCALARS = (float, int, np.floating, np.integer)
#: wrench components, in this order, in ``wing_hinge`` (REP 103): force [N], torque [N·m]
COMPONENTS = ("force_x", "force_y", "force_z", "torque_x", "torque_y", "torque_z")
#: what each component needs besides Γ_r (the ModalModel fields)
NEEDS = {
    "force_x": (),
    "force_y": ("static_moment", "participation_z"),
    "force_z": ("static_moment", "participation_z"),
    "torque_x": ("inertia_hinge",),
    "torque_y": ("product_xy", "participation_ry"),
    "torque_z": ("product_xy", "participation_ry"),
}


def _vector_or_nan(field: str, value, n: int) -> np.ndarray:
    if value is None:
        return np.full(n, math.nan)
    return require_array(field, value, n)


@dataclass(frozen=True, eq=False)
class HingeLoads:
    """The hinge-wrench constants of one modal model, precomputed so that a call costs a few dot
    products. Build with ``HingeLoads.from_model(model)``; unknown constants are nan (None for the
    vectors) and make the components that need them nan."""

    omega: np.ndarray
    zeta: np.ndarray
    gim: np.ndarray
    inertia_hinge: float = math.nan
    static_moment: float = math.nan
    product_xy: float = math.nan
    participation_z: Optional[np.ndarray] = None
    participation_ry: Optional[np.ndarray] = None

    def __post_init__(self):
        omega = require_array("omega", self.omega, positive=True)
        n = omega.shape[0]
        zeta = require_array("zeta", self.zeta, n, broadcast=True, nonnegative=True)
        gim = require_array("gim", self.gim, n)
        scal = {}
        for name in ("inertia_hinge", "static_moment", "product_xy"):
            v = float(getattr(self, name))
            scal[name] = v if math.isnan(v) else require_finite(name, v)
        pz = _vector_or_nan("participation_z", self.participation_z, n)
        pry = _vector_or_nan("participation_ry", self.participation_ry, n)
        for name, v in (("omega", omega), ("zeta", zeta), ("gim", gim), ("participation_z", pz),
                        ("participation_ry", pry), *scal.items()):
            object.__setattr__(self, name, v)
        k, d = omega ** 2, 2.0 * zeta * omega
        # rows Q = [p, Γ, c]: Qη, Qη̇ and Qη̈ = (QΓ)γ̈ − (Q∘d)η̇ − (Q∘k)η (Eq. 15) from two products
        q = np.vstack([pz, gim, pry])
        object.__setattr__(self, "_qg_list", (q @ gim).tolist())
        # the seven sums of the body wrench from the stacked modal state [η; η̇] in one product:
        # Σp η, Σc η, Σp η̇, Σc η̇ and, for Q = p, Γ, c, the elastic part of Qη̈: −(Q∘k)η − (Q∘d)η̇
        z = np.zeros(n)
        object.__setattr__(self, "_e_state", np.vstack([
            np.concatenate([pz, z]), np.concatenate([pry, z]), np.concatenate([z, pz]), np.concatenate([z, pry]),
            np.hstack([-q * k, -q * d])]))
        # M_h alone: (I − ΣΓ²) γ̈ + Σ Γ_r ω_r² η_r + Σ Γ_r 2ζ_rω_r η̇_r
        object.__setattr__(self, "_mh", (scal["inertia_hinge"] - float(gim @ gim), gim * k, gim * d))

    @classmethod
    def from_model(cls, model) -> "HingeLoads":
        """The constants of a ``ModalModel`` (its ω_r, ζ_r, Γ_r and hinge-load fields)."""
        return cls(omega=model.omega, zeta=model.zeta, gim=model.gim, inertia_hinge=model.inertia_hinge,
                   static_moment=model.static_moment, product_xy=model.product_xy,
                   participation_z=model.participation_z, participation_ry=model.participation_ry)

    @property
    def n_modes(self) -> int:
        return int(self.omega.shape[0])

    @property
    def available(self) -> Tuple[str, ...]:
        """The components (``COMPONENTS`` names) this model's constants determine."""
        def known(name):
            v = getattr(self, name)
            return not np.any(np.isnan(v))
        return tuple(c for c in COMPONENTS if all(known(f) for f in NEEDS[c]))

    def require(self, component: str = "torque_x") -> None:
        """InputError naming the missing model field when ``component`` is unavailable."""
        missing = [f for f in NEEDS[component] if np.any(np.isnan(getattr(self, f)))]
        if missing:
            raise InputError(missing[0], f"the modal model has no {missing[0]}, so the hinge {component} is unknown "
                                         "(a table model needs inertia_hinge_kg_m2 for the hinge moment)")

    # -- evaluation (scalars, or arrays of shape (n_t,) with eta, eta_dot (n_modes, n_t)) -----------
    def eta_ddot(self, gamma_ddot, eta, eta_dot):
        """η̈_r = Γ_r γ̈ − 2ζ_rω_rη̇_r − ω_r²η_r (Eq. 15 solved for η̈)."""
        eta, eta_dot = np.asarray(eta, dtype=float), np.asarray(eta_dot, dtype=float)
        col = (slice(None),) + (None,) * (eta.ndim - 1)
        return (self.gim[col] * gamma_ddot - (2.0 * self.zeta * self.omega)[col] * eta_dot
                - (self.omega ** 2)[col] * eta)

    def moment(self, gamma_ddot, eta, eta_dot):
        """M_h = I_xx γ̈ − Σ Γ_r η̈_r [N·m]: the moment about the hinge axis the servo applies on the
        wing, positive in the sense of positive γ (nan without I_xx)."""
        g, a, b = self._mh
        if self._one_instant(gamma_ddot, eta, eta_dot):
            return g * float(gamma_ddot) + float(a @ eta) + float(b @ eta_dot)
        return g * np.asarray(gamma_ddot) + a @ np.asarray(eta) + b @ np.asarray(eta_dot)

    def rigid_moment(self, gamma_ddot):
        """I_xx γ̈ [N·m]: the hinge moment of the same wing made rigid."""
        return self.inertia_hinge * np.asarray(gamma_ddot)

    def _body(self, gd, gdd, x):
        """Body-axis components from γ̇, γ̈ (floats or arrays) and the seven sums x = E [η; η̇]
        (a list of floats, or an array of rows)."""
        qp, qg, qc = self._qg_list
        pe, ce, pd, cd = x[0], x[1], x[2], x[3]
        acc_p, acc_g, acc_c = qp * gdd + x[4], qg * gdd + x[5], qc * gdd + x[6]
        gd2 = gd * gd
        sy, pxy = self.static_moment, self.product_xy
        return (0.0 * gdd,
                sy * gd2 - gdd * pe - 2.0 * gd * pd,
                acc_p - sy * gdd - gd2 * pe,
                self.inertia_hinge * gdd - acc_g,
                -acc_c - pxy * gdd + gd2 * ce,
                -pxy * gd2 - gdd * ce - 2.0 * gd * cd)

    def _one_instant(self, gamma, eta, eta_dot) -> bool:
        return (isinstance(gamma, _SCALARS) and isinstance(eta, np.ndarray) and eta.ndim == 1
                and isinstance(eta_dot, np.ndarray))

    def _sums(self, eta, eta_dot) -> np.ndarray:
        eta = np.asarray(eta, dtype=float).reshape(self.n_modes, -1)
        eta_dot = np.asarray(eta_dot, dtype=float).reshape(self.n_modes, -1)
        return self._e_state @ np.vstack([eta, eta_dot])

    def wrench_body(self, gamma_dot, gamma_ddot, eta, eta_dot) -> np.ndarray:
        """[F_X, F_Y, F_Z, M_X, M_Y, M_Z] in the body axes B (module docstring) [N, N·m]:
        shape (6,) for scalars, (6, n_t) for arrays (η, η̇ of shape (n_modes, n_t))."""
        if self._one_instant(gamma_ddot, eta, eta_dot):
            return np.array(self._body(float(gamma_dot), float(gamma_ddot),
                                       (self._e_state @ np.concatenate([eta, eta_dot])).tolist()))
        gdd = np.atleast_1d(np.asarray(gamma_ddot, dtype=float))
        gd = np.atleast_1d(np.asarray(gamma_dot, dtype=float)) + 0.0 * gdd
        return np.vstack(self._body(gd, gdd, self._sums(eta, eta_dot)))

    def wrench(self, gamma, gamma_dot, gamma_ddot, eta, eta_dot) -> np.ndarray:
        """[F_x, F_y, F_z, M_x, M_y, M_z]: the force [N] and moment about the hinge [N·m] the hinge
        applies on the wing, in ``wing_hinge`` (REP 103, the frame of ``wing/points``); M_x = M_h.
        Scalars (one instant of a timeline ``State``: γ, γ̇, γ̈ floats, η, η̇ arrays (n_modes,))
        give shape (6,); arrays (n_t,) with η, η̇ (n_modes, n_t) give (6, n_t)."""
        if self._one_instant(gamma, eta, eta_dot):      # one instant: the cheap path
            return np.array(self.wrench_of_state(float(gamma), float(gamma_dot), float(gamma_ddot),
                                                 np.concatenate([eta, eta_dot])))
        b = self.wrench_body(gamma_dot, gamma_ddot, eta, eta_dot)
        c, s = np.cos(gamma), np.sin(gamma)
        return np.array([b[0], c * b[1] - s * b[2], s * b[1] + c * b[2], b[3], c * b[4] - s * b[5], s * b[4] + c * b[5]])

    def wrench_of_state(self, gamma: float, gamma_dot: float, gamma_ddot: float, modal) -> tuple:
        """``wrench`` at one instant from floats γ, γ̇, γ̈ and the stacked modal state ``modal`` =
        [η; η̇] (2·n_modes,: a timeline row vector's tail): the six components as floats, from one
        product (wing_node's per-sample path)."""
        fx, fy, fz, mx, my, mz = self._body(gamma_dot, gamma_ddot, (self._e_state @ modal).tolist())
        c, s = math.cos(gamma), math.sin(gamma)
        return fx, c * fy - s * fz, s * fy + c * fz, mx, c * my - s * mz, s * my + c * mz


def hinge_power(hinge_moment, gamma_dot):
    """M_h·γ̇ [W]: the power the servo delivers to the wing (negative: the wing drives the servo)."""
    return np.asarray(hinge_moment) * np.asarray(gamma_dot)


# -- steady state of a sine command: servo sizing in closed form ----------------------------------
@dataclass(frozen=True)
class SineSizing:
    """Steady-state hinge loads under γ_in = A sin(2πf t) (+ any offset: it does not load the
    hinge), on the grid amplitude × frequency_hz; every array has shape (n_amplitude, n_frequency).

    ``gamma_amplitude`` [rad]: the servo's output amplitude |G(iΩ)|A; ``peak_moment`` [N·m]: the
    amplitude of M_h (its peak |M_h|); ``peak_power`` [W]: max over a cycle of |M_h γ̇|;
    ``mean_power`` [W]: the cycle average of M_h γ̇ (what the wing's damping absorbs, ≥ 0);
    ``rigid_*``: the same for the rigid wing, M_h = I_xx γ̈ (its mean power is 0)."""

    amplitude: np.ndarray
    frequency_hz: np.ndarray
    servo: Servo
    gamma_amplitude: np.ndarray
    peak_moment: np.ndarray
    peak_power: np.ndarray
    mean_power: np.ndarray
    rigid_peak_moment: np.ndarray
    rigid_peak_power: np.ndarray


def sine_sizing(model, servo: Servo, amplitude, frequency_hz) -> SineSizing:
    """Steady-state peak |M_h| and power for each sine command of the grid, in closed form.

    Complex amplitudes at Ω = 2πf (x(t) = Im(x̂ e^{iΩt})): γ̂ = A·G(iΩ) with
    G = ω_c²/(ω_c² − Ω² + 2iζ_cω_cΩ) (Eq. 17); γ̈̂ = −Ω²γ̂, γ̇̂ = iΩγ̂; each mode (Eq. 15)
    η̂_r = Γ_r γ̈̂ /(ω_r² − Ω² + 2iζ_rω_rΩ), η̈̂_r = −Ω²η̂_r; M̂_h = I_xx γ̈̂ − Σ Γ_r η̈̂_r. The
    peak of a sinusoid is its modulus; the product of two sinusoids of one frequency,
    |M||V| sin(Ωt+μ) sin(Ωt+ν) = ½|M||V|[cos(μ−ν) − cos(2Ωt+μ+ν)], has the mean ½Re(M̂ γ̇̂*) and
    the peak |·| ½(|Re(M̂ γ̇̂*)| + |M̂||γ̇̂|)."""
    servo = require_servo("servo", servo)
    loads = HingeLoads.from_model(model)
    loads.require("torque_x")
    a = require_array("amplitude", amplitude, nonnegative=True)
    f = require_array("frequency_hz", frequency_hz, nonnegative=True)
    if a.size == 0:
        raise InputError("amplitude", "needs at least one value")
    if f.size == 0:
        raise InputError("frequency_hz", "needs at least one value")
    om = 2.0 * math.pi * f                                              # (k,)
    wc, zc = servo.omega_c, servo.zeta_c
    g = wc * wc / (wc * wc - om ** 2 + 2j * zc * wc * om)               # G(iΩ)
    h = 1.0 / (loads.omega[:, None] ** 2 - om[None, :] ** 2
               + 2j * (loads.zeta * loads.omega)[:, None] * om[None, :])  # (n, k)
    # per unit command amplitude: γ̂, γ̇̂, M̂_h = γ̈̂ (I + Ω² Σ Γ_r² H_r)
    gam = g
    vel = 1j * om * g
    acc = -(om ** 2) * g
    mom = acc * (loads.inertia_hinge + om ** 2 * (loads.gim ** 2 @ h))
    cross = np.real(mom * np.conj(vel))
    amp, amp2 = a[:, None], a[:, None] ** 2
    return SineSizing(
        amplitude=a, frequency_hz=f, servo=servo,
        gamma_amplitude=amp * np.abs(gam)[None, :],
        peak_moment=amp * np.abs(mom)[None, :],
        peak_power=amp2 * (0.5 * (np.abs(cross) + np.abs(mom) * np.abs(vel)))[None, :],
        mean_power=amp2 * (0.5 * cross)[None, :],
        rigid_peak_moment=amp * (loads.inertia_hinge * np.abs(acc))[None, :],
        rigid_peak_power=amp2 * (0.5 * loads.inertia_hinge * np.abs(acc) * np.abs(vel))[None, :])


# -- key numbers of a time series (efw analyze, the demo report) -------------------------------------
@dataclass(frozen=True)
class HingeNumbers:
    """Servo-sizing numbers of one run: peak |M_h| [N·m], RMS M_h [N·m], peak |M_h γ̇| [W], and the
    same for the rigid wing (M_h = I_xx γ̈)."""

    peak_moment: float
    rms_moment: float
    peak_power: float
    rigid_peak_moment: float
    rigid_rms_moment: float
    rigid_peak_power: float

    def as_dict(self) -> dict:
        return {k: float(getattr(self, k)) for k in self.__dataclass_fields__}


def hinge_numbers(t, gamma_dot, hinge_moment, rigid_moment) -> HingeNumbers:
    """The numbers of ``HingeNumbers`` from samples at the times ``t`` [s] (strictly increasing):
    peaks over the samples; RMS = sqrt(∫M² dt / (t_end − t_0)) by the trapezoidal rule (samples
    need not be evenly spaced)."""
    t = require_array("t", t)
    n = t.shape[0]
    if n < 2:
        raise InputError("t", "needs at least two samples")
    if not np.all(np.diff(t) > 0):
        raise InputError("t", "times must be strictly increasing")
    gd = require_array("gamma_dot", gamma_dot, n)
    mh = require_array("hinge_moment", hinge_moment, n)
    mr = require_array("rigid_moment", rigid_moment, n)
    span = t[-1] - t[0]

    def rms(m):
        return math.sqrt(float(np.sum(0.5 * (m[1:] ** 2 + m[:-1] ** 2) * np.diff(t))) / span)

    return HingeNumbers(peak_moment=float(np.max(np.abs(mh))), rms_moment=rms(mh),
                        peak_power=float(np.max(np.abs(mh * gd))), rigid_peak_moment=float(np.max(np.abs(mr))),
                        rigid_rms_moment=rms(mr), rigid_peak_power=float(np.max(np.abs(mr * gd))))
