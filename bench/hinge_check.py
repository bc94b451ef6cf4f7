"""The hinge loads on the paper's wing and scenario: the figures of docs/dynamics.md §12.

1. The modal hinge wrench (10 modes, closed form) against the full-order FE transient
   (efw_ros.core.hinge_verification): the paper's mesh with Rayleigh damping and undamped, the 10 x 6
   mesh with the model's modal damping; with --full also the paper's mesh with the model's modal
   damping (dense damping matrix: ~1.5 min).
2. The rigid limit: E and G x 1e6.
3. Servo sizing for the paper's servo: the steady-sine table.
4. docs/figures/hinge_moment.png: M_h(t) against I_xx γ̈ over the paper scenario, and the key
   numbers of that run (efw_ros.core.hinge.hinge_numbers).

Run: .venv/bin/python bench/hinge_check.py [--full] [--figure PATH]
"""
import argparse
import dataclasses as dc
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from efw_ros.analysis.hinge_figures import plot_hinge_moment  # noqa: E402
from efw_ros.core.fem import solve_modes  # noqa: E402
from efw_ros.core.hinge import HingeLoads, hinge_numbers, sine_sizing  # noqa: E402
from efw_ros.core.hinge_verification import ROWS, full_order_hinge_check  # noqa: E402
from efw_ros.core.resources import installed_config  # noqa: E402
from efw_ros.core.scenario import load_scenario  # noqa: E402
from efw_ros.core.wing_config import Material, Mesh, load_wing_config  # noqa: E402


def fe_checks(cfg, full):
    runs = [(cfg, "rayleigh"), (cfg, "none"), (dc.replace(cfg, mesh=Mesh(span_elements=10, chord_elements=6)), "modal")]
    if full:
        runs.append((cfg, "modal"))
    print("1. modal (10 modes) vs full-order FE transient, paper scenario 0-10 s, Newmark dt = 1 ms:")
    print("   largest |difference| / full-order peak, body axes")
    print(f"   {'mesh':>7} {'DOF':>5} {'damping':>9} " + " ".join(f"{r:>9}" for r in ROWS) + "   peak M_h   time")
    for c, damping in runs:
        t0 = time.perf_counter()
        chk = full_order_hinge_check(c, damping=damping, dt=1e-3)
        el = time.perf_counter() - t0
        mesh = f"{c.mesh.span_elements}x{c.mesh.chord_elements}"
        rel = " ".join(f"{100 * v:8.4f}%" for v in chk.relative_difference)
        print(f"   {mesh:>7} {chk.n_dof:>5} {damping:>9} {rel} {chk.peak[2]:8.4f} N·m {el:5.1f} s", flush=True)


def rigid_limit(cfg, scenario):
    m = cfg.material
    stiff = solve_modes(dc.replace(cfg, material=Material(m.youngs_modulus * 1e6, m.shear_modulus * 1e6, m.density)))
    tl = scenario.timeline(stiff)
    t_ns = np.arange(0, 1_000_001, dtype=np.int64) * 10_000
    st = tl.state(t_ns)
    loads = HingeLoads.from_model(stiff)
    d = np.abs(loads.moment(st.gamma_ddot, st.eta, st.eta_dot) - loads.rigid_moment(st.gamma_ddot))
    peak = np.abs(loads.rigid_moment(st.gamma_ddot)).max()
    away = ((t_ns > 50_000_000) & (t_ns < 4_200_000_000)) | (t_ns > 4_250_000_000)
    print(f"2. rigid limit, E and G x 1e6 (f1 = {stiff.frequencies_hz[0]:.0f} Hz): max |M_h - I_xx γ̈| / peak = "
          f"{d[away].max() / peak:.2e} outside 50 ms after each command change, {d.max() / peak:.2e} overall")


def sizing(model):
    amp_deg, freq = np.array([10.0, 20.0, 30.0]), np.array([0.5, 1.0, 1.5, 2.0, 2.5, 3.0])
    sz = sine_sizing(model, load_scenario(installed_config("scenario_paper.yaml")).servo, np.radians(amp_deg), freq)
    print("3. steady sine through the paper's servo (ζ_c 0.5, ω_c 6 rad/s), 10 modes ζ 0.07:")
    print("   | A [deg] | f [Hz] | γ amplitude [rad] | peak |M_h| [N·m] | rigid I_xx|γ̈| [N·m] | ratio "
          "| peak |M_h γ̇| [W] | rigid [W] | mean power [W] |")
    print("   |---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for i, a in enumerate(amp_deg):
        for j, f in enumerate(freq):
            print(f"   | {a:g} | {f:g} | {sz.gamma_amplitude[i, j]:.4f} | {sz.peak_moment[i, j]:.4f} | "
                  f"{sz.rigid_peak_moment[i, j]:.4f} | {sz.peak_moment[i, j] / sz.rigid_peak_moment[i, j]:.3f} | "
                  f"{sz.peak_power[i, j]:.4f} | {sz.rigid_peak_power[i, j]:.4f} | {sz.mean_power[i, j]:.2e} |")


def scenario_figure(model, scenario, path):
    tl = scenario.timeline(model)
    st = tl.state(np.arange(0, 10_001, dtype=np.int64) * 1_000_000)
    loads = HingeLoads.from_model(model)
    mh, rig = loads.moment(st.gamma_ddot, st.eta, st.eta_dot), loads.rigid_moment(st.gamma_ddot)
    t = st.t_ns * 1e-9
    n = hinge_numbers(t, st.gamma_dot, mh, rig)
    print("4. the paper scenario (30°, 1 Hz from rest, hold 5° at 4.2 s), 0-10 s:")
    print(f"   peak |M_h| {n.peak_moment:.4f} N·m (rigid {n.rigid_peak_moment:.4f}), RMS {n.rms_moment:.4f} N·m "
          f"(rigid {n.rigid_rms_moment:.4f}), peak |M_h γ̇| {n.peak_power:.4f} W (rigid {n.rigid_peak_power:.4f})")
    print(f"   wrote {plot_hinge_moment(t, mh, rig, path, gamma_dot=st.gamma_dot)}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--full", action="store_true", help="also the paper mesh with dense modal damping (~1.5 min)")
    ap.add_argument("--figure", default=str(ROOT / "docs" / "figures" / "hinge_moment.png"))
    args = ap.parse_args()
    cfg = load_wing_config(installed_config("rrs_wing.yaml"))
    scenario = load_scenario(installed_config("scenario_paper.yaml"))
    model = solve_modes(cfg).with_damping(scenario.modal_damping)
    fe_checks(cfg, args.full)
    rigid_limit(cfg, scenario)
    sizing(model)
    scenario_figure(model, scenario, args.figure)
    assert math.isfinite(model.inertia_hinge)


if __name__ == "__main__":
    main()
