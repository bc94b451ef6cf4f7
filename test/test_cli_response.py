"""``efw response``: CSV columns, values against a DOP853 integration at a few times, exit 2 on bad
input (one line on stderr)."""
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from efw_ros.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
MODES = str(ROOT / "config" / "paper_modes.yaml")
SCEN = str(ROOT / "config" / "scenario_paper.yaml")


def read_csv(path):
    lines = Path(path).read_text().splitlines()
    return lines[0].split(","), np.loadtxt(lines[1:], delimiter=",")


def reference_first_modes(times, n=3):
    """Table 1–3 scenario, the first n modes (the modal equations are uncoupled), chained at 4.2 s."""
    f = np.array([2.56, 6.81, 16.57])[:n]
    gim = np.array([0.1837, -0.0334, -0.0178])[:n]
    om, zr, zc, wc = 2 * math.pi * f, 0.07, 0.5, 6.0

    def rhs(t, x, gin):
        gdd = wc * wc * (gin(t) - x[0]) - 2 * zc * wc * x[1]
        return np.concatenate([[x[1], gdd], x[2 + n:], -om ** 2 * x[2:2 + n] - 2 * zr * om * x[2 + n:] + gim * gdd])
    def sine(t):
        return math.radians(30) * math.sin(2 * math.pi * t)

    def hold(t):
        return math.radians(5)
    scale = np.concatenate([[1, 3], np.full(n, 1e-2), np.full(n, 1e-1)])
    kw = dict(method="DOP853", rtol=1e-12, atol=1e-15, dense_output=True)
    s1 = solve_ivp(lambda t, z: rhs(t, z * scale, sine) / scale, (0, 4.2), np.zeros(2 + 2 * n), **kw)
    s2 = solve_ivp(lambda t, z: rhs(t, z * scale, hold) / scale, (4.2, 10.0), s1.sol(4.2), **kw)
    out = []
    for t in times:
        x = (s1.sol(t) if t < 4.2 else s2.sol(t)) * scale
        gin = sine(t) if t < 4.2 else hold(t)
        out.append(np.concatenate([[x[0], x[1], wc * wc * (gin - x[0]) - 2 * zc * wc * x[1]], x[2:2 + n]]))
    return np.array(out)


def test_paper_scenario_csv(tmp_path):
    out = tmp_path / "out.csv"
    assert main(["response", "--modes", MODES, "--scenario", SCEN, "--t-end", "10", "--dt", "0.001", "--csv", str(out)]) == 0
    header, data = read_csv(out)
    assert header == ["t", "gamma", "gamma_dot", "gamma_ddot"] + [f"eta_{r}" for r in range(1, 11)]
    assert data.shape == (10001, 14)
    assert np.allclose(data[:, 0], np.arange(10001) * 1e-3, rtol=0, atol=1e-12)
    idx = [500, 2500, 4199, 4200, 4700, 8000]
    ref = reference_first_modes(data[idx, 0])
    got = data[idx][:, 1:7]
    scale = np.abs(data[:, 1:7]).max(axis=0)
    assert np.all(np.abs(got - ref) / scale < 1e-9), np.abs(got - ref) / scale
    assert np.all(data[:, 9] == 0.0)          # mode 6, Γ = 0
    assert data[-1, 1] == pytest.approx(math.radians(5), abs=1e-5)


def test_defaults_stdout_and_n_modes(capsys):
    assert main(["response", "--modes", MODES, "--dt", "0.5", "--n-modes", "2"]) == 0
    text = capsys.readouterr().out.splitlines()
    assert text[0] == "t,gamma,gamma_dot,gamma_ddot,eta_1,eta_2"
    assert len(text) == 1 + 21                  # the scenario's t_end = 10 s
    assert text[1] == "0,0,0,0,0,0"


def test_fem_config_small_mesh(tmp_path, monkeypatch):
    monkeypatch.setenv("EFW_CACHE_DIR", str(tmp_path / "cache"))
    cfg = (ROOT / "config" / "rrs_wing.yaml").read_text()
    cfg = cfg.replace("span_elements: 25", "span_elements: 5").replace("chord_elements: 15", "chord_elements: 3")
    cfg = cfg.replace("count: 10", "count: 3")
    (tmp_path / "wing.yaml").write_text(cfg)
    out = tmp_path / "fem.csv"
    assert main(["response", "--config", str(tmp_path / "wing.yaml"), "--t-end", "1", "--dt", "0.01",
                 "--csv", str(out)]) == 0
    header, data = read_csv(out)
    assert header[-1] == "eta_3" and data.shape == (101, 7) and np.all(np.isfinite(data))


@pytest.mark.parametrize("extra, word", [
    (["--dt", "-1"], "--dt"),
    (["--t-end", "nan"], "--t-end"),
    (["--n-modes", "11"], "n_modes"),
    (["--scenario", "/nonexistent.yaml"], "scenario"),
])
def test_bad_input_exit_2(extra, word, capsys):
    assert main(["response", "--modes", MODES, "--csv", os.devnull] + extra) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("efw response: error:") and word in err[0]


def test_bad_scenario_file_subprocess(tmp_path):
    bad = tmp_path / "s.yaml"
    bad.write_text("servo: {zeta_c: 0.5, omega_c: 6}\ncommands:\n  - {t: 1, hold: {angle_deg: 5}}\n  - {t: 0.5, hold: {angle_deg: 2}}\n")
    r = subprocess.run([sys.executable, "-m", "efw_ros.cli", "response", "--modes", MODES, "--scenario", str(bad)],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.strip().splitlines() == [r.stderr.strip()] and "commands[1].t" in r.stderr
