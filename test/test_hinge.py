"""Hinge loads (efw_ros.core.hinge, docs/dynamics.md §12): the modal constants against analytic masses and
CalculiX, the wrench against the momentum rate of the published point cloud and against the
full-order FE transient, the rigid limit, the steady-sine sizing against long DOP853 transients,
and the time-series numbers."""
import dataclasses as dc
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from efw_ros.core import calculix, calculix_results
from efw_ros.core.errors import InputError
from efw_ros.core.fem import solve_modes
from efw_ros.core.hinge import COMPONENTS, HingeLoads, hinge_numbers, hinge_power, sine_sizing
from efw_ros.core.hinge_verification import ROWS, full_order_hinge_check
from efw_ros.core.kinematics import deformed_wing
from efw_ros.core.modal_model import ModalModel
from efw_ros.core.model_sources import load_modal_model, modal_model_for
from efw_ros.core.scenario import load_scenario
from efw_ros.core.servo import Servo
from efw_ros.core.wing_config import Material, Mesh, load_wing_config

ROOT = Path(__file__).resolve().parents[1]
C, L, T, RHO, R_ROD = 0.300, 0.500, 0.001, 2710.0, 0.002      # the paper's wing (Section 5.3)
M_PLATE, M_ROD = RHO * C * L * T, RHO * math.pi * R_ROD ** 2 * L


@pytest.fixture(scope="module")
def cfg():
    return load_wing_config(ROOT / "config" / "rrs_wing.yaml")


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(ROOT / "config" / "scenario_paper.yaml")


@pytest.fixture(scope="module")
def model(cfg):
    return solve_modes(cfg)


@pytest.fixture(scope="module")
def ccx_model(cfg, tmp_path_factory):
    deck = calculix.write_frequency_deck(cfg, tmp_path_factory.mktemp("ccx_hinge") / "rrs.inp", n_modes=10)
    return calculix_results.read_frequency_result(calculix.run_ccx(deck)).truncated(10)


# -- the modal constants ------------------------------------------------------------------------------
def test_fem_rigid_constants_are_the_analytic_integrals(model):
    """S_y = ∫y dm = m L/2 and P_xy = ∫xy dm = m_plate (c/2)(L/2) (the rod lies on x = 0): the
    consistent mass matrix integrates the rigid fields exactly."""
    assert model.static_moment == pytest.approx((M_PLATE + M_ROD) * L / 2, rel=1e-12)
    assert model.product_xy == pytest.approx(M_PLATE * C * L / 4, rel=1e-12)
    assert model.participation_z.shape == model.participation_ry.shape == (10,)


def _aligned_sign(a_shapes, b_shapes):
    s = np.sign(np.sum(a_shapes * b_shapes, axis=1))
    s[s == 0] = 1.0
    return s


def test_calculix_constants_agree_with_fem(model, ccx_model):
    """CalculiX's Z-COMPONENT / Y-ROTATION participation factors and EMAS masses against the FE
    constants (S8R shells with rotary inertia vs Kirchhoff BFS: frequencies differ up to 1.3 %)."""
    assert ccx_model.static_moment == pytest.approx(model.static_moment, rel=1e-5)
    assert ccx_model.product_xy == pytest.approx(model.product_xy, rel=1e-5)
    s = _aligned_sign(model.shapes, ccx_model.shapes)
    for name in ("gim", "participation_z", "participation_ry"):
        ours, ccx = getattr(model, name), s * getattr(ccx_model, name)
        scale = np.abs(ours).max()
        assert np.abs(ours - ccx).max() / scale < 0.02, (name, ours, ccx)
        assert abs(ours[0] - ccx[0]) / abs(ours[0]) < 3e-3                 # mode 1: 0.1 %
    assert HingeLoads.from_model(ccx_model).available == COMPONENTS


def test_npz_round_trip_old_files_and_stale_cache(model, cfg, tmp_path, monkeypatch):
    p = model.save(tmp_path / "m.npz")
    back = ModalModel.load(p)
    for name in ("participation_z", "participation_ry"):
        np.testing.assert_array_equal(getattr(back, name), getattr(model, name))
    assert (back.static_moment, back.product_xy) == (model.static_moment, model.product_xy)
    # a file written before the hinge constants existed: still loads, the constants flagged missing
    with np.load(p) as z:
        old = {k: z[k] for k in z.files if k not in ("static_moment", "product_xy", "participation_z", "participation_ry")}
    np.savez(tmp_path / "old.npz", **old)
    o = load_modal_model(tmp_path / "old.npz")
    assert o.participation_z is None and math.isnan(o.static_moment)
    loads = HingeLoads.from_model(o)
    assert loads.available == ("force_x", "torque_x")
    w = loads.wrench(0.1, 1.0, 2.0, np.full(10, 1e-3), np.zeros(10))
    assert np.isfinite(w[[0, 3]]).all() and np.isnan(w[[1, 2, 4, 5]]).all()
    with pytest.raises(InputError) as exc:
        loads.require("force_z")
    assert exc.value.field == "static_moment"
    # the same old file as the FEM cache of this config: recomputed with the constants
    small = dc.replace(cfg, mesh=Mesh(span_elements=6, chord_elements=4), modes=dc.replace(cfg.modes, count=3))
    fresh = solve_modes(small)
    with np.load(fresh.save(tmp_path / "f.npz")) as z:
        stale = {k: z[k] for k in z.files if k != "participation_z"}
    cache = tmp_path / "cache"
    cache.mkdir()
    np.savez(cache / f"modes_{small.digest()}.npz", **stale)
    got = modal_model_for(small, cache_dir=cache)
    np.testing.assert_allclose(got.participation_z, fresh.participation_z, rtol=1e-10)
    assert ModalModel.load(cache / f"modes_{small.digest()}.npz").participation_z is not None


def test_table_models(tmp_path):
    """The paper's tables (no I_xx): only F_x is known; with inertia_hinge_kg_m2, M_h too."""
    paper = load_modal_model(ROOT / "config" / "paper_modes.yaml")
    assert HingeLoads.from_model(paper).available == ("force_x",)
    with pytest.raises(InputError) as exc:
        HingeLoads.from_model(paper).require()
    assert exc.value.field == "inertia_hinge"
    (tmp_path / "t.yaml").write_text("frequencies_hz: [2.0, 7.0]\ngim_kg_m: [0.18, -0.03]\ndamping: 0.05\n"
                                     "inertia_hinge_kg_m2: 0.035\n")
    t = HingeLoads.from_model(load_modal_model(tmp_path / "t.yaml"))
    assert t.available == ("force_x", "torque_x")
    eta, eta_dot, gdd = np.array([0.01, -0.002]), np.array([0.1, 0.3]), 4.0
    om, z = 2 * math.pi * np.array([2.0, 7.0]), 0.05
    eta_ddot = np.array([0.18, -0.03]) * gdd - 2 * z * om * eta_dot - om ** 2 * eta      # Eq. 15
    assert t.moment(gdd, eta, eta_dot) == pytest.approx(0.035 * gdd - np.array([0.18, -0.03]) @ eta_ddot, rel=1e-13)
    assert t.wrench(0.3, 1.0, gdd, eta, eta_dot)[3] == pytest.approx(t.moment(gdd, eta, eta_dot), rel=1e-13)


# -- the wrench against independent computations --------------------------------------------------------
def _lumped_masses(cfg, model):
    """Trapezoidal tributary masses of the plate at the nodes plus the rod on the leading-edge nodes."""
    ns, nc = model.grid
    wx = np.full(nc + 1, C / nc)
    wx[[0, -1]] /= 2
    wy = np.full(ns + 1, L / ns)
    wy[[0, -1]] /= 2
    m = RHO * T * np.outer(wy, wx).ravel()
    m[::nc + 1] += RHO * math.pi * R_ROD ** 2 * wy
    return m


def test_wrench_is_the_momentum_rate_of_the_published_cloud(cfg, model, scenario):
    """F = Σ m_i p̈_i and M = Σ m_i p_i × p̈_i of the node positions that wing/points publishes
    (kinematics.deformed_wing in wing_hinge: the exact rotation of the deflected wing), lumped
    masses, p̈ by 5-point differences (h = 1 ms) over the paper scenario. This checks every sign
    and the frame independently of the derivation. The rigid parts agree to the differencing
    error (M_x: 8e-4, the trapezoidal ∫y² dm), the elastic ones to the lumping plus what the
    first-order wrench leaves out: in M_x the quadratic terms γ̈∫w²dm + 2γ̇∫wẇdm (0.7 % here)."""
    m = _lumped_masses(cfg, model)
    assert m.sum() == pytest.approx(model.total_mass, rel=1e-12)
    tl = scenario.timeline(model)
    h = 1_000_000
    ts = np.arange(50, 10000, 37, dtype=np.int64) * 1_000_000
    ts = ts[np.abs(ts - 4_200_000_000) > 3 * h]                   # the 5 points within one segment
    stencil = np.array([-2, -1, 0, 1, 2]) * h
    st = tl.state((ts[:, None] + stencil[None, :]).ravel())
    loads = HingeLoads.from_model(model)
    rigid = HingeLoads(omega=model.omega, zeta=model.zeta, gim=0 * model.gim, inertia_hinge=model.inertia_hinge,
                       static_moment=model.static_moment, product_xy=model.product_xy,
                       participation_z=0 * model.gim, participation_ry=0 * model.gim)
    s0 = tl.state(ts)
    for lo, eta, tol in ((rigid, 0 * st.eta, [1e-8, 1e-8, 1e-3, 1e-8, 1e-8]), (loads, st.eta, [1e-3, 1e-3, 1e-2, 2e-3, 1e-3])):
        p, _ = deformed_wing(model.nodes, model.shapes, eta, st.gamma)
        p = p.reshape(len(ts), 5, -1, 3)
        pdd = (-p[:, 4] + 16 * p[:, 3] - 30 * p[:, 2] + 16 * p[:, 1] - p[:, 0]) / (12 * 1e-6)
        ref = np.vstack([np.einsum("i,tij->jt", m, pdd), np.einsum("i,tij->jt", m, np.cross(p[:, 2], pdd))])
        e0 = 0 * s0.eta if lo is rigid else s0.eta
        got = lo.wrench(s0.gamma, s0.gamma_dot, s0.gamma_ddot, e0, 0 * e0 if lo is rigid else s0.eta_dot)
        peak = np.abs(ref).max(axis=1)
        assert np.abs(got[0]).max() == 0.0 and peak[0] < 1e-9                 # no motion along x
        rel = np.abs(got - ref).max(axis=1)[1:] / peak[1:]
        assert np.all(rel < tol), rel
    # one instant: the cheap scalar path equals the array path
    i = 40
    one = loads.wrench(float(s0.gamma[i]), float(s0.gamma_dot[i]), float(s0.gamma_ddot[i]), s0.eta[:, i], s0.eta_dot[:, i])
    np.testing.assert_allclose(one, got[:, i], rtol=1e-13, atol=1e-15)
    assert loads.moment(s0.gamma_ddot[i], s0.eta[:, i], s0.eta_dot[:, i]) == pytest.approx(one[3], rel=1e-12)


def test_hinge_loads_match_the_full_order_fe_transient(cfg):
    """The paper's mesh (1659 DOF) and scenario, Rayleigh damping ζ = 0.07 at modes 1 and 10
    (the modal side uses the ζ_r it gives), Newmark dt = 1 ms, 0-10 s: M_h within 0.02 % of its
    peak (the issue asks 1 %). F_Z is limited by the 10-mode truncation of ∫φ dm (0.13 %)."""
    c = full_order_hinge_check(cfg, damping="rayleigh", dt=1e-3)
    rel = dict(zip(ROWS, c.relative_difference))
    assert c.n_dof == 1659 and c.t[-1] == pytest.approx(10.0)
    assert rel["torque_x"] < 1e-3, rel
    assert rel["force_y"] < 1e-3 and rel["torque_y"] < 1e-3 and rel["torque_z"] < 1e-3, rel
    assert rel["force_z"] < 3e-3, rel
    # the elastic wing needs more torque than the rigid estimate in this scenario
    assert 0.9 < c.peak[2] < 1.0 and 0.69 < np.abs(c.rigid_moment).max() < 0.70


@pytest.mark.parametrize("damping, tol", [("modal", 1e-3), ("none", 1e-2)])
def test_full_order_check_model_damping_and_undamped_coarse_mesh(cfg, damping, tol):
    """10 x 6 elements (305 DOF; dense damping matrix): the model's own modal damping ζ = 0.07 on
    every mode of the full model, and no damping on either side."""
    coarse = dc.replace(cfg, mesh=Mesh(span_elements=10, chord_elements=6))
    c = full_order_hinge_check(coarse, damping=damping, dt=1e-3)
    assert c.n_dof == 305
    assert c.relative_difference[ROWS.index("torque_x")] < tol, c.relative_difference
    np.testing.assert_array_equal(c.zeta, 0.07 if damping == "modal" else 0.0)


def test_rigid_limit_stiff_wing(cfg, scenario):
    """E and G × 1e6 (f1 = 2.56 kHz): M_h → I_xx γ̈ (to 1e-6 of the peak) except within a few
    1/(ζω_1) ≈ 1 ms after a command change. There the elastic wing cannot follow at once: at the
    start the jerk jumps (γ⃛ = ω_c²AΩ from rest), at the glide command γ̈ jumps by ω_c²Δγ_in and
    M_h by only (I_xx − ΣΓ_r²)Δγ̈ (η, η̇ are continuous); 50 ms later M_h is I_xx γ̈ again."""
    mat = cfg.material
    stiff_cfg = dc.replace(cfg, material=Material(youngs_modulus=mat.youngs_modulus * 1e6,
                                                  shear_modulus=mat.shear_modulus * 1e6, density=mat.density))
    stiff = solve_modes(stiff_cfg)
    assert stiff.frequencies_hz[0] == pytest.approx(2564, rel=1e-3)
    tl = scenario.timeline(stiff)
    t_ns = np.arange(0, 1_000_001, 1) * 10_000                     # 10 µs
    st = tl.state(t_ns)
    loads = HingeLoads.from_model(stiff)
    mh, rig = loads.moment(st.gamma_ddot, st.eta, st.eta_dot), loads.rigid_moment(st.gamma_ddot)
    peak = np.abs(rig).max()
    away = ((t_ns > 50_000_000) & (t_ns < 4_200_000_000)) | (t_ns > 4_250_000_000)
    assert np.abs(mh - rig)[away].max() / peak < 1e-6
    # the jump at 4.2 s: left limit from the sine segment, right limit from the hold
    seg0 = tl.segments[0].response
    left = seg0.evaluate(np.array([4.2]))[:, 0]
    n = stiff.n_modes
    mh_left = loads.moment(left[2], left[3:3 + n], left[3 + n:])
    s = tl.state(4_200_000_000)
    jump_gdd = s.gamma_ddot - left[2]
    assert abs(jump_gdd) > 10.0
    assert loads.moment(s.gamma_ddot, s.eta, s.eta_dot) - mh_left == pytest.approx(
        (stiff.inertia_hinge - np.sum(stiff.gim ** 2)) * jump_gdd, rel=1e-6, abs=1e-12)
    # the sizing numbers of the stiff wing are the rigid ones
    sz = sine_sizing(stiff, Servo(0.5, 6.0), [math.radians(30)], [0.5, 1.0, 3.0])
    np.testing.assert_allclose(sz.peak_moment, sz.rigid_peak_moment, rtol=1e-5)
    np.testing.assert_allclose(sz.peak_power, sz.rigid_peak_power, rtol=1e-5)


# -- steady-state sizing --------------------------------------------------------------------------
def _steady_reference(model, servo, amplitude, f, cycles_settle):
    """Servo + modes from rest under A sin(2πft) by DOP853 (rtol 1e-11); M_h = I γ̈ − Σ Γ η̈ over the
    last two cycles: (peak |M_h|, peak |M_h γ̇|, mean M_h γ̇, peak |I γ̈|, peak |I γ̈ γ̇|, amplitude γ)."""
    om, z, g, inertia = model.omega, model.zeta, model.gim, model.inertia_hinge
    wc, zc, w = servo.omega_c, servo.zeta_c, 2 * math.pi * f
    n = om.shape[0]

    def accel(t, x):
        gdd = wc * wc * (amplitude * np.sin(w * t) - x[0]) - 2 * zc * wc * x[1]
        col = (slice(None),) + (None,) * (np.ndim(x) - 1)
        return gdd, g[col] * gdd - (2 * z * om)[col] * x[2 + n:] - (om ** 2)[col] * x[2:2 + n]

    def rhs(t, x):
        gdd, edd = accel(t, x)
        return np.concatenate([[x[1], gdd], x[2 + n:], edd])

    period = 1.0 / f
    t1 = cycles_settle * period
    tt = np.linspace(t1 - 2 * period, t1, 4001)
    sol = solve_ivp(rhs, (0, t1), np.zeros(2 + 2 * n), method="DOP853", rtol=1e-11, atol=1e-14, t_eval=tt)
    gdd, edd = accel(tt, sol.y)
    mh = inertia * gdd - g @ edd
    p = mh * sol.y[1]
    mean = np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(tt)) / (2 * period)
    return (np.abs(mh).max(), np.abs(p).max(), mean, inertia * np.abs(gdd).max(),
            np.abs(inertia * gdd * sol.y[1]).max(), np.abs(sol.y[0]).max())


@pytest.mark.parametrize("f, cycles", [(0.5, 14), (1.0, 25), (2.0, 50)])
def test_sine_sizing_matches_the_last_cycles_of_a_long_transient(model, f, cycles):
    m4 = model.truncated(4)
    servo = Servo(0.5, 6.0)
    a = math.radians(30)
    sz = sine_sizing(m4, servo, [math.radians(10), a], [f])
    ref = _steady_reference(m4, servo, a, f, cycles)
    got = (sz.peak_moment[1, 0], sz.peak_power[1, 0], sz.mean_power[1, 0], sz.rigid_peak_moment[1, 0],
           sz.rigid_peak_power[1, 0], sz.gamma_amplitude[1, 0])
    # sampled peaks (4000 points per 2 cycles) are low by at most 1 − cos(π/2000) ≈ 1.2e-6
    np.testing.assert_allclose(got, ref, rtol=3e-6, atol=1e-9 * ref[1])
    assert sz.mean_power[1, 0] > 0                                  # the wing's damping absorbs power
    np.testing.assert_allclose(sz.peak_moment[0] * 3, sz.peak_moment[1], rtol=1e-12)   # linear in A
    np.testing.assert_allclose(sz.peak_power[0] * 9, sz.peak_power[1], rtol=1e-12)     # quadratic


def test_sine_sizing_bad_input(model):
    servo = Servo(0.5, 6.0)
    for kwargs, field in ((dict(amplitude=[math.nan], frequency_hz=[1.0]), "amplitude"),
                          (dict(amplitude=[0.1], frequency_hz=[-1.0]), "frequency_hz"),
                          (dict(amplitude=[], frequency_hz=[1.0]), "amplitude"),
                          (dict(amplitude=[0.1], frequency_hz=[[1.0]]), "frequency_hz")):
        with pytest.raises(InputError) as exc:
            sine_sizing(model, servo, **kwargs)
        assert exc.value.field == field
    with pytest.raises(InputError) as exc:
        sine_sizing(load_modal_model(ROOT / "config" / "paper_modes.yaml"), servo, [0.1], [1.0])
    assert exc.value.field == "inertia_hinge"
    with pytest.raises(InputError) as exc:
        sine_sizing(model, (0.5, 6.0), [0.1], [1.0])
    assert exc.value.field == "servo"


# -- time-series numbers ----------------------------------------------------------------------------------
def test_hinge_numbers_of_known_signals():
    """M_h = 2 sin t, γ̇ = cos t over [0, 2π] (uneven samples): peak 2, RMS √2, peak |M_h γ̇| = 1;
    rigid M = −sin t: 1, 1/√2, 1/2."""
    t = np.sort(np.concatenate([np.linspace(0, 2 * np.pi, 20001), np.linspace(1.0, 1.5, 777)[1:-1]]))
    t = np.unique(t)
    n = hinge_numbers(t, np.cos(t), 2 * np.sin(t), -np.sin(t))
    assert n.peak_moment == pytest.approx(2.0, rel=1e-7) and n.rms_moment == pytest.approx(math.sqrt(2), rel=1e-7)
    assert n.peak_power == pytest.approx(1.0, rel=1e-7)
    assert n.rigid_peak_moment == pytest.approx(1.0, rel=1e-7) and n.rigid_rms_moment == pytest.approx(math.sqrt(0.5), rel=1e-7)
    assert n.rigid_peak_power == pytest.approx(0.5, rel=1e-7)
    assert set(n.as_dict()) == {"peak_moment", "rms_moment", "peak_power", "rigid_peak_moment",
                                "rigid_rms_moment", "rigid_peak_power"}
    np.testing.assert_array_equal(hinge_power([2.0, -1.0], [0.5, 3.0]), [1.0, -3.0])
    for args, field in ((([0.0], [1.0], [1.0], [1.0]), "t"), (([0.0, 0.0], [1, 1], [1, 1], [1, 1]), "t"),
                        (([0.0, 1.0], [1.0], [1, 1], [1, 1]), "gamma_dot"),
                        (([0.0, 1.0], [1, 1], [1, math.inf], [1, 1]), "hinge_moment"),
                        (([0.0, 1.0], [1, 1], [1, 1], [1, math.nan]), "rigid_moment")):
        with pytest.raises(InputError) as exc:
            hinge_numbers(*args)
        assert exc.value.field == field


def test_core_imports_no_ros_and_no_matplotlib():
    import subprocess
    import sys
    code = ("import sys, efw_ros.core.hinge, efw_ros.core.hinge_verification; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'matplotlib')]; print(bad)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stdout + r.stderr


def test_hinge_moment_figure(model, scenario, tmp_path):
    from PIL import Image

    from efw_ros.analysis.hinge_figures import plot_hinge_moment
    tl = scenario.timeline(model)
    st = tl.state(np.arange(0, 10_001, dtype=np.int64) * 1_000_000)
    loads = HingeLoads.from_model(model.with_damping(0.07))
    mh, rig = loads.moment(st.gamma_ddot, st.eta, st.eta_dot), loads.rigid_moment(st.gamma_ddot)
    png = plot_hinge_moment(st.t_ns * 1e-9, mh, rig, tmp_path / "h.png", gamma_dot=st.gamma_dot)
    with Image.open(png) as im:
        assert im.size[0] > 600 and im.size[1] > 500
    with pytest.raises(InputError) as exc:
        plot_hinge_moment([0.0, 1.0], [1.0], [1.0, 2.0], tmp_path / "x.png")
    assert exc.value.field == "hinge_moment"
