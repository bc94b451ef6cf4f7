"""The paper's printed closed forms (efw_ros.paper.paper_solution) against Table 4 and against an
independent numerical integration (solve_ivp, DOP853, rtol 1e-12) of Eq. 9/15/17."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from efw_ros.core.errors import InputError
from efw_ros.paper import paper_solution as ps

# Table 3 and the first three modes of Table 1 / Table 2
WC, ZC, WF, GMAX, TG, GG, ZR = 6.0, 0.5, 2 * math.pi, math.radians(30), 4.2, math.radians(5), 0.07
WR = 2 * math.pi * np.array([2.56, 6.81, 16.57])
GIM = np.array([0.1837, -0.0334, -0.0178])


def integrate(t, u, y0, wr=WR, gim=GIM, zr=ZR, zc=ZC, wc=WC):
    """Servo γ'' + 2ζ_cω_cγ' + ω_c²γ = ω_c²u(t) driving η_r'' + 2ζ_rω_rη_r' + ω_r²η_r = Γ_rγ''.
    Returns γ, γ̇, γ̈, η (len(t), n) on t and the state at t[-1]; y0 = [γ, γ̇, η..., η̇...] at t[0]."""
    wr, gim = np.atleast_1d(np.asarray(wr, float)), np.atleast_1d(np.asarray(gim, float))
    n = wr.size

    def rhs(tt, y):
        gdd = wc * wc * (u(tt) - y[0]) - 2 * zc * wc * y[1]
        return np.concatenate([[y[1], gdd], y[2 + n:], gim * gdd - 2 * zr * wr * y[2 + n:] - wr * wr * y[2:2 + n]])

    s = solve_ivp(rhs, (t[0], t[-1]), np.asarray(y0, float), method="DOP853", rtol=1e-12, atol=1e-15, t_eval=t)
    assert s.success
    gdd = wc * wc * (np.array([u(x) for x in t]) - s.y[0]) - 2 * zc * wc * s.y[1]
    return s.y[0], s.y[1], gdd, s.y[2:2 + n].T, s.y[:, -1]


def sine_input(t):
    return GMAX * math.sin(WF * t)


def rel(x, ref):
    return float(np.max(np.abs(x - ref)) / np.max(np.abs(ref)))


def paper_chaining_reference(t):
    """The paper's Eq. 56–57 chaining integrated: sine from rest; at t_glide the servo restarted
    from rest at γ = 0 with input γ_glide; η, η̇ carried over."""
    a = np.append(t[t < TG], TG)
    sol_a = integrate(a, sine_input, np.zeros(2 + 2 * WR.size))
    y0 = np.concatenate([[0.0, 0.0], sol_a[4][2:]])
    sol_b = integrate(t[t >= TG], lambda x: GG, y0)
    return [np.concatenate([p[:-1], q]) for p, q in zip(sol_a[:4], sol_b[:4])]


def test_table4_reproduced_to_four_decimals():
    got = ps.table4()
    paper = {"A21": 0.4958, "A22": 0.6020, "phi22": 0.9675, "A11": 0.4979, "phi11": -1.6628,
             "B11": 0.1008, "psi11": 1.0472}
    for key, value in paper.items():
        assert got[key] == pytest.approx(value, abs=5e-5), key


def test_printed_eq27_gives_principal_value_not_table4():
    printed = ps.table4(fixes="printed")["phi11"]
    assert printed == pytest.approx(1.4788, abs=5e-5)
    assert printed - math.pi == pytest.approx(-1.6628, abs=5e-5)


def test_corrected_sine_phase_matches_integration():
    t = np.linspace(0.0, TG, 1501)
    g, gd, gdd, eta, _ = integrate(t, sine_input, np.zeros(8))
    p = ps.paper_scenario(t[:-1], WR, ZR, GIM, fixes="corrected")
    assert rel(p.gamma, g[:-1]) < 1e-10
    assert rel(p.gamma_dot, gd[:-1]) < 1e-10
    assert rel(p.gamma_ddot, gdd[:-1]) < 1e-10
    for m in range(3):
        assert rel(p.eta[:, m], eta[:-1, m]) < 1e-8


def test_corrected_glide_matches_integration_of_the_paper_chaining():
    t = np.linspace(0.0, 10.0, 2001)
    g, gd, gdd, eta = paper_chaining_reference(t)
    p = ps.paper_scenario(t, WR, ZR, GIM, fixes="corrected", restart="table4")
    assert rel(p.gamma, g) < 1e-10
    assert rel(p.gamma_ddot, gdd) < 1e-10
    for m in range(3):
        assert rel(p.eta[:, m], eta[:, m]) < 1e-8
    # and the paper's Table 4 restart really restarts: γ = 0, γ̇ = 0 just after the switch
    assert p.gamma[t >= TG][0] == pytest.approx(0.0, abs=1e-15)
    assert p.gamma_dot[t >= TG][0] == pytest.approx(0.0, abs=1e-12)


def test_eq30_restart_keeps_gamma_but_zeroes_gamma_dot():
    t = np.array([TG - 1e-9, TG])
    p = ps.paper_scenario(t, WR, ZR, GIM, fixes="corrected", restart="eq30")
    assert p.gamma[1] == pytest.approx(p.gamma[0], abs=1e-8)
    assert p.gamma[0] == pytest.approx(-0.19671, abs=1e-5)   # γ(4.2 s) of the exact sine phase
    assert abs(p.gamma_dot[0]) > 2.8 and p.gamma_dot[1] == pytest.approx(0.0, abs=1e-12)


# Each erratum, left as printed with all others fixed, is wrong by more than `floor` against the
# integration; with all fixed the same case is exact. Scenario cases use the paper's chaining.
SCENARIO_ERRATA = [  # (fix, mode index, min relative error of η over 0..10 s)
    ("quadrants", 0, 1.0),          # Eq. 27: φ11 in the wrong quadrant flips the steady γ
    ("eq38_decay", 0, 0.1),
    ("eq42_sqrt", 0, 1e-3),
    ("eq44_sqrt_first", 0, 0.03),
    ("eq44_sqrt_third", 0, 0.01),
    ("eq51_eta_dot", 0, 0.1),
]


@pytest.fixture(scope="module")
def scenario_reference():
    t = np.linspace(0.0, 10.0, 2001)
    return t, paper_chaining_reference(t)[3]


@pytest.mark.parametrize("fix,mode,floor", SCENARIO_ERRATA)
def test_each_scenario_erratum_is_a_real_error(scenario_reference, fix, mode, floor):
    t, eta = scenario_reference
    wrong = ps.paper_scenario(t, WR, ZR, GIM, fixes=set(ps.FIXES) - {fix})
    right = ps.paper_scenario(t, WR, ZR, GIM, fixes="corrected")
    assert rel(wrong.eta[:, mode], eta[:, mode]) > floor
    assert rel(right.eta[:, mode], eta[:, mode]) < 1e-8


SEGMENT_ERRATA = [  # errata silent in the scenario: (fix, kind, wf, wc, zc, wr, eta0, eta_dot0)
    ("quadrants", "sine", 2.0, 6.0, 0.5, 16.0, 0.0, 0.0),          # Eq. 26: (ω_f/ω_c)² < 1 − 2ζ_c²
    ("quadrants", "sine", 2 * math.pi, 6.0, 0.8, 16.0, 0.0, 0.0),  # Eq. 36: ζ_c > 1/√2
    ("quadrants", "sine", 2 * math.pi, 20.0, 0.5, math.pi, 0.0, 0.0),  # Eq. 45: ω_f > ω_r
    ("quadrants", "sine", 4.0, 10.0, 0.65, 4.2, 0.0, 0.0),         # Eq. 44, third term
    ("quadrants", "glide", None, 6.0, 0.5, 3.0, 0.0, 0.0),         # Eq. 54: ω_r/ω_c small
    ("quadrants", "glide", None, 6.0, 0.8, 16.0, 0.0, 0.0),        # Eq. 48: ζ_c > 1/√2
    ("eq41_eta_dot", "sine", 2 * math.pi, 6.0, 0.5, 16.0, 0.01, 0.0),
    ("eq51_eta_dot", "glide", None, 6.0, 0.5, 16.0, 0.0, 0.1),
]


@pytest.mark.parametrize("fix,kind,wf,wc,zc,wr,e0,v0", SEGMENT_ERRATA)
def test_each_segment_erratum_is_a_real_error(fix, kind, wf, wc, zc, wr, e0, v0):
    t = np.linspace(0.0, 4.0, 801)
    gim, dg = 0.18, math.radians(5)
    if kind == "sine":
        u = lambda x: GMAX * math.sin(wf * x)  # noqa: E731
        f = lambda fx: ps.modal_sine(t, wr, ZR, gim, zc, wc, GMAX, wf, e0, v0, fixes=fx)  # noqa: E731
    else:
        u = lambda x: dg  # noqa: E731
        f = lambda fx: ps.modal_glide(t, wr, ZR, gim, zc, wc, dg, e0, v0, fixes=fx)  # noqa: E731
    eta = integrate(t, u, [0.0, 0.0, e0, v0], wr=[wr], gim=[gim], zc=zc, wc=wc)[3][:, 0]
    assert rel(f(set(ps.FIXES) - {fix}), eta) > 0.02
    assert rel(f("corrected"), eta) < 1e-8


def test_printed_servo_stop_and_eq36_acceleration_are_right_for_small_zeta_c():
    # Eq. 32/33 and Eq. 47/48 as printed (ζ_c = 0.5 < 1/√2): γ, γ̈ of a step from rest are exact.
    t = np.linspace(0.0, 3.0, 601)
    g, _, gdd, _, _ = integrate(t, lambda x: GG, np.zeros(8))
    assert rel(ps.servo_stop(t, GG, GG, WC, ZC, fixes="printed"), g) < 1e-10
    assert rel(ps.servo_stop(t, GG, GG, WC, ZC, fixes="printed", order=2), gdd) < 1e-10


def test_bad_input_names_the_field():
    with pytest.raises(InputError) as e:
        ps.table4(fixes=["eq99"])
    assert e.value.field == "fixes"
    with pytest.raises(InputError) as e:
        ps.servo_sine_coefficients(WF, WC, 1.0, GMAX)
    assert e.value.field == "zeta_c"
    with pytest.raises(InputError) as e:
        ps.paper_scenario([0.0], WR, ZR, GIM, restart="exact")
    assert e.value.field == "restart"
    with pytest.raises(InputError) as e:
        ps.modal_sine(0.0, -1.0, ZR, 0.1, ZC, WC, GMAX, WF)
    assert e.value.field == "omega_r"


class _Modes:  # the three Table 1/2 modes as a minimal modal model (omega, zeta, gim)
    omega, zeta, gim = WR, np.full(3, ZR), GIM


def exact_chaining_reference(t):
    """Sine from rest, then at t_glide the hold command γ_glide with the full state carried over."""
    a = np.append(t[t < TG], TG)
    sol_a = integrate(a, sine_input, np.zeros(8))
    sol_b = integrate(t[t >= TG], lambda x: GG, sol_a[4])
    return [np.concatenate([p[:-1], q]) for p, q in zip(sol_a[:4], sol_b[:4])]


def test_glide_restart_compares_the_exact_chaining_with_the_papers_restarts(tmp_path):
    res = ps.glide_restart(_Modes, t_end=7.0, dt=5e-3)
    g, gd, gdd, eta = exact_chaining_reference(res.t)
    assert rel(res.exact.gamma, g) < 1e-10 and rel(res.exact.gamma_ddot, gdd) < 1e-10
    assert rel(res.exact.eta[:, 0], eta[:, 0]) < 1e-8
    assert res.exact.gamma_dot[np.argmax(res.t >= TG)] == pytest.approx(2.8738, abs=1e-4)   # kept, not reset
    ref = paper_chaining_reference(res.t)
    assert rel(res.paper["table4"].eta[:, 0], ref[3][:, 0]) < 1e-8
    after = res.t >= TG
    d = np.max(np.abs(ref[3][after, 0] - eta[after, 0]))
    got = res.differences("table4")["eta_1"]
    assert got[0] == pytest.approx(d, rel=1e-6)
    assert got[1] == pytest.approx(d / np.max(np.abs(eta[after, 0])), rel=1e-6)
    assert got[1] > 0.5            # the restart is not a small correction (docs/errata.md §3)
    p = ps.plot_glide_restart(res, tmp_path / "g.png")
    assert p.read_bytes()[:4] == b"\x89PNG" and 5_000 < p.stat().st_size < 150_000
