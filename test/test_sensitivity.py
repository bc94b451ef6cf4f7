"""Steady amplitude A1 (efw_ros.paper.sensitivity, Eq. 43) against the steady state of a long independent
integration (solve_ivp) of the servo (Eq. 17) driving one mode (Eq. 9, 15), and the resonance limit."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from efw_ros.core.errors import InputError
from efw_ros.paper import paper_solution as ps
from efw_ros.paper import sensitivity as sens


def integrated_steady_amplitude(wf, wr, wc, zr, zc, gim, gmax):
    """Integrate from rest until the transients have decayed below e^-30, then fit
    a·sin(ω_f t) + b·cos(ω_f t) to η over the last 4 periods; return hypot(a, b)."""
    decay = min(zr * wr, zc * wc)
    t_end = 30.0 / decay
    period = 2 * math.pi / wf
    t_end = period * math.ceil(t_end / period)

    def rhs(t, y):
        gdd = wc * wc * (gmax * math.sin(wf * t) - y[0]) - 2 * zc * wc * y[1]
        return [y[1], gdd, y[3], gim * gdd - 2 * zr * wr * y[3] - wr * wr * y[2]]

    t = np.linspace(t_end - 4 * period, t_end, 801)
    s = solve_ivp(rhs, (0.0, t_end), [0.0, 0.0, 0.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-14,
                  t_eval=t)
    assert s.success
    basis = np.column_stack([np.sin(wf * t), np.cos(wf * t)])
    (a, b), *_ = np.linalg.lstsq(basis, s.y[2], rcond=None)
    assert np.max(np.abs(basis @ [a, b] - s.y[2])) < 1e-8 * math.hypot(a, b)   # really steady
    return math.hypot(a, b)


CASES = [  # ω_f, ω_r, ω_c, ζ_r, ζ_c, Γ_r, γ_max
    (2 * math.pi, 2 * math.pi * 2.56, 6.0, 0.07, 0.5, 0.1837, math.radians(30)),   # paper, mode 1
    (2 * math.pi, 2 * math.pi, 2 * math.pi, 0.07, 0.5, 0.1837, math.radians(30)),  # double resonance
    (6.0, 4.0, 6.0, 0.2, 0.5, -0.0334, 0.3),                                       # above resonance
    (5.0, 10.0, 2.5, 0.3, 0.7, 0.05, 1.0),                                         # fast flap, slow servo
]


@pytest.mark.parametrize("wf,wr,wc,zr,zc,gim,gmax", CASES)
def test_steady_amplitude_matches_long_integration(wf, wr, wc, zr, zc, gim, gmax):
    ref = integrated_steady_amplitude(wf, wr, wc, zr, zc, gim, gmax)
    assert sens.steady_amplitude(wf, wr, wc, zr, zc, gim, gmax) == pytest.approx(ref, rel=1e-7)


@pytest.mark.parametrize("wf,wr,wc,zr,zc,gim,gmax", CASES)
def test_paper_eq43_is_the_same_amplitude_with_sign_minus_gim(wf, wr, wc, zr, zc, gim, gmax):
    a1 = ps.modal_sine_coefficients(wr, zr, gim, zc, wc, gmax, wf, fixes="printed")["A1"]
    assert abs(a1) == pytest.approx(float(sens.steady_amplitude(wf, wr, wc, zr, zc, gim, gmax)), rel=1e-12)
    assert math.copysign(1.0, a1) == -math.copysign(1.0, gim * gmax)


def test_resonance_limit_is_one_over_four_zeta_c_zeta_r():
    zr = np.array([1e-5, 1e-3, 0.07, 0.5])
    np.testing.assert_allclose(sens.resonance_amplitude(zr, 0.5), 1.0 / (4 * 0.5 * zr), rtol=1e-12)
    assert float(sens.resonance_amplitude(0.07, 0.3)) == pytest.approx(1 / (4 * 0.3 * 0.07), rel=1e-12)


def test_map_is_vectorised_over_the_two_ratios():
    q = np.array([0.5, 1.0, 1.5])
    rho = np.array([0.25, 1.0])
    m = sens.amplitude_map(q, rho, 0.07, 0.5)
    assert m.shape == (2, 3)
    for i, r in enumerate(rho):
        for j, qq in enumerate(q):
            # |A1| = q²/√((1−q²)²+(2ζ_r q)²) · 1/√((1−r²)²+(2ζ_c r)²), r = ω_f/ω_c = q·ρ
            fr = qq * r
            want = qq ** 2 / math.hypot(1 - qq ** 2, 2 * 0.07 * qq) / math.hypot(1 - fr ** 2, 2 * 0.5 * fr)
            assert m[i, j] == pytest.approx(want, rel=1e-12)


def test_undamped_resonance_is_infinite_not_an_error():
    assert math.isinf(float(sens.steady_amplitude(3.0, 3.0, 6.0, 0.0, 0.5)))


def test_bad_input_names_the_field():
    with pytest.raises(InputError) as e:
        sens.steady_amplitude(1.0, -2.0, 6.0, 0.07, 0.5)
    assert e.value.field == "omega_r"
    with pytest.raises(InputError) as e:
        sens.steady_amplitude([1.0, float("nan")], 2.0, 6.0, 0.07, 0.5)
    assert e.value.field == "omega_f"


def test_plot_sensitivity_writes_two_small_pngs(tmp_path):
    paths = sens.plot_sensitivity(tmp_path)
    assert [p.name for p in paths] == ["fig2_sensitivity.png", "fig3_sensitivity_resonance.png"]
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        assert 5_000 < len(data) < 150_000


def test_peak_over_safr_is_at_the_servo_gain_peak_not_at_one():
    # docs/errata.md E7: at ω_f = ω_r, |A1| = |G(iω_f)|/(2ζ_r), largest at ω_r/ω_c = √(1−2ζ_c²)
    zr, zc = 0.07, 0.5
    rho = np.linspace(0.05, 2.0, 39001)
    a = sens.steady_amplitude(rho, rho, 1.0, zr, zc)
    assert rho[np.argmax(a)] == pytest.approx(math.sqrt(1 - 2 * zc ** 2), abs=1e-4)
    assert a.max() == pytest.approx(1 / (2 * zr) / (2 * zc * math.sqrt(1 - zc ** 2)), rel=1e-8)
    assert a.max() / float(sens.resonance_amplitude(zr, zc)) == pytest.approx(1.1547, abs=1e-4)
