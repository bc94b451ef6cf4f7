"""ModalModel (validation, npz round trip) and its sources (model_sources: table files, dispatch,
the cached FEM solve)."""
import dataclasses as dc

import numpy as np
import pytest

from efw_ros import __version__
from efw_ros.core import calculix_results
from efw_ros.core.errors import InputError
from efw_ros.core.fem import solve_modes
from efw_ros.core.modal_model import FORMAT_VERSION, ModalModel
from efw_ros.core.model_sources import load_modal_model, modal_model_for
from efw_ros.core.wing_config import Mesh, load_wing_config


@pytest.fixture(scope="module")
def small_cfg(config_dir):
    return dc.replace(load_wing_config(config_dir / "rrs_wing.yaml"), mesh=Mesh(span_elements=10, chord_elements=6))


@pytest.fixture(scope="module")
def small(small_cfg):
    return solve_modes(small_cfg)


def test_fem_model_fields(small, small_cfg):
    assert small.source == "fem" and small.input_digest == small_cfg.digest()
    assert small.n_modes == 10 and small.n_nodes == 11 * 7 and small.grid == (10, 6)
    assert small.shapes.shape == (10, 77) and small.elements.shape == (60, 4)
    np.testing.assert_allclose(small.frequencies_hz, small.omega / (2 * np.pi))
    np.testing.assert_array_equal(small.zeta, 0.07)
    # node order k = j (n_chord + 1) + i; node 0 is the root leading edge, node 6 the root trailing edge
    np.testing.assert_allclose(small.nodes[0], [0, 0])
    np.testing.assert_allclose(small.nodes[6], [0.3, 0])
    np.testing.assert_allclose(small.nodes[7], [0, 0.05])
    np.testing.assert_array_equal(small.elements[0], [0, 1, 8, 7])


def test_npz_round_trip(small, tmp_path):
    p = small.save(tmp_path / "m.npz")
    with np.load(p) as z:
        assert int(z["format_version"]) == FORMAT_VERSION and str(z["efw_ros_version"]) == __version__
    back = ModalModel.load(p)
    for name in ("omega", "gim", "zeta", "nodes", "elements", "shapes"):
        np.testing.assert_array_equal(getattr(back, name), getattr(small, name))
    assert (back.total_mass, back.inertia_hinge, back.source, back.input_digest, back.grid) == \
        (small.total_mass, small.inertia_hinge, small.source, small.input_digest, small.grid)
    assert load_modal_model(p).input_digest == small.input_digest


def test_truncated_and_with_damping(small):
    t = small.truncated(3)
    assert t.n_modes == 3 and t.shapes.shape == (3, 77)
    np.testing.assert_array_equal(t.gim, small.gim[:3])
    np.testing.assert_array_equal(small.with_damping(0.02).zeta, 0.02)
    np.testing.assert_array_equal(t.with_damping([0.01, 0.02, 0.03]).zeta, [0.01, 0.02, 0.03])
    with pytest.raises(InputError) as exc:
        t.with_damping([0.1, 0.2])
    assert exc.value.field == "zeta"
    with pytest.raises(InputError) as exc:
        small.truncated(11)
    assert exc.value.field == "n_modes"


@pytest.mark.parametrize("kwargs, field", [
    (dict(omega=[1.0, -2.0], gim=[0, 0], zeta=0.1), "omega"),
    (dict(omega=[1.0, np.nan], gim=[0, 0], zeta=0.1), "omega"),
    (dict(omega=[1.0, 2.0], gim=[0.0], zeta=0.1), "gim"),
    (dict(omega=[1.0, 2.0], gim=[0, np.inf], zeta=0.1), "gim"),
    (dict(omega=[1.0, 2.0], gim=[0, 0], zeta=1.0), "zeta"),
    (dict(omega=[1.0, 2.0], gim=[0, 0], zeta=[0.1, -0.1]), "zeta"),
    (dict(omega=[1.0], gim=[0], zeta=0.1, nodes=np.zeros((3, 2)), shapes=np.zeros((1, 4))), "shapes"),
    (dict(omega=[1.0], gim=[0], zeta=0.1, nodes=np.zeros((3, 3))), "nodes"),
    (dict(omega=[1.0], gim=[0], zeta=0.1, nodes=np.zeros((4, 2)), elements=np.array([[0, 1, 2, 4]])), "elements"),
    (dict(omega=[1.0], gim=[0], zeta=0.1, nodes=np.zeros((4, 2)), grid=(2, 1)), "grid"),
    (dict(omega=[1.0], gim=[0], zeta=0.1, source="abaqus"), "source"),
    (dict(omega=[1.0], gim=[0], zeta=0.1, total_mass=-1.0), "total_mass"),
])
def test_construction_validates(kwargs, field):
    with pytest.raises(InputError) as exc:
        ModalModel(**kwargs)
    assert exc.value.field == field


def test_paper_tables(config_dir):
    m = load_modal_model(config_dir / "paper_modes.yaml")
    np.testing.assert_allclose(m.frequencies_hz, [2.56, 6.81, 16.57, 27.11, 44.33, 57.50, 59.24, 68.65, 71.97, 102.52])
    np.testing.assert_allclose(m.gim, [0.1837, -0.0334, -0.0178, 0.0092, 0.0064, 0.0, 0.0007, 0.0027, -0.0011, -0.0032])
    np.testing.assert_array_equal(m.zeta, 0.07)
    assert m.source == "table" and m.shapes is None and m.nodes is None and np.isnan(m.total_mass)


def _npz(path, **data):
    np.savez(path, **data)
    return path


def test_malformed_npz(tmp_path, small):
    good = dict(format_version=1, omega=small.omega, gim=small.gim, zeta=small.zeta, source="fem")
    cases = [
        (tmp_path / "junk.npz", "modal_model"),
        (_npz(tmp_path / "foreign.npz", a=np.arange(3)), "format_version"),
        (_npz(tmp_path / "v2.npz", **{**good, "format_version": 2}), "format_version"),
        (_npz(tmp_path / "kind.npz", **{**good, "kind": "something.else"}), "kind"),
        (_npz(tmp_path / "noomega.npz", **{k: v for k, v in good.items() if k != "omega"}), "omega"),
        (_npz(tmp_path / "badgim.npz", **{**good, "gim": small.gim[:3]}), "gim"),
        (_npz(tmp_path / "badsrc.npz", **{**good, "source": "abaqus"}), "source"),
        (_npz(tmp_path / "badshape.npz", **{**good, "nodes": small.nodes, "shapes": small.shapes[:, :5]}), "shapes"),
        (tmp_path / "missing.npz", "modal_model"),
    ]
    (tmp_path / "junk.npz").write_bytes(b"not a zip file")
    for path, field in cases:
        with pytest.raises(InputError) as exc:
            load_modal_model(path)
        assert exc.value.field == field, path.name


@pytest.mark.parametrize("text, field", [
    ("frequencies_hz: [1, 2]\n", "gim_kg_m"),
    ("frequencies_hz: [1, 2]\ngim_kg_m: [0.1]\n", "gim_kg_m"),
    ("frequencies_hz: [1, -2]\ngim_kg_m: [0.1, 0]\n", "frequencies_hz"),
    ("frequencies_hz: [1, 2]\ngim_kg_m: [0.1, 0]\ndamping: 1.5\n", "damping"),
    ("frequencies_hz: [1, 2]\ngim_kg_m: [0.1, 0]\ndamping: [0.1]\n", "damping"),
    ("frequencies_hz: [1, 2]\ngim_kg_m: [0.1, x]\n", "gim_kg_m"),
    ("frequencies_hz: 3\ngim_kg_m: [0.1]\n", "frequencies_hz"),
    ("frequency: [1]\n", "frequency"),
    ("frequencies_hz: [1, 2\n", "modal_tables"),
    ("- 1\n- 2\n", "modal_tables"),
])
def test_malformed_tables(tmp_path, text, field):
    p = tmp_path / "t.yaml"
    p.write_text(text)
    with pytest.raises(InputError) as exc:
        load_modal_model(p)
    assert exc.value.field == field


def test_unknown_suffix(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("1,2\n")
    with pytest.raises(InputError) as exc:
        load_modal_model(p)
    assert exc.value.field == "modal_model"


@pytest.mark.parametrize("suffix", [".dat", ".frd"])
def test_calculix_results_dispatch(tmp_path, monkeypatch, suffix):
    seen = []
    monkeypatch.setattr(calculix_results, "read_frequency_result",
                        lambda path: seen.append(path) or ModalModel(omega=[1.0], gim=[0.0], zeta=0.0, source="calculix"))
    p = tmp_path / f"wing{suffix}"
    p.write_text("")
    assert load_modal_model(p).source == "calculix" and seen == [p]


def test_cached_solve(small_cfg, small, tmp_path, monkeypatch):
    m1 = modal_model_for(small_cfg, cache_dir=tmp_path)
    path = tmp_path / f"modes_{small_cfg.digest()}.npz"
    assert path.is_file()
    np.testing.assert_allclose(m1.omega, small.omega, rtol=1e-12)
    import efw_ros.core.fem as fem
    real = fem.solve_modes
    calls = []
    monkeypatch.setattr(fem, "solve_modes", lambda cfg: calls.append(cfg) or real(cfg))
    m2 = modal_model_for(small_cfg, cache_dir=tmp_path)  # from the cache
    assert calls == [] and m2.input_digest == small_cfg.digest()
    path.write_bytes(b"corrupt")  # corrupt -> recomputed and rewritten
    m3 = modal_model_for(small_cfg, cache_dir=tmp_path)
    assert len(calls) == 1 and ModalModel.load(path).input_digest == small_cfg.digest()
    np.testing.assert_allclose(m3.omega, small.omega, rtol=1e-12)
    dc.replace(small, input_digest="stale").save(path)  # stale -> recomputed
    m4 = modal_model_for(small_cfg, cache_dir=tmp_path)
    assert len(calls) == 2 and m4.input_digest == small_cfg.digest()
    monkeypatch.setenv("EFW_CACHE_DIR", str(tmp_path / "env"))
    modal_model_for(small_cfg)
    assert (tmp_path / "env" / path.name).is_file()


def test_plot_mode_shapes(small, tmp_path, config_dir):
    from efw_ros.plotting import plot_mode_shapes
    p = plot_mode_shapes(small, tmp_path / "fig" / "modes.png", n_modes=4)
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(InputError) as exc:  # tables carry no shapes
        plot_mode_shapes(load_modal_model(config_dir / "paper_modes.yaml"), tmp_path / "x.png")
    assert exc.value.field == "modal_model"
