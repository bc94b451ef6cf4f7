"""The servo (Eq. 17) and the flap-angle commands it follows.

A command is one ``FlapCommand``: γ_in(τ) = offset + Σ_{k=1..d} c_k τ^k + amplitude·sin(2πf·τ + phase),
τ the time since the command started. Its members are the paper's (Eq. 19 sine, Eq. 30
stop/hold: amplitude 0) and polynomial pieces of degree d ≤ 5 (``FlapCommand.polynomial``: the
linear, cubic or quintic pieces of a trajectory, ``efw_ros.trajectory``). The servo is the
second-order lag of Eq. 17, γ'' + 2ζ_cω_cγ' + ω_c²γ = ω_c²γ_in. All angles in radians,
frequencies in Hz (``frequency_hz``) or rad/s (``omega``), times in seconds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from math import comb
from typing import Sequence, Tuple

import numpy as np

from .errors import InputError, require_finite, require_ns

TWO_PI = 2.0 * math.pi
#: highest degree of a polynomial command (quintic spline pieces)
MAX_DEGREE = 5


@dataclass(frozen=True)
class FlapCommand:
    """γ_in(τ) = offset + Σ_k coefficients[k−1]·τ^k + amplitude·sin(2π·frequency_hz·τ + phase) [rad],
    τ [s] from the command's start; ``coefficients`` = (c_1, ..., c_d), d ≤ 5 (trailing zeros
    dropped, so equal functions compare equal)."""

    offset: float = 0.0
    amplitude: float = 0.0
    frequency_hz: float = 0.0
    phase: float = 0.0
    coefficients: Tuple[float, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "offset", require_finite("offset", self.offset))
        object.__setattr__(self, "amplitude", require_finite("amplitude", self.amplitude, nonnegative=True))
        object.__setattr__(self, "frequency_hz", require_finite("frequency_hz", self.frequency_hz, nonnegative=True))
        object.__setattr__(self, "phase", require_finite("phase", self.phase))
        try:
            raw = tuple(self.coefficients)
        except TypeError:
            raise InputError("coefficients", f"expected a sequence of numbers, got {self.coefficients!r}") from None
        c = [require_finite(f"coefficients[{k}]", v) for k, v in enumerate(raw)]
        while c and c[-1] == 0.0:
            c.pop()
        if len(c) > MAX_DEGREE:
            raise InputError("coefficients", f"degree at most {MAX_DEGREE}, got {len(c)}")
        object.__setattr__(self, "coefficients", tuple(c))

    @classmethod
    def hold(cls, angle: float) -> "FlapCommand":
        """Hold (step to) ``angle`` [rad] (Eq. 30, the glide/stop command)."""
        return cls(offset=require_finite("angle", angle))

    @classmethod
    def sine(cls, amplitude: float, frequency_hz: float, offset: float = 0.0, phase: float = 0.0) -> "FlapCommand":
        """offset + amplitude·sin(2πf·τ + phase) (Eq. 19 with offset 0, phase 0)."""
        return cls(offset=offset, amplitude=amplitude, frequency_hz=frequency_hz, phase=phase)

    @classmethod
    def polynomial(cls, coefficients: Sequence[float]) -> "FlapCommand":
        """γ_in(τ) = Σ_k coefficients[k]·τ^k, k = 0..d ≤ 5 (a trajectory piece)."""
        try:
            c = list(coefficients)
        except TypeError:
            raise InputError("coefficients", f"expected a sequence of numbers, got {coefficients!r}") from None
        if not c:
            raise InputError("coefficients", "at least the constant term is needed")
        c = [require_finite(f"coefficients[{k}]", v) for k, v in enumerate(c)]
        return cls(offset=c[0], coefficients=tuple(c[1:]))

    @property
    def omega(self) -> float:
        """Command circular frequency ω_f = 2πf [rad/s]."""
        return TWO_PI * self.frequency_hz

    @property
    def degree(self) -> int:
        """Degree of the polynomial part (0 for a hold or a sine about a constant offset)."""
        return len(self.coefficients)

    @property
    def is_constant(self) -> bool:
        """True when γ_in does not vary with τ (no polynomial part; amplitude 0 or frequency 0)."""
        return not self.coefficients and (self.amplitude == 0.0 or self.frequency_hz == 0.0)

    @property
    def constant_value(self) -> float:
        """γ_in of a constant command (offset + amplitude·sin(phase))."""
        return self.offset + self.amplitude * math.sin(self.phase) if self.amplitude else self.offset

    def continued(self, elapsed_ns: int) -> "FlapCommand":
        """The same input γ_in(t) re-expressed from a start ``elapsed_ns`` [integer ns] later: a
        sine's phase advanced by 2πf·elapsed (reduced mod 2π), so a new segment with it does not
        restart the sine; the polynomial shifted exactly, p(τ + Δ) = Σ_j (Σ_{k≥j} C(k, j) p_k Δ^{k−j}) τ^j;
        a constant command is returned unchanged."""
        elapsed = require_ns("elapsed_ns", elapsed_ns)
        if self.is_constant:
            return self
        offset, coefficients = self.offset, self.coefficients
        if coefficients:
            dt = elapsed * 1e-9
            p = (offset,) + coefficients
            d = len(p) - 1
            shifted = [math.fsum(comb(k, j) * p[k] * dt ** (k - j) for k in range(j, d + 1)) for j in range(d + 1)]
            offset, coefficients = shifted[0], tuple(shifted[1:])
        phase = self.phase
        if self.amplitude != 0.0 and self.frequency_hz != 0.0:
            sec, nsec = divmod(elapsed, 1_000_000_000)            # f·sec reduced first: exact to ~eps·f·sec
            cycles = math.fmod(self.frequency_hz * sec, 1.0) + self.frequency_hz * nsec * 1e-9
            phase = math.fmod(self.phase + TWO_PI * math.fmod(cycles, 1.0), TWO_PI)
            if phase < 0.0:
                phase += TWO_PI
        return FlapCommand(offset=offset, amplitude=self.amplitude, frequency_hz=self.frequency_hz, phase=phase,
                           coefficients=coefficients)

    def _poly(self, tau, order: int):
        """d^order/dτ^order of the polynomial part (offset included)."""
        if tau.ndim == 0:
            # one instant (a trajectory's start from the command in force): numpy's polyder and
            # polyval by hand, the same products in the same order, on Python floats
            t, acc = float(tau), 0.0
            coefficients = (self.offset,) + self.coefficients
            for k in range(len(coefficients) - 1, order - 1, -1):
                d = coefficients[k]
                for j in range(order):
                    d = (k - j) * d
                acc = acc * t + d
            return np.float64(acc)
        p = np.array((self.offset,) + self.coefficients)
        for _ in range(order):
            p = np.polynomial.polynomial.polyder(p) if p.size > 1 else np.zeros(1)
        return np.polynomial.polynomial.polyval(np.asarray(tau, dtype=float), p)

    def angle(self, tau):
        """γ_in(τ) [rad]; ``tau`` scalar or array [s]."""
        tau = np.asarray(tau, dtype=float)
        base = self._poly(tau, 0) if self.coefficients else self.offset + 0.0 * tau
        if self.amplitude == 0.0:
            return base
        return base + self.amplitude * np.sin(self.omega * tau + self.phase)

    def rate(self, tau):
        """dγ_in/dτ [rad/s]."""
        tau = np.asarray(tau, dtype=float)
        s = self.amplitude * self.omega * np.cos(self.omega * tau + self.phase)
        return s + self._poly(tau, 1) if self.coefficients else s

    def acceleration(self, tau):
        """d²γ_in/dτ² [rad/s²]."""
        tau = np.asarray(tau, dtype=float)
        s = -self.amplitude * self.omega ** 2 * np.sin(self.omega * tau + self.phase)
        return s + self._poly(tau, 2) if self.coefficients else s


def is_running_sine(command: FlapCommand) -> bool:
    """True for a sine about a constant offset (amplitude and frequency > 0, no polynomial part)."""
    return not command.coefficients and command.amplitude != 0.0 and command.frequency_hz != 0.0


def modulated_sine(running: FlapCommand, elapsed_ns: int, amplitude: float, frequency_hz: float,
                   offset: float = 0.0):
    """The command a new sine request (``amplitude`` [rad], ``frequency_hz``, ``offset`` [rad])
    starts ``elapsed_ns`` after the start of the ``running`` command, or None when it would change
    nothing:

    - from anything but a running sine (a hold, a trajectory piece) the sine starts at phase 0
      (Eq. 19, the paper's scenario);
    - while a sine runs, the new sine keeps the running phase φ = phase + 2πf·elapsed (mod 2π)
      (``continued``): the phase is continuous, amplitude, offset and frequency change from then on
      (phase-continuous frequency and amplitude modulation);
    - a request equal to the running sine (same amplitude, frequency and offset) returns None: no
      new segment.
    """
    running = require_command("running", running)
    new = FlapCommand.sine(amplitude, frequency_hz, offset=offset)
    if not is_running_sine(running):
        return new
    if (new.amplitude, new.frequency_hz, new.offset) == (running.amplitude, running.frequency_hz, running.offset):
        return None
    return FlapCommand.sine(new.amplitude, new.frequency_hz, offset=new.offset,
                            phase=running.continued(elapsed_ns).phase)


@dataclass(frozen=True)
class Servo:
    """Second-order servo G(s) = ω_c² / (s² + 2ζ_cω_cs + ω_c²) (Eq. 17); ζ_c ≥ 0, ω_c > 0 [rad/s]."""

    zeta_c: float
    omega_c: float

    def __post_init__(self):
        object.__setattr__(self, "zeta_c", require_finite("zeta_c", self.zeta_c, nonnegative=True))
        object.__setattr__(self, "omega_c", require_finite("omega_c", self.omega_c, positive=True))

    def transfer_function(self) -> Tuple[Tuple[float], Tuple[float, float, float]]:
        """(numerator, denominator) polynomial coefficients in s, highest power first (Eq. 17)."""
        w = self.omega_c
        return (w * w,), (1.0, 2.0 * self.zeta_c * w, w * w)

    def poles(self) -> np.ndarray:
        """The two poles −ζ_cω_c ± ω_c√(ζ_c² − 1) (complex for ζ_c < 1)."""
        z, w = self.zeta_c, self.omega_c
        d = np.sqrt(complex(z * z - 1.0))
        return np.array([-z * w + w * d, -z * w - w * d])

    def acceleration(self, gamma_in, gamma, gamma_dot):
        """γ̈ = ω_c²(γ_in − γ) − 2ζ_cω_cγ̇ (Eq. 17 in the time domain)."""
        w = self.omega_c
        return w * w * (np.asarray(gamma_in) - gamma) - 2.0 * self.zeta_c * w * np.asarray(gamma_dot)


def require_command(field: str, value) -> FlapCommand:
    """``value`` if it is a FlapCommand, else InputError naming ``field``."""
    if not isinstance(value, FlapCommand):
        raise InputError(field, f"expected a FlapCommand, got {type(value).__name__}")
    return value


def require_servo(field: str, value) -> Servo:
    """``value`` if it is a Servo, else InputError naming ``field``."""
    if not isinstance(value, Servo):
        raise InputError(field, f"expected a Servo, got {type(value).__name__}")
    return value
