"""The plate + rod finite-element model against analytic results and the paper's tables."""
import dataclasses as dc
import math

import numpy as np
import pytest

from efw_ros.core.errors import InputError
from efw_ros.core.fem import assemble, compute_modes, eigenmodes, plate_matrices, solve_modes
from efw_ros.core.wing_config import Material, Mesh, Plate, Support, WingConfig, load_wing_config

# The paper's Table 1 (Hz) and Table 2 (kg·m); mode 6 (57.50 Hz, Γ = 0) is in-plane: a
# plate-bending model has no such mode, so ours 1..9 are compared with the paper's 1-5, 7-10.
PAPER_F_OUT_OF_PLANE = [2.56, 6.81, 16.57, 27.11, 44.33, 59.24, 68.65, 71.97, 102.52]
PAPER_GIM_OUT_OF_PLANE = [0.1837, -0.0334, -0.0178, 0.0092, 0.0064, 0.0007, 0.0027, -0.0011, -0.0032]


@pytest.fixture(scope="module")
def rrs(config_dir):
    return load_wing_config(config_dir / "rrs_wing.yaml")


@pytest.fixture(scope="module")
def rrs_fe(rrs):
    return assemble(rrs)


@pytest.fixture(scope="module")
def rrs_modes(rrs, rrs_fe):
    return solve_modes(rrs, fe=rrs_fe)


def test_cantilever_strip_matches_euler_bernoulli():
    # A narrow strip (20 mm × 500 mm × 1 mm) clamped along its root, no rod. With ν = 0 (G = E/2)
    # the plate's bending is exactly beam bending w(y) with EI = E b t³/12 (no anticlastic
    # curvature, free side edges load-free), so the Euler–Bernoulli cantilever is the exact
    # reference: ω_n = (β_n L)² √(EI / ρA L⁴). Torsion of the strip starts near 180 Hz, above mode 3.
    E, rho, b, L, t = 70.0e9, 2710.0, 0.020, 0.500, 0.001
    cfg = WingConfig(plate=Plate(chord=b, span=L, thickness=t),
                     material=Material(youngs_modulus=E, shear_modulus=E / 2, density=rho), rod=None,
                     mesh=Mesh(span_elements=40, chord_elements=2),
                     support=Support(clamped=(0.0, b), pinned=(0.0, 0.0)))
    m = solve_modes(cfg, n_modes=3)
    ei, rho_a = E * b * t**3 / 12.0, rho * b * t
    ref = np.array([1.8751, 4.6941, 7.8548]) ** 2 * math.sqrt(ei / (rho_a * L**4))
    np.testing.assert_allclose(m.omega, ref, rtol=1e-3)
    # bending modes: w uniform across the chord
    w = m.shapes.reshape(3, 41, 3)
    np.testing.assert_allclose(w[:, :, 0], w[:, :, 2], atol=1e-9 * np.abs(w).max())


def _ss_square_plate(a, n, nu, d, rho_t):
    k, m = plate_matrices(a, a, n, n, d, nu, rho_t)
    x = np.tile(np.arange(n + 1), n + 1)
    y = np.repeat(np.arange(n + 1), n + 1)
    fixed = set()
    for node in np.flatnonzero((x == 0) | (x == n)):  # w ≡ 0 along x = const: w, w_y fixed
        fixed.update((4 * node, 4 * node + 2))
    for node in np.flatnonzero((y == 0) | (y == n)):  # w ≡ 0 along y = const: w, w_x fixed
        fixed.update((4 * node, 4 * node + 1))
    free = np.setdiff1d(np.arange(k.shape[0]), sorted(fixed))
    return k[free][:, free], m[free][:, free]


def test_simply_supported_square_plate_matches_navier():
    a, t, E, nu, rho = 0.3, 0.001, 70e9, 0.3, 2710.0
    d = E * t**3 / (12 * (1 - nu**2))
    k, m = _ss_square_plate(a, 16, nu, d, rho * t)
    lam, _ = eigenmodes(k, m, 6)
    mn = sorted([(p**2 + q**2, p, q) for p in range(1, 5) for q in range(1, 5)])[:6]
    ref = np.array([math.pi**2 * s / a**2 * math.sqrt(d / (rho * t)) for s, _, _ in mn])
    # (1,1), (1,2)/(2,1) repeated, (2,2), (1,3)/(3,1) repeated
    np.testing.assert_allclose(np.sqrt(lam), ref, rtol=1e-3)


def test_modes_are_mass_normalised_and_signed(rrs_fe):
    lam, phi, shapes, gim = compute_modes(rrs_fe, 10)  # sparse shift-invert path (1659 DOF)
    assert rrs_fe.n_free > 600
    np.testing.assert_allclose(phi.T @ (rrs_fe.M @ phi), np.eye(10), atol=1e-10)
    np.testing.assert_allclose(phi.T @ (rrs_fe.K @ phi), np.diag(lam), rtol=1e-10, atol=1e-8 * lam.max())
    assert np.all(np.diff(lam) > 0)
    big = np.argmax(np.abs(shapes), axis=1)
    assert np.all(shapes[np.arange(10), big] > 0)
    # eigen-equation residual, and an independent dense solve of the inverted pencil
    # M ψ = (1/λ) K ψ (accurate for the lowest modes) agrees with the sparse shift-invert path
    res = rrs_fe.K @ phi - (rrs_fe.M @ phi) * lam
    assert np.max(np.linalg.norm(res, axis=0) / np.linalg.norm(rrs_fe.K @ phi, axis=0)) < 1e-8
    import scipy.linalg
    n = rrs_fe.n_free
    mu = scipy.linalg.eigh(rrs_fe.M.toarray(), rrs_fe.K.toarray(), eigvals_only=True, subset_by_index=(n - 10, n - 1))
    np.testing.assert_allclose(lam, np.sort(1 / mu), rtol=1e-9)


def test_masses_and_hinge_inertia(rrs_fe):
    # notes/calculix.md: plate 0.406500 kg, solid rod 0.017027 kg, total 0.423527 kg, I_xx 0.035294
    assert rrs_fe.plate_mass == pytest.approx(0.406500, abs=1e-6)
    assert rrs_fe.rod_mass == pytest.approx(0.017027, abs=1e-6)
    assert rrs_fe.total_mass == pytest.approx(0.423527, abs=1e-6)
    # analytic ∫y² dm = (m_plate + m_rod) L² / 3 for a uniform span
    analytic = (2710 * 0.001 * 0.3 + 2710 * math.pi * 0.002**2) * 0.5**3 / 3
    assert rrs_fe.inertia_hinge_physical == pytest.approx(analytic, rel=1e-12)
    assert rrs_fe.inertia_hinge_physical == pytest.approx(0.035294, abs=1e-6)
    # the free-DOF rigid rotation omits only the clamped node's w_y: within 1e-5 relative
    assert rrs_fe.inertia_hinge == pytest.approx(analytic, rel=1e-5)


def test_gim_completeness_sum_equals_hinge_inertia(rrs):
    cfg = dc.replace(rrs, mesh=Mesh(span_elements=6, chord_elements=4))
    fe = assemble(cfg)
    m = solve_modes(cfg, n_modes=fe.n_free, fe=fe)  # every mode
    assert np.sum(m.gim**2) == pytest.approx(fe.inertia_hinge, rel=1e-8)
    assert m.inertia_hinge == fe.inertia_hinge


def test_paper_wing_frequencies_table1(rrs_modes):
    f = rrs_modes.frequencies_hz[:9]
    rel = f / np.array(PAPER_F_OUT_OF_PLANE) - 1
    assert np.max(np.abs(rel)) < 0.01, rel  # measured max 0.94 % (mode 8 vs 68.65 Hz)
    assert math.sqrt(np.mean(rel**2)) < 0.007, rel


def test_paper_wing_gim_table2(rrs_modes):
    assert np.allclose(np.abs(rrs_modes.gim[:9]), np.abs(PAPER_GIM_OUT_OF_PLANE), atol=1e-3)
    # 10 modes capture almost all the hinge inertia; the paper's ΣΓ² = 0.035323 over its table
    share = np.sum(rrs_modes.gim**2) / rrs_modes.inertia_hinge
    assert 0.999 < share < 1.0


def test_whole_root_clamp_first_frequency(rrs):
    cfg = dc.replace(rrs, support=Support(clamped=(0.0, 0.3), pinned=(0.0, 0.0)))
    m = solve_modes(cfg, n_modes=1)
    assert m.frequencies_hz[0] == pytest.approx(4.04, rel=0.02)  # CalculiX S8R: 4.04 Hz


@pytest.mark.parametrize("change, field", [
    (lambda c: dc.replace(c, plate=Plate(0.3, 0.5, -0.001)), "plate.thickness"),
    (lambda c: dc.replace(c, plate=Plate(0.0, 0.5, 0.001)), "plate.chord"),
    (lambda c: dc.replace(c, material=Material(70e9, 26e9, 0.0)), "material.density"),
    (lambda c: dc.replace(c, mesh=Mesh(0, 15)), "mesh.span_elements"),
    (lambda c: dc.replace(c, support=Support(clamped=(0.0, 0.31), pinned=(0.0, 0.02))), "support.clamped"),
    (lambda c: dc.replace(c, support=Support(clamped=(0.005, 0.006), pinned=(0.0, 0.02))), "support.clamped"),
])
def test_bad_wing_raises_input_error_naming_field(rrs, change, field):
    with pytest.raises(InputError) as exc:
        solve_modes(change(rrs))
    assert exc.value.field == field


def test_more_modes_than_free_dof(rrs):
    cfg = dc.replace(rrs, mesh=Mesh(span_elements=1, chord_elements=1))
    fe = assemble(cfg)
    with pytest.raises(InputError) as exc:
        solve_modes(cfg, n_modes=fe.n_free + 1, fe=fe)
    assert exc.value.field == "n_modes"


def test_point_clamp_without_rod_warns():
    """A single clamped node on a bare plate is a point clamp (mesh-dependent stiffness): warn."""
    import warnings as _w
    from dataclasses import replace

    from efw_ros.core.fem import MeshDependentSupportWarning, assemble
    from efw_ros.core.wing_config import Mesh, WingConfig
    bare = WingConfig(rod=None, mesh=Mesh(span_elements=4, chord_elements=3))
    with pytest.warns(MeshDependentSupportWarning, match="support.clamped"):
        assemble(bare)
    with _w.catch_warnings():
        _w.simplefilter("error", MeshDependentSupportWarning)
        assemble(replace(bare, rod=WingConfig().rod))          # the rod holds the root: no warning
