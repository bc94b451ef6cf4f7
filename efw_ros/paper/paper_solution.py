"""The paper's printed closed-form solution (Eq. 21–57), kept for comparison with the exact engine.

Nothing in the simulator uses this module: ``servo.py`` / ``response.py`` / ``timeline.py`` are the
exact solution. This module evaluates the formulas *as printed* in the paper, and the same closed
forms with the errata of ``docs/errata.md`` fixed, so that each erratum can be demonstrated:

``fixes="printed"``
    every formula literally as printed (``tan⁻¹`` is the principal-value arctangent).
``fixes="corrected"``
    every erratum fixed (the closed forms are then exact for one segment from the stated state).
an iterable of names from ``FIXES``
    only those errata fixed (to measure the effect of one erratum at a time).

The paper's scenario (Eq. 56–57) carries η_r, η̇_r over at the glide switch but *restarts the servo
from rest* with the step formulas (Eq. 30–33, 47–54); ``paper_scenario`` reproduces that treatment
(``restart="table4"``: Δγ = γ_glide as in Table 4, B11 = 0.1008; ``restart="eq30"``:
Δγ = γ_glide − γ(t_glide) as Eq. 30 states). The exact chaining (γ, γ̇ carried over) is
``efw_ros.core.timeline``; ``docs/errata.md`` quantifies the difference.

Plain floats in (rad, rad/s, s, kg·m), numpy arrays out; no ROS, no state. ``glide_restart`` /
``plot_glide_restart`` put the paper's chaining next to the exact timeline (docs/errata.md §3).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Iterable, Optional, Union

import numpy as np

from ..core.errors import InputError, require_finite
from ..core.scenario import seconds_to_ns
from ..core.servo import FlapCommand, Servo
from ..core.timeline import Timeline
from ..plotting import pyplot, save_figure

#: The errata that can be fixed one at a time (docs/errata.md explains each).
FIXES = (
    "quadrants",        # Eq. 26, 27, 36, 44, 45, 48, 54: tan⁻¹(y/x) -> atan2(y, x); Eq. 40/52 via hypot
    "eq38_decay",       # Eq. 38: the A2 term decays with e^{-ζ_c ω_c t}, not e^{-ζ_r ω_r t}
    "eq41_eta_dot",     # Eq. 41: η̇_r0/ω_c in the denominator, not η_r0/ω_c
    "eq42_sqrt",        # Eq. 42: 2ζ_c√(1−ζ_c²), not 2ζ_c√(1−ζ_r²)
    "eq44_sqrt_first",  # Eq. 44, 1st term: 2ζ_c√(1−ζ_c²) (= φ22 of Eq. 26), not 2ζ_c(1−ζ_c²)
    "eq44_sqrt_third",  # Eq. 44, 3rd term: 2ζ_c√(1−ζ_c²), not 2ζ_c√(1−ζ_r²)
    "eq51_eta_dot",     # Eq. 51: η̇_r0/ω_c in the denominator, not η_r0/ω_c
)

FixesLike = Union[str, Iterable[str]]


def _fixes(fixes: FixesLike) -> frozenset:
    if isinstance(fixes, str):
        if fixes == "printed":
            return frozenset()
        if fixes == "corrected":
            return frozenset(FIXES)
        raise InputError("fixes", f"expected 'printed', 'corrected' or names from {FIXES}, got {fixes!r}")
    out = frozenset(fixes)
    unknown = sorted(out.difference(FIXES))
    if unknown:
        raise InputError("fixes", f"unknown erratum {unknown[0]!r}; known: {', '.join(FIXES)}")
    return out


def _atan(y: float, x: float, fx: frozenset) -> float:
    """tan⁻¹(y/x) as printed (principal value), or atan2(y, x) with the 'quadrants' fix."""
    if "quadrants" in fx:
        return math.atan2(y, x)
    if x == 0.0:
        return math.copysign(math.pi / 2, y)
    return math.atan(y / x)


def _zeta(field: str, value) -> float:
    z = require_finite(field, value)
    if not 0.0 < z < 1.0:
        raise InputError(field, f"the closed forms need an underdamped 0 < {field} < 1, got {z}")
    return z


def _damped(t, amp: float, decay: float, omega: float, phase: float, order: int = 0) -> np.ndarray:
    """d^order/dt^order of amp·e^{−decay·t}·sin(omega·t + phase)."""
    t = np.asarray(t, dtype=float)
    # derivative of e^{-a t} sin(w t + p) is |(-a, w)|·e^{-a t} sin(w t + p + atan2(w, -a))
    mag = math.hypot(decay, omega) ** order
    shift = order * math.atan2(omega, -decay)
    return amp * mag * np.exp(-decay * t) * np.sin(omega * t + phase + shift)


# ----------------------------------------------------------------------------------------------
# Servo (Eq. 17–36, 47–48)


def servo_sine_coefficients(omega_f, omega_c, zeta_c, gamma_max, fixes: FixesLike = "printed") -> Dict[str, float]:
    """A21, A22, φ22, A11, φ11 of the servo output for γ_in = γ_max sin(ω_f t) from rest (Eq. 22–27),
    and Â22, φ̂22, Â11 of its acceleration (Eq. 36)."""
    fx = _fixes(fixes)
    wf = require_finite("omega_f", omega_f, positive=True)
    wc = require_finite("omega_c", omega_c, positive=True)
    zc = _zeta("zeta_c", zeta_c)
    gmax = require_finite("gamma_max", gamma_max)
    r = wf / wc
    sc = math.sqrt(1.0 - zc * zc)
    a21 = gmax * r / (r ** 4 - 2.0 * (1.0 - 2.0 * zc * zc) * r ** 2 + 1.0)                  # Eq. 23
    a22 = a21 * math.sqrt(((r * r - (1.0 - 2.0 * zc * zc)) / sc) ** 2 + (2.0 * zc) ** 2)     # Eq. 24
    a11 = a21 * math.sqrt((1.0 / r - r) ** 2 + (2.0 * zc) ** 2)                             # Eq. 25
    phi22 = _atan(2.0 * zc * sc, r * r - (1.0 - 2.0 * zc * zc), fx)                         # Eq. 26
    phi11 = _atan(-2.0 * zc * r, 1.0 - r * r, fx)                                           # Eq. 27
    shift = _atan(2.0 * zc * sc, 1.0 - 2.0 * zc * zc, fx)                                   # Eq. 36
    return {"A21": a21, "A22": a22, "phi22": phi22, "A11": a11, "phi11": phi11,
            "A22_hat": -a22 * wc * wc, "phi22_hat": phi22 + shift, "A11_hat": -a11 * wf * wf}


def servo_stop_coefficients(delta_gamma, omega_c, zeta_c, fixes: FixesLike = "printed") -> Dict[str, float]:
    """B11, ψ11 of the servo step response to Δγ_glide from rest (Eq. 33) and B̂11, ψ̂11 of its
    acceleration (Eq. 48)."""
    fx = _fixes(fixes)
    dg = require_finite("delta_gamma", delta_gamma)
    wc = require_finite("omega_c", omega_c, positive=True)
    zc = _zeta("zeta_c", zeta_c)
    sc = math.sqrt(1.0 - zc * zc)
    b11 = dg / sc
    psi11 = _atan(sc, zc, fx)
    shift = _atan(2.0 * zc * sc, 1.0 - 2.0 * zc * zc, fx)
    return {"B11": b11, "psi11": psi11, "B11_hat": b11 * wc * wc, "psi11_hat": psi11 + shift}


def servo_sine(t, omega_f, omega_c, zeta_c, gamma_max, fixes: FixesLike = "printed", order: int = 0) -> np.ndarray:
    """γ (order 0, Eq. 21), γ̇ (order 1) or γ̈ (order 2, evaluated with the printed Eq. 35–36)."""
    c = servo_sine_coefficients(omega_f, omega_c, zeta_c, gamma_max, fixes)
    wc, zc = float(omega_c), float(zeta_c)
    a, wdc = zc * wc, wc * math.sqrt(1.0 - zc * zc)
    if order == 2:
        return _damped(t, c["A22_hat"], a, wdc, c["phi22_hat"]) + _damped(t, c["A11_hat"], 0.0, omega_f, c["phi11"])
    return _damped(t, c["A22"], a, wdc, c["phi22"], order) + _damped(t, c["A11"], 0.0, omega_f, c["phi11"], order)


def servo_stop(t, gamma_stop, delta_gamma, omega_c, zeta_c, fixes: FixesLike = "printed", order: int = 0) -> np.ndarray:
    """γ (order 0, Eq. 32), γ̇ (order 1) or γ̈ (order 2, the printed Eq. 47–48), t from the switch."""
    c = servo_stop_coefficients(delta_gamma, omega_c, zeta_c, fixes)
    wc, zc = float(omega_c), float(zeta_c)
    a, wdc = zc * wc, wc * math.sqrt(1.0 - zc * zc)
    if order == 2:
        return _damped(t, c["B11_hat"], a, wdc, c["psi11_hat"])
    const = float(gamma_stop) if order == 0 else 0.0
    return const - _damped(t, c["B11"], a, wdc, c["psi11"], order)


# ----------------------------------------------------------------------------------------------
# One mode (Eq. 37–54)


def _mode_args(omega_r, zeta_r, gim_r):
    return (require_finite("omega_r", omega_r, positive=True), _zeta("zeta_r", zeta_r),
            require_finite("gim_r", gim_r))


def _den(rho, zr, zc, sqrt_c_in_second: bool):
    """Real and imaginary part of (p² + 2ζ_rω_r p + ω_r²)/ω_c² at the servo pole p (Eq. 42, 44, 53, 54)."""
    sc, sr = math.sqrt(1.0 - zc * zc), math.sqrt(1.0 - zr * zr)
    re = rho * rho - (1.0 - 2.0 * zc * zc) - 2.0 * zr * zc * rho
    im = 2.0 * zr * rho * sc - 2.0 * zc * (sc if sqrt_c_in_second else sr)
    return re, im


def _homogeneous(s: float, den: float, rho_sr: float, fx: frozenset):
    """A sin φ = s, A cos φ = den/(ρ√(1−ζ_r²)): printed φ = tan⁻¹(ρ√(1−ζ_r²)s/den), A = s/sin φ
    (Eq. 40–41, 51–52); with the 'quadrants' fix φ = atan2, A = hypot (no 0/0 when s = 0)."""
    phi = _atan(rho_sr * s, den, fx)
    if "quadrants" in fx:
        return math.hypot(s, den / rho_sr), phi
    return s / math.sin(phi), phi


def modal_sine_coefficients(omega_r, zeta_r, gim_r, zeta_c, omega_c, gamma_max, omega_f,
                            eta0=0.0, eta_dot0=0.0, fixes: FixesLike = "printed") -> Dict[str, float]:
    """A1, φ1, A2, φ2, A3, φ3 of η_r in the sine phase (Eq. 39–45) and the decay rate of the A2 term
    (Eq. 38: printed ζ_rω_r; exact ζ_cω_c)."""
    fx = _fixes(fixes)
    wr, zr, gim = _mode_args(omega_r, zeta_r, gim_r)
    s = servo_sine_coefficients(omega_f, omega_c, zeta_c, gamma_max, fx)
    wc, zc, wf = float(omega_c), float(zeta_c), float(omega_f)
    eta0 = require_finite("eta0", eta0)
    eta_dot0 = require_finite("eta_dot0", eta_dot0)
    rho, q, r = wr / wc, wf / wr, wf / wc
    sc, sr = math.sqrt(1.0 - zc * zc), math.sqrt(1.0 - zr * zr)
    re, im = _den(rho, zr, zc, "eq42_sqrt" in fx)
    a2 = -gim * s["A22"] / math.hypot(re, im)                                                # Eq. 42
    a1 = -gim * q * q * s["A11"] / math.hypot(1.0 - q * q, 2.0 * zr * q)                      # Eq. 43
    first = _atan(2.0 * zc * (sc if "eq44_sqrt_first" in fx else (1.0 - zc * zc)), r * r - (1.0 - 2.0 * zc * zc), fx)
    re3, im3 = _den(rho, zr, zc, "eq44_sqrt_third" in fx)
    phi2 = first + _atan(2.0 * zc * sc, 1.0 - 2.0 * zc * zc, fx) - _atan(im3, re3, fx)       # Eq. 44
    phi1 = _atan(-2.0 * zc * r, 1.0 - r * r, fx) - _atan(2.0 * zr * q, 1.0 - q * q, fx)      # Eq. 45
    rest = eta0 - a2 * math.sin(phi2) - a1 * math.sin(phi1)
    v0 = eta_dot0 if "eq41_eta_dot" in fx else eta0
    den = (v0 / wc - a1 * r * math.cos(phi1) + zc * a2 * math.sin(phi2)
           - sc * a2 * math.cos(phi2) + zr * rho * rest)                                        # Eq. 41
    a3, phi3 = _homogeneous(rest, den, rho * sr, fx)                                           # Eq. 40
    decay2 = zc * wc if "eq38_decay" in fx else zr * wr
    return {"A1": a1, "phi1": phi1, "A2": a2, "phi2": phi2, "A3": a3, "phi3": phi3, "decay2": decay2}


def modal_sine(t, omega_r, zeta_r, gim_r, zeta_c, omega_c, gamma_max, omega_f,
               eta0=0.0, eta_dot0=0.0, fixes: FixesLike = "printed", order: int = 0) -> np.ndarray:
    """η_r (order 0) or η̇_r (order 1) in the sine phase, Eq. 38."""
    c = modal_sine_coefficients(omega_r, zeta_r, gim_r, zeta_c, omega_c, gamma_max, omega_f, eta0, eta_dot0, fixes)
    wr, zr, wc, zc = float(omega_r), float(zeta_r), float(omega_c), float(zeta_c)
    wdc, wdr = wc * math.sqrt(1.0 - zc * zc), wr * math.sqrt(1.0 - zr * zr)
    return (_damped(t, c["A1"], 0.0, omega_f, c["phi1"], order)
            + _damped(t, c["A2"], c["decay2"], wdc, c["phi2"], order)
            + _damped(t, c["A3"], zr * wr, wdr, c["phi3"], order))


def modal_glide_coefficients(omega_r, zeta_r, gim_r, zeta_c, omega_c, delta_gamma,
                             eta0=0.0, eta_dot0=0.0, fixes: FixesLike = "printed") -> Dict[str, float]:
    """B1, ψ1, B2, ψ2 of η_r after a step Δγ_glide of a servo at rest (Eq. 50–54)."""
    fx = _fixes(fixes)
    wr, zr, gim = _mode_args(omega_r, zeta_r, gim_r)
    s = servo_stop_coefficients(delta_gamma, omega_c, zeta_c, fx)
    wc, zc = float(omega_c), float(zeta_c)
    eta0 = require_finite("eta0", eta0)
    eta_dot0 = require_finite("eta_dot0", eta_dot0)
    rho = wr / wc
    sc, sr = math.sqrt(1.0 - zc * zc), math.sqrt(1.0 - zr * zr)
    re, im = _den(rho, zr, zc, True)                      # Eq. 53–54 print √(1−ζ_c²) correctly
    b1 = gim * s["B11"] / math.hypot(re, im)                                                   # Eq. 53
    psi1 = (_atan(sc, zc, fx) + _atan(2.0 * zc * sc, 1.0 - 2.0 * zc * zc, fx)
            - _atan(im, re, fx))                                                                # Eq. 54
    rest = eta0 - b1 * math.sin(psi1)
    v0 = eta_dot0 if "eq51_eta_dot" in fx else eta0
    den = v0 / wc - b1 * sc * math.cos(psi1) + zc * b1 * math.sin(psi1) + zr * rho * rest      # Eq. 51
    b2, psi2 = _homogeneous(rest, den, rho * sr, fx)                                           # Eq. 52
    return {"B1": b1, "psi1": psi1, "B2": b2, "psi2": psi2}


def modal_glide(t, omega_r, zeta_r, gim_r, zeta_c, omega_c, delta_gamma,
                eta0=0.0, eta_dot0=0.0, fixes: FixesLike = "printed", order: int = 0) -> np.ndarray:
    """η_r (order 0) or η̇_r (order 1) after the glide switch, Eq. 50 (t from the switch)."""
    c = modal_glide_coefficients(omega_r, zeta_r, gim_r, zeta_c, omega_c, delta_gamma, eta0, eta_dot0, fixes)
    wr, zr, wc, zc = float(omega_r), float(zeta_r), float(omega_c), float(zeta_c)
    wdc, wdr = wc * math.sqrt(1.0 - zc * zc), wr * math.sqrt(1.0 - zr * zr)
    return _damped(t, c["B2"], zr * wr, wdr, c["psi2"], order) + _damped(t, c["B1"], zc * wc, wdc, c["psi1"], order)


# ----------------------------------------------------------------------------------------------
# The paper's scenario (Section 5, Eq. 56–57) and Table 4


@dataclass(frozen=True)
class PaperResponse:
    """The paper's chained solution sampled at ``t`` [s]: γ, γ̇, γ̈ (rad, rad/s, rad/s²) and η (len(t), n)."""

    t: np.ndarray
    gamma: np.ndarray
    gamma_dot: np.ndarray
    gamma_ddot: np.ndarray
    eta: np.ndarray


RESTARTS = ("table4", "eq30")


def paper_scenario(t, omega_r, zeta_r, gim_r, zeta_c=0.5, omega_c=6.0, gamma_max=math.radians(30.0),
                   omega_f=2.0 * math.pi, t_glide=4.2, gamma_glide=math.radians(5.0),
                   fixes: FixesLike = "printed", restart: str = "table4") -> PaperResponse:
    """Sine from rest (Eq. 21, 38) until t_glide, then the glide formulas (Eq. 32, 50) with η_r, η̇_r
    carried over (Eq. 56–57) and the servo restarted from rest, as the paper chains them.

    ``restart="table4"``: Δγ = γ_glide (Table 4's B11 = 0.1008): γ restarts at 0.
    ``restart="eq30"``: Δγ = γ_glide − γ(t_glide) (Eq. 30): γ continuous, γ̇ reset to 0.
    ``omega_r``, ``zeta_r``, ``gim_r``: one value per mode (scalars or sequences, broadcast).
    """
    if restart not in RESTARTS:
        raise InputError("restart", f"expected one of {RESTARTS}, got {restart!r}")
    fx = _fixes(fixes)
    t = np.asarray(t, dtype=float)
    wr, zr, gim = np.broadcast_arrays(np.atleast_1d(np.asarray(omega_r, float)),
                                      np.atleast_1d(np.asarray(zeta_r, float)),
                                      np.atleast_1d(np.asarray(gim_r, float)))
    tg = require_finite("t_glide", t_glide, nonnegative=True)
    before = t < tg
    tau = np.where(before, 0.0, t - tg)
    ts = np.where(before, t, 0.0)
    sine = dict(omega_f=omega_f, omega_c=omega_c, zeta_c=zeta_c, gamma_max=gamma_max, fixes=fx)
    g_tg = float(servo_sine(tg, **sine))
    dg = float(gamma_glide) if restart == "table4" else float(gamma_glide) - g_tg
    stop = dict(gamma_stop=gamma_glide, delta_gamma=dg, omega_c=omega_c, zeta_c=zeta_c, fixes=fx)
    g = [np.where(before, servo_sine(ts, order=k, **sine), servo_stop(tau, order=k, **stop)) for k in (0, 1, 2)]
    eta = np.empty(t.shape + (wr.size,))
    for m in range(wr.size):
        mode = dict(omega_r=wr[m], zeta_r=zr[m], gim_r=gim[m], zeta_c=zeta_c, omega_c=omega_c)
        ms = dict(mode, gamma_max=gamma_max, omega_f=omega_f, fixes=fx)
        e0, v0 = float(modal_sine(tg, **ms)), float(modal_sine(tg, order=1, **ms))
        glide = modal_glide(tau, delta_gamma=dg, eta0=e0, eta_dot0=v0, fixes=fx, **mode)
        eta[..., m] = np.where(before, modal_sine(ts, **ms), glide)
    return PaperResponse(t=t, gamma=g[0], gamma_dot=g[1], gamma_ddot=g[2], eta=eta)


def table4(omega_f=2.0 * math.pi, gamma_max=math.radians(30.0), gamma_glide=math.radians(5.0),
           zeta_c=0.5, omega_c=6.0, fixes: FixesLike = "corrected") -> Dict[str, float]:
    """Table 4 (A21, A22, φ22, A11, φ11, B11, ψ11) from the Table 3 parameters (defaults), with
    Δγ = γ_glide in Eq. 33 as the paper's B11 = 0.1008 implies. The paper's φ11 = −1.6628 is the
    atan2 value; ``fixes="printed"`` gives Eq. 27's principal value 1.4788."""
    s = servo_sine_coefficients(omega_f, omega_c, zeta_c, gamma_max, fixes)
    b = servo_stop_coefficients(gamma_glide, omega_c, zeta_c, fixes)
    return {"A21": s["A21"], "A22": s["A22"], "phi22": s["phi22"], "A11": s["A11"], "phi11": s["phi11"],
            "B11": b["B11"], "psi11": b["psi11"]}


# ----------------------------------------------------------------------------------------------
# The paper's glide restart against the exact chaining (docs/errata.md, section 3)


@dataclass(frozen=True)
class GlideRestart:
    """The paper's scenario three ways on the same samples: ``exact`` (efw_ros.core.timeline: γ, γ̇, η,
    η̇ carried over at the switch) and ``paper[restart]`` for each of ``RESTARTS`` (the corrected
    closed forms chained with the servo restarted from rest, so that only the restart differs)."""

    t: np.ndarray
    t_glide: float
    exact: PaperResponse
    paper: Dict[str, PaperResponse]

    def differences(self, restart: str, t_from: Optional[float] = None) -> Dict[str, tuple]:
        """{signal: (max|paper − exact|, that / max|exact|)} over t ≥ t_from (default t_glide)
        for "gamma", "gamma_ddot" and "eta_1"."""
        if restart not in self.paper:
            raise InputError("restart", f"expected one of {tuple(self.paper)}, got {restart!r}")
        sel = self.t >= (self.t_glide if t_from is None else t_from)
        p, e = self.paper[restart], self.exact
        out = {}
        for name, a, b in (("gamma", p.gamma, e.gamma), ("gamma_ddot", p.gamma_ddot, e.gamma_ddot),
                           ("eta_1", p.eta[:, 0], e.eta[:, 0])):
            d = float(np.max(np.abs(a[sel] - b[sel])))
            out[name] = (d, d / float(np.max(np.abs(b[sel]))))
        return out


def glide_restart(model, zeta_c=0.5, omega_c=6.0, gamma_max=math.radians(30.0), frequency_hz=1.0,
                  t_glide=4.2, gamma_glide=math.radians(5.0), t_end=10.0, dt=1e-3) -> GlideRestart:
    """The paper's scenario (Table 3 defaults) for ``model`` (omega, zeta, gim), sampled every
    ``dt`` from 0 to ``t_end`` [s]: exact chaining against the paper's two restart readings."""
    t_end = require_finite("t_end", t_end, positive=True)
    dt = require_finite("dt", dt, positive=True)
    t_glide = require_finite("t_glide", t_glide, nonnegative=True)
    step = max(1, seconds_to_ns("dt", dt))
    t_ns = np.arange(0, seconds_to_ns("t_end", t_end) + 1, step, dtype=np.int64)
    tl = Timeline(Servo(zeta_c, omega_c), model.omega, model.zeta, model.gim)
    tl.command(0, FlapCommand.sine(gamma_max, frequency_hz))
    tl.command(seconds_to_ns("t_glide", t_glide), FlapCommand.hold(gamma_glide))
    s = tl.state(t_ns)
    t = t_ns * 1e-9
    exact = PaperResponse(t=t, gamma=s.gamma, gamma_dot=s.gamma_dot, gamma_ddot=s.gamma_ddot, eta=s.eta.T)
    paper = {r: paper_scenario(t, model.omega, model.zeta, model.gim, zeta_c=zeta_c, omega_c=omega_c,
                               gamma_max=gamma_max, omega_f=2.0 * math.pi * frequency_hz, t_glide=t_glide,
                               gamma_glide=gamma_glide, fixes="corrected", restart=r) for r in RESTARTS}
    return GlideRestart(t=t, t_glide=t_glide, exact=exact, paper=paper)


def plot_glide_restart(model_or_result, path, window=(3.0, 8.0)):
    """Three panels γ, γ̈, η_1: exact chaining against the paper's restarts (a ``GlideRestart``,
    or a modal model to compute one with the Table 3 scenario). Returns the PNG path."""
    res = model_or_result if isinstance(model_or_result, GlideRestart) else glide_restart(model_or_result)
    plt = pyplot()
    t = res.t
    sel = (t >= window[0]) & (t <= window[1])
    styles = {"table4": dict(color="C3", ls="--", label="paper: servo restarted from rest, Δγ = γ_glide (Table 4)"),
              "eq30": dict(color="C2", ls=":", lw=2, label="paper: servo restarted from rest, Δγ = γ_glide − γ(t_glide) (Eq. 30)")}
    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    panels = (("gamma", "γ [deg]", math.degrees(1.0)), ("gamma_ddot", "γ̈ [rad/s²]", 1.0), ("eta", "η_1 [√kg·m]", 1.0))
    for ax, (key, label, scale) in zip(axes, panels):
        def sig(r, key=key):
            return r.eta[:, 0] if key == "eta" else getattr(r, key)
        ax.plot(t[sel], sig(res.exact)[sel] * scale, color="k", lw=1.5, label="exact chaining (γ, γ̇, η, η̇ carried over)")
        for restart, p in res.paper.items():
            ax.plot(t[sel], sig(p)[sel] * scale, **styles[restart])
        ax.axvline(res.t_glide, color="0.6", lw=0.8)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower right")
    axes[2].set_xlabel("t [s]")
    fig.suptitle(f"Glide switch at {res.t_glide:g} s: the paper's servo restart vs exact chaining", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, dpi=80)
