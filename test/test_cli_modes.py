"""`efw modes` end to end (a subprocess per call, as a user runs it)."""
import json
import subprocess
import sys

import numpy as np
import pytest

from efw_ros.core.modal_model import ModalModel
from efw_ros.core.wing_config import load_wing_config


def efw(root, *args):
    return subprocess.run([sys.executable, "-m", "efw_ros.cli", "modes", *args], cwd=root,
                          capture_output=True, text=True, timeout=120)


def test_table(root):
    r = efw(root, "--config", "config/rrs_wing.yaml")
    assert r.returncode == 0, r.stderr
    rows = [line.split() for line in r.stdout.splitlines() if line.split() and line.split()[0].isdigit()]
    assert [int(row[0]) for row in rows] == list(range(1, 11))
    f = np.array([float(row[1]) for row in rows])
    # the paper's Table 1 first two modes (2.56, 6.81 Hz) within 1 %
    np.testing.assert_allclose(f[:2], [2.56, 6.81], rtol=0.01)
    assert abs(float(rows[0][2])) == pytest.approx(0.1837, abs=1e-3)  # Table 2, mode 1
    assert "total mass 0.423527 kg" in r.stdout and "I_xx (hinge) 0.035294" in r.stdout


def test_json_out_and_plot(root, tmp_path):
    out, png = tmp_path / "modes.npz", tmp_path / "modes.png"
    r = efw(root, "--config", "config/rrs_wing.yaml", "--modes", "6", "--json", "--out", str(out), "--plot", str(png))
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)  # exactly one JSON object
    assert len(data["frequencies_hz"]) == 6 and len(data["gim_kg_m"]) == 6
    assert data["nodes"] == 26 * 16
    assert data["total_mass_kg"] == pytest.approx(0.423527, abs=1e-6)
    assert data["inertia_hinge_kg_m2"] == pytest.approx(0.035294, abs=1e-6)
    assert 0.99 < data["gim_share"] < 1.0
    m = ModalModel.load(out)
    assert m.n_modes == 6 and m.input_digest == load_wing_config(root / "config/rrs_wing.yaml").digest()
    np.testing.assert_allclose(m.frequencies_hz, data["frequencies_hz"], rtol=1e-12)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


@pytest.mark.parametrize("args, text", [
    (["--modes", "0"], "n_modes"),
    (["--config", "no/such/wing.yaml"], "wing_config"),
    (["--config", "BAD"], "plate.thickness"),
])
def test_bad_input_exits_2_with_one_line(root, tmp_path, args, text):
    bad = tmp_path / "bad.yaml"
    bad.write_text("plate: {chord: 0.3, span: 0.5, thickness: -0.001}\n")
    args = [str(bad) if a == "BAD" else a for a in args]
    r = efw(root, *args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("efw modes: error:") and text in lines[0]
    assert r.stdout == ""


def test_model_file_listing(root, tmp_path):
    """--model lists a modal model file: the paper's tables as typed from Table 1/2, and an .npz
    written by --out reads back with the same numbers and node count."""
    r = efw(root, "--model", "config/paper_modes.yaml", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    np.testing.assert_allclose(d["frequencies_hz"], [2.56, 6.81, 16.57, 27.11, 44.33, 57.50, 59.24, 68.65, 71.97, 102.52])
    np.testing.assert_allclose(d["gim_kg_m"], [0.1837, -0.0334, -0.0178, 0.0092, 0.0064, 0.0, 0.0007, 0.0027,
                                               -0.0011, -0.0032])
    assert d["source"] == "table" and d["nodes"] == 0 and d["total_mass_kg"] is None
    npz = tmp_path / "m.npz"
    fem = json.loads(efw(root, "--out", str(npz), "--json").stdout)
    r = efw(root, "--model", str(npz), "--modes", "4", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["nodes"] == 416 and len(d["frequencies_hz"]) == 4
    assert d["frequencies_hz"] == fem["frequencies_hz"][:4] and d["gim_kg_m"] == fem["gim_kg_m"][:4]
    table = efw(root, "--model", "config/paper_modes.yaml", "--modes", "3")
    assert table.returncode == 0 and "no mode shapes" in table.stdout and "16.570" in table.stdout


@pytest.mark.parametrize("args, field", [
    (["--model", "missing.npz"], "modal_model"),
    (["--model", "config/paper_modes.yaml", "--modes", "11"], "--modes"),
])
def test_model_file_errors(root, args, field):
    r = efw(root, *args)
    assert r.returncode == 2 and r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1 and field in r.stderr
