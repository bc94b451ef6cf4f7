"""FlapCommand and Servo: values, validation, and the servo response against the paper's printed
closed forms for the step (Eq. 32–33) and its steady sine amplitude/phase (Eq. 28, Table 4)."""
import math

import numpy as np
import pytest

from efw_ros.core.errors import InputError
from efw_ros.core.response import SegmentResponse
from efw_ros.core.servo import FlapCommand, Servo


def test_command_values():
    c = FlapCommand.sine(0.5, 2.0, offset=0.1, phase=0.25)
    tau = np.array([0.0, 0.1, 0.37])
    assert np.allclose(c.angle(tau), 0.1 + 0.5 * np.sin(4 * math.pi * tau + 0.25), rtol=0, atol=1e-15)
    assert np.allclose(c.rate(tau), 0.5 * 4 * math.pi * np.cos(4 * math.pi * tau + 0.25), rtol=0, atol=1e-13)
    h = FlapCommand.hold(0.2)
    assert h == FlapCommand(offset=0.2) and h.is_constant and h.constant_value == 0.2
    assert np.all(h.angle(tau) == 0.2) and np.all(h.rate(tau) == 0.0)
    f0 = FlapCommand(offset=0.1, amplitude=0.2, frequency_hz=0.0, phase=0.3)
    assert f0.is_constant and f0.constant_value == pytest.approx(0.1 + 0.2 * math.sin(0.3), abs=1e-16)
    assert c.omega == pytest.approx(4 * math.pi)


def test_polynomial_values_and_derivatives_at_one_instant():
    """angle, rate and acceleration of a polynomial piece (plus a sine) at one instant — the
    scalar path — against the exact derivatives written out, and equal, bit for bit, to the
    array path at the same instant."""
    c = (0.1, -0.7, 3.0, 25.0, -180.0, 900.0)                  # offset, c_1..c_5
    cmd = FlapCommand(offset=c[0], amplitude=0.05, frequency_hz=3.0, phase=0.2, coefficients=c[1:])
    w = 6 * math.pi
    for tau in (0.0, 0.0123, 0.05, 0.8):
        exact = (sum(c[k] * tau ** k for k in range(6)) + 0.05 * math.sin(w * tau + 0.2),
                 sum(k * c[k] * tau ** (k - 1) for k in range(1, 6)) + 0.05 * w * math.cos(w * tau + 0.2),
                 sum(k * (k - 1) * c[k] * tau ** (k - 2) for k in range(2, 6)) - 0.05 * w * w * math.sin(w * tau + 0.2))
        for f, want in zip((cmd.angle, cmd.rate, cmd.acceleration), exact):
            one = f(tau)
            assert one == pytest.approx(want, rel=1e-13, abs=1e-13)
            assert one == f(np.array([tau]))[0]
    line = FlapCommand.polynomial([0.2, 1.5])                 # derivatives beyond the degree: 0
    assert line.acceleration(0.3) == 0.0 and line.rate(0.3) == 1.5


@pytest.mark.parametrize("elapsed", [0, 1, 250_000_000, 123_456_789_012, -3_700_000_001, 86_400_000_000_123])
def test_continued_command_is_the_original_at_shifted_times(elapsed):
    """γ_in of cmd.continued(Δ) at τ equals the original sine written out at τ + Δ."""
    cmd = FlapCommand.sine(0.3, 7.25, offset=0.1, phase=-0.4)
    new = cmd.continued(elapsed)
    tau = np.linspace(0.0, 1.0, 101)
    ref = 0.1 + 0.3 * np.sin(2 * np.pi * 7.25 * (tau + elapsed * 1e-9) - 0.4)
    # float64 τ + Δ in the reference itself carries ~eps·2πf·Δ: 1e-9 at a day
    np.testing.assert_allclose(new.angle(tau), ref, rtol=0, atol=1e-11 + 2e-16 * 2 * np.pi * 7.25 * abs(elapsed) * 1e-9)
    assert 0.0 <= new.phase < 2 * np.pi
    assert (new.offset, new.amplitude, new.frequency_hz) == (0.1, 0.3, 7.25)
    for const in (FlapCommand.hold(0.2), FlapCommand(offset=0.1, amplitude=0.2, frequency_hz=0.0, phase=0.3)):
        assert const.continued(elapsed) is const
    with pytest.raises(InputError) as exc:
        cmd.continued(1.5e9)
    assert exc.value.field == "elapsed_ns"


@pytest.mark.parametrize("kwargs, field", [
    (dict(offset=math.nan), "offset"),
    (dict(amplitude=-0.1), "amplitude"),
    (dict(amplitude=math.inf), "amplitude"),
    (dict(frequency_hz=-1.0), "frequency_hz"),
    (dict(frequency_hz=math.nan), "frequency_hz"),
    (dict(phase=math.inf), "phase"),
    (dict(offset="up"), "offset"),
])
def test_command_validation(kwargs, field):
    with pytest.raises(InputError) as exc:
        FlapCommand(**kwargs)
    assert exc.value.field == field


def test_hold_and_sine_validation():
    with pytest.raises(InputError) as exc:
        FlapCommand.hold(math.nan)
    assert exc.value.field == "angle"
    with pytest.raises(InputError) as exc:
        FlapCommand.sine(0.1, -2.0)
    assert exc.value.field == "frequency_hz"


@pytest.mark.parametrize("kwargs, field", [
    (dict(zeta_c=-0.1, omega_c=6.0), "zeta_c"),
    (dict(zeta_c=math.nan, omega_c=6.0), "zeta_c"),
    (dict(zeta_c=0.5, omega_c=0.0), "omega_c"),
    (dict(zeta_c=0.5, omega_c=-6.0), "omega_c"),
    (dict(zeta_c=0.5, omega_c=math.inf), "omega_c"),
])
def test_servo_validation(kwargs, field):
    with pytest.raises(InputError) as exc:
        Servo(**kwargs)
    assert exc.value.field == field


def test_servo_transfer_function_and_poles():
    s = Servo(0.5, 6.0)
    num, den = s.transfer_function()
    assert num == (36.0,) and den == (1.0, 6.0, 36.0)
    assert np.allclose(sorted(s.poles(), key=lambda p: p.imag), sorted(np.roots(den), key=lambda p: p.imag), atol=1e-12)
    assert np.allclose(sorted(Servo(2.0, 3.0).poles().real), sorted(np.roots(Servo(2.0, 3.0).transfer_function()[1]).real))
    assert s.acceleration(0.2, 0.1, 1.0) == pytest.approx(36 * 0.1 - 6.0)


def test_step_response_matches_paper_eq32():
    """Eq. 32–33 from rest: γ = γ_stop − e^{−ζω τ} B11 sin(ω_dc τ + ψ11), B11 = Δ/√(1−ζ²), ψ11 = atan(√(1−ζ²)/ζ)."""
    zc, wc, stop = 0.5, 6.0, math.radians(5)
    tau = np.linspace(0, 3.0, 301)
    y = SegmentResponse(Servo(zc, wc), FlapCommand.hold(stop), 0.0, 0.0, [16.0], 0.07, [0.18]).evaluate(tau)
    wd = wc * math.sqrt(1 - zc * zc)
    B11 = stop / math.sqrt(1 - zc * zc)
    psi11 = math.atan(math.sqrt(1 - zc * zc) / zc)
    assert B11 == pytest.approx(0.1008, abs=5e-5) and psi11 == pytest.approx(1.0472, abs=5e-5)  # Table 4
    expected = stop - np.exp(-zc * wc * tau) * B11 * np.sin(wd * tau + psi11)
    assert np.abs(y[0] - expected).max() < 1e-14


def test_sine_steady_state_matches_table4():
    """Table 3 servo and command: γ → A11 sin(ω_f t + φ11) with A11 = 0.4979, φ11 = −1.6628 (Table 4)."""
    cmd = FlapCommand.sine(math.radians(30), 1.0)
    tau = np.linspace(20.0, 21.0, 1001)   # e^{-3·20}: the transient is gone
    y = SegmentResponse(Servo(0.5, 6.0), cmd, 0.0, 0.0, [16.0], 0.07, [0.18]).evaluate(tau)[0]
    basis = np.vstack([np.sin(2 * math.pi * tau), np.cos(2 * math.pi * tau)]).T
    (a, b), *_ = np.linalg.lstsq(basis, y, rcond=None)
    A11, phi11 = math.hypot(a, b), math.atan2(b, a)
    assert A11 == pytest.approx(0.4979, abs=5e-5)
    assert phi11 - 2 * math.pi * round((phi11 + 1.6628) / (2 * math.pi)) == pytest.approx(-1.6628, abs=5e-5)
    # exact steady amplitude |G(iω_f)|·γ_max
    r = 2 * math.pi / 6.0
    assert A11 == pytest.approx(math.radians(30) / math.hypot(1 - r * r, 2 * 0.5 * r), rel=1e-12)
