"""CalculiX cross-check of the plate + rod modal model, and the CalculiX deck writer and reader.

The paper's wing (config/rrs_wing.yaml, 25 × 15) is written as a CalculiX deck (S8R shells, B32R
rod), solved by ccx once per session, read back and compared with efw_ros.core.fem.solve_modes on the
same mesh and support, with analytic masses and with the paper's Table 1 / Table 2.
"""
import math
import re
import shutil
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from efw_ros.core import calculix
from efw_ros.core.calculix import CalculixError, run_ccx, write_frequency_deck
from efw_ros.core.calculix_results import out_of_plane_share, read_frequency_result
from efw_ros.core.errors import InputError
from efw_ros.core.model_sources import load_modal_model
from efw_ros.core.wing_config import Mesh, Rod, Support, load_wing_config

ROOT = Path(__file__).resolve().parents[1]
N_COMPARE = 9
# The paper's Table 1 (Hz) and Table 2 (kg·m); its 6th mode is in-plane (Γ = 0).
PAPER_F = np.array([2.56, 6.81, 16.57, 27.11, 44.33, 57.50, 59.24, 68.65, 71.97, 102.52])
PAPER_GIM = np.array([0.1837, -0.0334, -0.0178, 0.0092, 0.0064, 0.0000, 0.0007, 0.0027, -0.0011, -0.0032])
PAPER_OUT_OF_PLANE = [0, 1, 2, 3, 4, 6, 7, 8, 9]


@pytest.fixture(scope="module")
def cfg():
    return load_wing_config(ROOT / "config" / "rrs_wing.yaml")


@pytest.fixture(scope="module")
def ccx_run(cfg, tmp_path_factory):
    """One ccx *FREQUENCY run of the paper's wing (10 out-of-plane modes wanted)."""
    work = tmp_path_factory.mktemp("ccx_rrs")
    deck = write_frequency_deck(cfg, work / "rrs.inp", n_modes=10)
    t0 = time.perf_counter()
    dat = run_ccx(deck)
    elapsed = time.perf_counter() - t0
    print(f"\nccx 25x15 *FREQUENCY: {elapsed:.2f} s")
    return dict(deck=deck, dat=dat, elapsed=elapsed, all=read_frequency_result(dat, out_of_plane_only=False),
                oop=read_frequency_result(dat))


@pytest.fixture(scope="module")
def fem_model(cfg):
    from efw_ros.core.fem import solve_modes
    return solve_modes(cfg)


def _deck_nodes(deck: Path) -> dict:
    text = deck.read_text().splitlines()
    i = text.index("*NODE, NSET=NALL") + 1
    nodes = {}
    while not text[i].startswith("*"):
        n, x, y, z = text[i].split(",")
        nodes[int(n)] = (float(x), float(y), float(z))
        i += 1
    return nodes


def _deck_set(deck: Path, name: str) -> set:
    text = deck.read_text().splitlines()
    i = text.index(f"*NSET, NSET={name}") + 1
    out = set()
    while not text[i].startswith("*"):
        out |= {int(v) for v in text[i].split(",") if v.strip()}
        i += 1
    return out


def _aligned(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """b with each row's sign flipped to agree with a (eigenvector signs are arbitrary)."""
    s = np.sign(np.sum(a * b, axis=1))
    s[s == 0] = 1.0
    return b * s[:, None]


# ---------------------------------------------------------------------------------------------
# Deck
# ---------------------------------------------------------------------------------------------

def test_deck_corner_nodes_are_fe_nodes_in_our_order(cfg, ccx_run):
    nodes = _deck_nodes(ccx_run["deck"])
    nc, ns = cfg.mesh.chord_elements, cfg.mesh.span_elements
    assert len(nodes) == (2 * nc + 1) * (2 * ns + 1) - nc * ns          # S8R: no centre nodes
    for j in (0, 7, ns):
        for i in (0, 4, nc):
            k = j * (nc + 1) + i
            assert nodes[k + 1] == pytest.approx((i * 0.300 / nc, j * 0.500 / ns, 0.0), abs=1e-12)


def test_deck_support_sets_from_config(cfg, ccx_run):
    nodes = _deck_nodes(ccx_run["deck"])
    clamped = _deck_set(ccx_run["deck"], "CLAMPED")
    pinned = _deck_set(ccx_run["deck"], "PINNED")
    assert [nodes[n][:2] for n in clamped] == [(0.0, 0.0)]
    # pinned [0, 20 mm] minus the clamped point: the mid-side node at 10 mm and the corner at 20 mm
    assert sorted(round(nodes[n][0], 6) for n in pinned) == [0.01, 0.02]
    assert all(nodes[n][1] == 0.0 for n in pinned)
    text = ccx_run["deck"].read_text()
    assert "CLAMPED, 1, 6" in text and "PINNED, 1, 3" in text
    nu = float(re.search(r"\*ELASTIC\n70000000000, ([0-9.eE+-]+)\n", text).group(1))
    assert nu == pytest.approx(70e9 / (2 * 26e9) - 1, rel=1e-10)       # 0.346
    # rod: 25 B32R beams on the LE, solid PIPE (wall = radius), nu = 0 engineering constants
    beams = re.search(r"\*ELEMENT, TYPE=B32R, ELSET=ROD\n((?:\d.*\n)+)", text).group(1).splitlines()
    assert len(beams) == cfg.mesh.span_elements
    assert all(nodes[int(n)][0] == 0.0 for b in beams for n in b.split(",")[1:])
    assert "SECTION=PIPE\n0.002, 0.002\n" in text
    assert "TYPE=ENGINEERING CONSTANTS\n70000000000, 70000000000, 70000000000, 0, 0, 0, 26000000000, 26000000000\n26000000000\n" in text


def test_tube_rod_and_no_rod_decks(cfg, tmp_path):
    tube = replace(cfg, rod=replace(cfg.rod, wall_thickness=0.0005))
    assert "SECTION=PIPE\n0.002, 0.0005\n" in write_frequency_deck(tube, tmp_path / "tube.inp").read_text()
    bare = write_frequency_deck(replace(cfg, rod=None), tmp_path / "bare").read_text()
    assert "B32R" not in bare and "S8R" in bare
    with pytest.raises(InputError, match="n_modes"):
        write_frequency_deck(cfg, tmp_path / "x.inp", n_modes=0)


# ---------------------------------------------------------------------------------------------
# CalculiX alone: analytic masses, the paper's tables, the in-plane mode, the Γ convention
# ---------------------------------------------------------------------------------------------

def test_ccx_mass_and_hinge_inertia_analytic(ccx_run):
    c, s, t, rho, r = 0.300, 0.500, 0.001, 2710.0, 0.002
    mass = rho * (c * s * t + math.pi * r * r * s)
    inertia = rho * (c * t + math.pi * r * r) * s ** 3 / 3.0          # ∫ y² dm
    m = ccx_run["oop"]
    assert m.total_mass == pytest.approx(mass, rel=1e-5)               # 0.423527 kg
    assert m.inertia_hinge == pytest.approx(inertia, rel=1e-5)         # 0.035294 kg·m²
    # the paper's Σ Γ_r² over its 10 modes (0.035323) is close to ∫y² dm: only the solid rod fits
    assert np.sum(PAPER_GIM ** 2) == pytest.approx(inertia, rel=2e-3)


def test_ccx_in_plane_mode_is_the_papers_sixth(ccx_run):
    share = out_of_plane_share(ccx_run["dat"])
    in_plane = np.flatnonzero(share < 0.5)
    assert share[share >= 0.5].min() > 0.999 and share[in_plane].max() < 1e-6   # cleanly separated
    first = in_plane[0]
    assert first == 6                                   # after 6 out-of-plane modes (0-based 6)
    f = ccx_run["all"].frequencies_hz[first]
    assert 55.0 < f < 70.0                              # paper 57.50 Hz, ccx 66.5 Hz
    assert abs(ccx_run["all"].gim[first]) < 1e-5        # Γ ≈ 0 as in the paper's Table 2
    assert ccx_run["oop"].n_modes == ccx_run["all"].n_modes - len(in_plane) >= 10


def test_ccx_frequencies_and_gim_vs_paper_tables(ccx_run):
    m = ccx_run["oop"]
    f = m.frequencies_hz[:9]
    paper = PAPER_F[PAPER_OUT_OF_PLANE]
    rel = f / paper - 1.0
    assert np.sqrt(np.mean(rel ** 2)) < 0.01            # measured rms 0.6 %
    assert np.max(np.abs(rel)) < 0.015                  # measured max 0.76 % (mode 2)
    assert np.max(np.abs(np.abs(m.gim[:9]) - np.abs(PAPER_GIM[PAPER_OUT_OF_PLANE]))) < 0.0015   # measured 0.00081 (mode 2)
    assert m.gim[0] == pytest.approx(0.1837, abs=2e-4)  # the fundamental, sign included


def test_ccx_gim_equals_lumped_sum_phi_y_dm(ccx_run):
    """Γ_r from the .dat X-ROTATION participation factor against Eq. 16 evaluated on the .frd
    shapes with lumped nodal masses: same sign (our w-up convention) and size."""
    m = ccx_run["oop"]
    nc, ns = 15, 25
    wx = np.ones(nc + 1)
    wx[[0, -1]] = 0.5
    wy = np.ones(ns + 1)
    wy[[0, -1]] = 0.5
    dm = np.outer(wy, wx) * (0.300 / nc) * (0.500 / ns) * 0.001 * 2710.0
    dm[:, 0] += wy * (0.500 / ns) * math.pi * 0.002 ** 2 * 2710.0
    dm = dm.ravel()
    lumped = m.shapes[:10] @ (dm * m.nodes[:, 1])
    assert np.max(np.abs(lumped - m.gim[:10])) < 0.01 * np.max(np.abs(m.gim))
    # the shapes are mass-normalised: lumped φᵀMφ ≈ 1 for the low modes
    assert np.einsum("rk,k,rk->r", m.shapes[:5], dm, m.shapes[:5]) == pytest.approx(1.0, abs=0.015)


# ---------------------------------------------------------------------------------------------
# CalculiX against efw_ros.core.fem on the same mesh and support
# ---------------------------------------------------------------------------------------------

def test_fem_frequencies_match_ccx(ccx_run, fem_model):
    ours = fem_model.frequencies_hz[:N_COMPARE]
    ccx = ccx_run["oop"].frequencies_hz[:N_COMPARE]
    np.testing.assert_allclose(ours, ccx, rtol=0.02)


def test_fem_mode_shapes_match_ccx(ccx_run, fem_model):
    ccx = ccx_run["oop"]
    assert ccx.grid == fem_model.grid
    np.testing.assert_allclose(ccx.nodes, fem_model.nodes, atol=1e-12)
    a, b = fem_model.shapes[:N_COMPARE], ccx.shapes[:N_COMPARE]
    mac = np.sum(a * b, axis=1) ** 2 / (np.sum(a * a, axis=1) * np.sum(b * b, axis=1))
    assert np.all(mac >= 0.95), mac


def test_fem_gim_matches_ccx(ccx_run, fem_model):
    ccx = ccx_run["oop"]
    g_ccx = ccx.gim[:N_COMPARE] * np.sign(np.sum(fem_model.shapes[:N_COMPARE] * ccx.shapes[:N_COMPARE], axis=1))
    g_ours = fem_model.gim[:N_COMPARE]
    assert np.max(np.abs(g_ours - g_ccx)) <= 0.05 * np.max(np.abs(g_ccx)), (g_ours, g_ccx)


VARIANTS = {
    "whole root clamped, tube rod": dict(support=Support(clamped=(0.0, 0.300), pinned=(0.0, 0.0)),
                                         rod=Rod(radius=0.002, wall_thickness=0.0005)),
    "root clamped over 0-20 mm": dict(support=Support(clamped=(0.0, 0.020), pinned=(0.0, 0.0))),
    "no rod, root clamped over 0-100 mm": dict(rod=None, support=Support(clamped=(0.0, 0.100), pinned=(0.0, 0.0))),
}


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_fem_matches_ccx_for_other_supports_and_rods(cfg, tmp_path, variant):
    """The same comparison for other support intervals and rods (one 25 x 15 ccx run each).
    Measured (clamp 0-20 mm / no rod / whole root + tube): max |f ratio - 1| 0.61 / 1.19 / 0.67 %,
    MAC >= 0.999, |dGamma| <= 0.2 % of max|Gamma|."""
    from efw_ros.core.fem import solve_modes
    c = replace(cfg, **VARIANTS[variant])
    ccx, _ = calculix.solve_modes_ccx(c, tmp_path, n_modes=N_COMPARE)
    ours = solve_modes(c)
    np.testing.assert_allclose(ours.frequencies_hz[:N_COMPARE], ccx.frequencies_hz, rtol=0.02)
    a, b = ours.shapes[:N_COMPARE], ccx.shapes
    mac = np.sum(a * b, axis=1) ** 2 / (np.sum(a * a, axis=1) * np.sum(b * b, axis=1))
    assert np.all(mac >= 0.95), mac
    g_ccx = ccx.gim * np.sign(np.sum(a * b, axis=1))
    assert np.max(np.abs(ours.gim[:N_COMPARE] - g_ccx)) <= 0.05 * np.max(np.abs(g_ccx))
    assert ours.total_mass == pytest.approx(ccx.total_mass, rel=1e-5)
    assert ours.inertia_hinge == pytest.approx(ccx.inertia_hinge, rel=1e-4)


# ---------------------------------------------------------------------------------------------
# Reader: other models, load_modal_model, malformed files; run_ccx failures
# ---------------------------------------------------------------------------------------------

def _renumber_deck(src: Path, dst: Path, offset: int = 10000) -> None:
    """The same model with node ids reversed (id -> offset - id): a 'foreign' CalculiX model."""
    out, section = [], None
    for ln in src.read_text().splitlines():
        if ln.startswith("*"):
            section = ln.split(",")[0].upper()
            out.append(ln)
            continue
        if ln.startswith("**") or section not in ("*NODE", "*ELEMENT", "*NSET"):
            out.append(ln)
            continue
        parts = [p.strip() for p in ln.split(",")]
        if section == "*NODE":
            parts[0] = str(offset - int(parts[0]))
        elif section == "*ELEMENT":
            parts = [parts[0]] + [str(offset - int(p)) for p in parts[1:]]
        else:
            parts = [str(offset - int(p)) for p in parts if p]
        out.append(", ".join(parts))
    dst.write_text("\n".join(out) + "\n")


def test_foreign_numbering_keeps_file_order(cfg, tmp_path):
    coarse = replace(cfg, mesh=Mesh(span_elements=6, chord_elements=3),
                     support=replace(cfg.support, pinned=(0.0, 0.1)))
    ours = write_frequency_deck(coarse, tmp_path / "ours.inp", n_modes=4)
    _renumber_deck(ours, tmp_path / "foreign.inp")
    a = read_frequency_result(run_ccx(ours))
    b = read_frequency_result(run_ccx(tmp_path / "foreign.inp"))
    assert a.grid == (6, 3) and a.n_nodes == 7 * 4
    n_shell_nodes = 13 * 7 - 6 * 3
    assert b.grid is None and b.n_nodes == n_shell_nodes and b.elements.shape == (18, 4)
    np.testing.assert_allclose(b.frequencies_hz, a.frequencies_hz, rtol=1e-4)   # ARPACK tolerance
    np.testing.assert_allclose(np.abs(b.gim), np.abs(a.gim), rtol=1e-3, atol=1e-6)
    # b's shapes at a's nodes (matched by position) are a's shapes up to sign
    idx = [int(np.argmin(np.sum((b.nodes - p) ** 2, axis=1))) for p in a.nodes]
    np.testing.assert_allclose(np.abs(b.shapes[:, idx]), np.abs(a.shapes), atol=1e-3 * np.abs(a.shapes).max())


def test_load_modal_model_reads_ccx_result(ccx_run):
    for name in (ccx_run["dat"], ccx_run["dat"].with_suffix(".frd")):
        m = load_modal_model(name)
        assert m.source == "calculix" and m.grid == (25, 15)
        np.testing.assert_array_equal(m.omega, ccx_run["oop"].omega)
        assert len(m.input_digest) == 64


def _copy_result(ccx_run, tmp_path, name="job"):
    dat = tmp_path / f"{name}.dat"
    shutil.copy(ccx_run["dat"], dat)
    shutil.copy(ccx_run["dat"].with_suffix(".frd"), dat.with_suffix(".frd"))
    return dat


def test_reader_rejects_malformed_files(ccx_run, tmp_path):
    dat = _copy_result(ccx_run, tmp_path)
    frd = dat.with_suffix(".frd")
    good_dat, good_frd = dat.read_text(), frd.read_text()

    with pytest.raises(InputError, match="calculix_result"):
        read_frequency_result(tmp_path / "job.txt")
    frd.unlink()
    with pytest.raises(InputError, match=r"calculix_result.*job\.frd"):
        read_frequency_result(dat)
    frd.write_text(good_frd)

    dat.write_text("nothing here\n")
    with pytest.raises(InputError, match="eigenvalue output"):
        read_frequency_result(dat)
    dat.write_text(good_dat.split("P A R T I C I P A T I O N")[0])
    with pytest.raises(InputError, match="participation factors"):
        read_frequency_result(frd)
    lines = good_dat.splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.strip().startswith("3 "))
    dat.write_text("\n".join(lines[:k] + ["      3   0.1093107E+05   garbled"] + lines[k + 1:]))
    with pytest.raises(InputError, match=r"eigenvalue output.*line"):
        read_frequency_result(dat)
    dat.write_text(good_dat)

    # .frd: a corrupted number, a missing DISP block, no nodes
    flines = good_frd.splitlines()
    k = next(i for i, ln in enumerate(flines) if ln.startswith(" -1") and i > 20)
    frd.write_text("\n".join(flines[:k] + [flines[k][:15] + "x.xxxxE+00" + flines[k][25:]] + flines[k + 1:]))
    with pytest.raises(InputError, match=r"frd.*malformed"):
        read_frequency_result(dat)
    last = max(i for i, ln in enumerate(flines) if ln.startswith("  100C"))
    frd.write_text("\n".join(flines[:last] + [" 9999"]))
    with pytest.raises(InputError, match=r"frd.*DISP blocks"):
        read_frequency_result(dat)
    frd.write_text("    1C\n 9999\n")
    with pytest.raises(InputError, match=r"frd.*no node block"):
        read_frequency_result(dat)


def test_run_ccx_reports_missing_ccx_and_deck_errors(cfg, tmp_path):
    deck = write_frequency_deck(replace(cfg, mesh=Mesh(span_elements=2, chord_elements=2)), tmp_path / "w.inp")
    with pytest.raises(CalculixError, match="not found"):
        run_ccx(deck, ccx=str(tmp_path / "no_such_ccx"))
    bad = tmp_path / "bad.inp"
    bad.write_text(deck.read_text().replace("*SHELL SECTION, ELSET=PLATE", "*SHELL SECTION, ELSET=NOSUCHSET"))
    with pytest.raises(CalculixError, match="ccx failed"):
        run_ccx(bad)
    with pytest.raises(InputError, match="deck_path"):
        run_ccx(tmp_path / "absent.inp")


def test_expanded_3d_output_and_effective_mass_fallback(cfg, tmp_path):
    """A result written without OUTPUT=2D (ccx then stores the expanded 3-D nodes) and without
    EMAS: all nodes kept in file order, mass from the total effective mass."""
    coarse = replace(cfg, mesh=Mesh(span_elements=6, chord_elements=3),
                     support=replace(cfg.support, pinned=(0.0, 0.1)))
    ours = write_frequency_deck(coarse, tmp_path / "ours.inp", n_modes=4)
    plain = tmp_path / "plain.inp"
    plain.write_text(ours.read_text().replace("*NODE FILE, OUTPUT=2D", "*NODE FILE")
                     .replace("*EL PRINT, ELSET=EALL, TOTALS=ONLY\nEMAS\n", ""))
    a = read_frequency_result(run_ccx(ours))
    b = read_frequency_result(run_ccx(plain))
    assert b.grid is None and b.n_nodes > 3 * a.n_nodes and b.elements.shape == (0, 4)
    np.testing.assert_allclose(b.frequencies_hz, a.frequencies_hz, rtol=1e-4)
    mass = 2710.0 * (0.3 * 0.5 * 0.001 + math.pi * 0.002 ** 2 * 0.5)
    assert a.total_mass == pytest.approx(mass, rel=1e-5)
    assert b.total_mass == pytest.approx(mass, rel=2e-3)     # omits the mass on constrained DOFs
    assert b.inertia_hinge == pytest.approx(a.inertia_hinge, rel=2e-3)
    # tip w at the mid-surface node of the trailing-edge tip corner is the same in both files
    tip = np.array([0.3, 0.5])
    ia = int(np.argmin(np.sum((a.nodes - tip) ** 2, axis=1)))
    same_xy = np.flatnonzero(np.sum((b.nodes - tip) ** 2, axis=1) < 1e-14)
    assert same_xy.size >= 2                                  # expanded: bottom/mid/top nodes
    for r in range(a.n_modes):
        assert np.abs(b.shapes[r, same_xy]) == pytest.approx(abs(a.shapes[r, ia]), rel=1e-3)
