"""``efw sizing``: the steady-sine table against hand formulas (rigid wing) and a long DOP853
transient (elastic wing), the CSV and the heat map, exit 2 with one line on bad input."""
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from scipy.integrate import solve_ivp

from efw_ros.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
F_HZ, GIM, ZETA, I_XX = np.array([2.56, 6.81]), np.array([0.1837, -0.0334]), 0.07, 0.035294


@pytest.fixture()
def table(tmp_path):
    p = tmp_path / "two_modes.yaml"
    p.write_text(f"frequencies_hz: {F_HZ.tolist()}\ngim_kg_m: {GIM.tolist()}\ndamping: {ZETA}\n"
                 f"inertia_hinge_kg_m2: {I_XX}\n")
    return p


def _transient_peak_moment(amplitude, f, zc, wc, t_end):
    """Peak |I γ̈ − Σ Γ η̈| over the last two cycles of A sin(2πft) from rest (DOP853)."""
    om = 2 * math.pi * F_HZ

    def parts(t, x):
        gdd = wc * wc * (amplitude * np.sin(2 * math.pi * f * t) - x[0]) - 2 * zc * wc * x[1]
        edd = GIM[:, None] * gdd - (2 * ZETA * om)[:, None] * x[4:6] - (om ** 2)[:, None] * x[2:4]
        return gdd, edd

    def rhs(t, x):
        gdd, edd = parts(t, x[:, None])
        return np.concatenate([[x[1], gdd[0]], x[4:6], edd[:, 0]])

    tt = np.linspace(t_end - 2 / f, t_end, 4001)
    sol = solve_ivp(rhs, (0, t_end), np.zeros(6), method="DOP853", rtol=1e-11, atol=1e-14, t_eval=tt)
    gdd, edd = parts(tt, sol.y)
    return np.abs(I_XX * gdd - GIM @ edd).max()


def test_table_csv_and_heat_map(table, tmp_path, capsys):
    csv, png = tmp_path / "s.csv", tmp_path / "s.png"
    assert main(["sizing", "--model", str(table), "--amplitude-deg", "10,30", "--frequency-hz", "0.5,1,2",
                 "--zeta-c", "0.5", "--omega-c", "6", "--csv", str(csv), "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "2 modes" in out and len([ln for ln in out.splitlines() if ln.strip().startswith(("10 ", "30 "))]) == 6
    lines = csv.read_text().splitlines()
    assert lines[0] == ("amplitude_deg,amplitude_rad,frequency_hz,gamma_amplitude_rad,peak_hinge_moment,"
                        "rigid_peak_hinge_moment,peak_hinge_power,rigid_peak_hinge_power,mean_hinge_power")
    d = np.loadtxt(lines[1:], delimiter=",")
    assert d.shape == (6, 9)
    np.testing.assert_allclose(d[:, 0], [10, 10, 10, 30, 30, 30])
    np.testing.assert_allclose(d[:, 1], np.radians(d[:, 0]), rtol=1e-15)
    # rigid wing by hand: |γ| = A|G(iΩ)|, |I γ̈| = I Ω² |γ|, peak |I γ̈ γ̇| = ½ I Ω³ |γ|²
    om = 2 * math.pi * d[:, 2]
    gam = d[:, 1] * 36.0 / np.abs(36.0 - om ** 2 + 2j * 0.5 * 6.0 * om)
    np.testing.assert_allclose(d[:, 3], gam, rtol=1e-13)
    np.testing.assert_allclose(d[:, 5], I_XX * om ** 2 * gam, rtol=1e-13)
    np.testing.assert_allclose(d[:, 7], 0.5 * I_XX * om ** 3 * gam ** 2, rtol=1e-13)
    # elastic wing: the last cycles of a long transient (30°, 1 Hz: row 4)
    assert d[4, 4] == pytest.approx(_transient_peak_moment(math.radians(30), 1.0, 0.5, 6.0, 25.0), rel=3e-6)
    assert np.all(d[:, 8] > 0) and np.all(d[:, 6] > d[:, 8])
    with Image.open(png) as im:
        assert im.size[0] > 800 and im.size[1] > 300


def test_default_paper_wing_runs(tmp_path):
    env = dict(os.environ, EFW_CACHE_DIR=str(tmp_path / "cache"))
    r = subprocess.run([sys.executable, "-m", "efw_ros.cli", "sizing", "--amplitude-deg", "30", "--frequency-hz", "1"],
                       cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr
    row = [ln.split() for ln in r.stdout.splitlines() if ln.strip().startswith("30 ")]
    assert len(row) == 1
    mh, rigid = float(row[0][3]), float(row[0][4])
    assert 0.80 < mh < 0.83 and 0.69 < rigid < 0.70       # the paper's wing and servo, 30° at 1 Hz


@pytest.mark.parametrize("extra, field", [
    (["--amplitude-deg", "10,nan"], "--amplitude-deg"),
    (["--amplitude-deg", "10,,20"], "--amplitude-deg"),
    (["--amplitude-deg", "ten"], "--amplitude-deg"),
    (["--frequency-hz", "-1"], "--frequency-hz"),
    (["--frequency-hz", "2,1"], "--frequency-hz"),
    (["--omega-c", "0"], "--omega-c"),
    (["--zeta-c", "inf"], "--zeta-c"),
    (["--damping", "1.5"], "--damping"),
    (["--n-modes", "3"], "n_modes"),
])
def test_bad_input_exit_2_one_line(table, extra, field, capsys):
    assert main(["sizing", "--model", str(table)] + extra) == 2
    cap = capsys.readouterr()
    err = cap.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("efw sizing: error:") and field in err[0], err
    assert cap.out == ""


@pytest.mark.parametrize("model, field", [("config/paper_modes.yaml", "inertia_hinge"), ("missing.npz", "modal_model")])
def test_models_that_cannot_size_exit_2(model, field):
    r = subprocess.run([sys.executable, "-m", "efw_ros.cli", "sizing", "--model", model], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], lines
