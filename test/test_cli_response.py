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


def reference_first_modes(times, n=3, inertia=None):
    """Table 1–3 scenario, the first n modes (the modal equations are uncoupled), chained at 4.2 s:
    rows γ, γ̇, γ̈, η_1..η_n; with ``inertia`` (I_xx) also M_h = I_xx γ̈ − Σ Γ_r η̈_r and M_h γ̇."""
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
        gdd = wc * wc * (gin - x[0]) - 2 * zc * wc * x[1]
        row = [[x[0], x[1], gdd], x[2:2 + n]]
        if inertia is not None:
            eta_ddot = gim * gdd - 2 * zr * om * x[2 + n:] - om ** 2 * x[2:2 + n]
            mh = inertia * gdd - gim @ eta_ddot
            row.append([mh, mh * x[1]])
        out.append(np.concatenate(row))
    return np.array(out)


def test_paper_scenario_csv(tmp_path):
    out = tmp_path / "out.csv"
    assert main(["response", "--modes", MODES, "--scenario", SCEN, "--t-end", "10", "--dt", "0.001", "--csv", str(out)]) == 0
    header, data = read_csv(out)
    assert header == (["t", "gamma", "gamma_dot", "gamma_ddot"] + [f"eta_{r}" for r in range(1, 11)]
                      + ["hinge_moment", "hinge_power"])
    assert data.shape == (10001, 16)
    assert np.all(np.isnan(data[:, 14:]))      # the paper's tables have no I_xx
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
    cap = capsys.readouterr()
    text = cap.out.splitlines()
    assert text[0] == "t,gamma,gamma_dot,gamma_ddot,eta_1,eta_2,hinge_moment,hinge_power"
    assert len(text) == 1 + 21                  # the scenario's t_end = 10 s
    assert text[1] == "0,0,0,0,0,0,nan,nan"
    assert "hinge_moment and hinge_power are nan" in cap.err and "inertia_hinge" in cap.err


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
    assert header[-3:] == ["eta_3", "hinge_moment", "hinge_power"] and data.shape == (101, 9)
    assert np.all(np.isfinite(data))


def test_hinge_columns_against_dop853(tmp_path):
    """hinge_moment = I_xx γ̈ − Σ Γ_r η̈_r and hinge_power = M_h γ̇ of a 3-mode table with I_xx,
    against a chained DOP853 integration (η̈ from the integrated right-hand side)."""
    table = tmp_path / "t.yaml"
    table.write_text("frequencies_hz: [2.56, 6.81, 16.57]\ngim_kg_m: [0.1837, -0.0334, -0.0178]\n"
                     "damping: 0.07\ninertia_hinge_kg_m2: 0.035294\n")
    out = tmp_path / "h.csv"
    assert main(["response", "--modes", str(table), "--scenario", SCEN, "--dt", "0.001", "--csv", str(out)]) == 0
    header, data = read_csv(out)
    assert header[-2:] == ["hinge_moment", "hinge_power"] and data.shape == (10001, 9)
    idx = [137, 500, 2500, 4199, 4200, 4213, 4700, 8000]
    ref = reference_first_modes(data[idx, 0], n=3, inertia=0.035294)
    scale = np.abs(data[:, 7:]).max(axis=0)
    err = np.abs(data[idx][:, 7:] - ref[:, 6:]) / scale
    assert np.all(err < 1e-9), err
    assert np.all(np.isfinite(data))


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


TRAJ_SCENARIO = """servo: {zeta_c: 1.0, omega_c: 8.0}
initial_angle_deg: 2.0
commands:
  - {t: 0.0, sine: {amplitude_deg: 10, frequency_hz: 1.5}}
  - t: 0.4
    trajectory:
      time_from_start: [0.2, 0.5, 0.9]
      positions_deg: [20, -15, 5]
      velocities_deg: [0, -40, 0]
      accelerations_deg: [0, 0, 0]
  - t: 1.0
    trajectory:
      time_from_start: [0.1, 0.3]
      positions: [0.05, 0.1]
  - {t: 1.6, hold: {angle_deg: 1}}
"""


def test_trajectory_scenario_csv_against_dop853(tmp_path):
    """A sine, a quintic trajectory from its state at 0.4 s replaced at 1.0 s by a linear one (from
    the quintic's value there), a hold: efw response's γ and η_1..3 (critically damped servo)
    against DOP853 driven by the same splines built here with scipy."""
    from scipy.interpolate import BPoly
    scen = tmp_path / "traj.yaml"
    scen.write_text(TRAJ_SCENARIO)
    out = tmp_path / "out.csv"
    assert main(["response", "--modes", MODES, "--scenario", str(scen), "--t-end", "2.5", "--dt", "0.001",
                 "--n-modes", "3", "--csv", str(out)]) == 0
    header, data = read_csv(out)
    g0, a, w = math.radians(2.0), math.radians(10), 2 * math.pi * 1.5
    s = [a * math.sin(w * 0.4), a * w * math.cos(w * 0.4), -a * w * w * math.sin(w * 0.4)]
    k1 = np.array([0.0, 0.2, 0.5, 0.9])
    q = BPoly.from_derivatives(k1, np.column_stack([[s[0]] + list(np.radians([20, -15, 5])),
                                                    [s[1]] + list(np.radians([0, -40, 0])), [s[2], 0, 0, 0]]))
    k2 = np.array([0.0, 0.1, 0.3])
    p2 = np.array([float(q(0.6)), 0.05, 0.1])

    def gin(t):
        if t < 0.4:
            return a * math.sin(w * t)
        if t < 1.0:
            return float(q(t - 0.4))
        if t < 1.6:
            return float(np.interp(t - 1.0, k2, p2))
        return math.radians(1)
    f = np.array([2.56, 6.81, 16.57])
    gim = np.array([0.1837, -0.0334, -0.0178])
    om, zr, zc, wc, n = 2 * math.pi * f, 0.07, 1.0, 8.0, 3

    def rhs(t, x):
        gdd = wc * wc * (gin(t) - x[0]) - 2 * zc * wc * x[1]
        return np.concatenate([[x[1], gdd], x[2 + n:], -om ** 2 * x[2:2 + n] - 2 * zr * om * x[2 + n:] + gim * gdd])
    scale = np.concatenate([[1, 3], np.full(n, 1e-2), np.full(n, 1e-1)])
    edges = [0.0, 0.4, 0.6, 0.9, 1.0, 1.1, 1.3, 1.6, 2.5]
    x = np.array([g0, 0, 0, 0, 0, 0, 0, 0])
    t = data[:, 0]
    ref = np.full((2 + 2 * n, t.size), np.nan)
    for lo, hi in zip(edges[:-1], edges[1:]):
        sol = solve_ivp(lambda tt, z: rhs(tt, z * scale) / scale, (lo, hi), x / scale, method="DOP853", rtol=1e-12,
                        atol=1e-15, dense_output=True)
        sel = (t >= lo - 1e-12) & (t <= hi + 1e-12)
        ref[:, sel] = sol.sol(t[sel]) * scale[:, None]
        x = sol.y[:, -1] * scale
    assert header[:7] == ["t", "gamma", "gamma_dot", "gamma_ddot", "eta_1", "eta_2", "eta_3"]
    assert np.abs(data[:, 1] - ref[0]).max() <= 1e-9
    peak = np.abs(ref[2:5]).max(axis=1)
    assert np.all(np.abs(data[:, 4:7].T - ref[2:5]).max(axis=1) <= 1e-8 * peak)
