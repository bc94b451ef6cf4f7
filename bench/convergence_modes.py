"""Mesh convergence of the wing's FEM modes (BFS plate + rod): prints the first 9 out-of-plane
frequencies and Γ_r for 25×15, 50×30 and 100×60 elements beside the paper's Tables 1–2, as a
Markdown table (docs/modes.md), plus the solve times.

    .venv/bin/python bench/convergence_modes.py [--config config/rrs_wing.yaml]
"""
import argparse
import dataclasses as dc
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from efw_ros.core.fem import assemble, solve_modes  # noqa: E402
from efw_ros.core.wing_config import Mesh, Support, load_wing_config  # noqa: E402

PAPER_F = [2.56, 6.81, 16.57, 27.11, 44.33, 59.24, 68.65, 71.97, 102.52]  # Table 1 without mode 6
PAPER_GIM = [0.1837, -0.0334, -0.0178, 0.0092, 0.0064, 0.0007, 0.0027, -0.0011, -0.0032]
MESHES = [(25, 15), (50, 30), (100, 60)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", default=str(Path(__file__).resolve().parents[1] / "config" / "rrs_wing.yaml"))
    args = ap.parse_args()
    cfg = load_wing_config(args.config)
    res = {}
    for ns, nc in MESHES:
        c = dc.replace(cfg, mesh=Mesh(ns, nc))
        t0 = time.perf_counter()
        fe = assemble(c)
        m = solve_modes(c, n_modes=10, fe=fe)
        res[(ns, nc)] = (m, fe, time.perf_counter() - t0)
    head = " | ".join(f"{ns}×{nc}" for ns, nc in MESHES)
    print(f"| mode | paper [Hz] | {head} | 25×15 vs paper |")
    print("|---|---|" + "---|" * len(MESHES) + "---|")
    for r in range(9):
        fs = [res[k][0].frequencies_hz[r] for k in MESHES]
        print(f"| {r + 1} | {PAPER_F[r]:.2f} | " + " | ".join(f"{f:.3f}" for f in fs)
              + f" | {100 * (fs[0] / PAPER_F[r] - 1):+.2f} % |")
    rel = res[MESHES[0]][0].frequencies_hz[:9] / np.array(PAPER_F) - 1
    print(f"\n25×15 vs paper: rms {100 * np.sqrt(np.mean(rel ** 2)):.2f} %, max |Δ| {100 * np.max(np.abs(rel)):.2f} %")
    print("\n| mode | paper Γ [kg·m] | " + " | ".join(f"{ns}×{nc}" for ns, nc in MESHES) + " |")
    print("|---|---|" + "---|" * len(MESHES))
    for r in range(9):
        print(f"| {r + 1} | {PAPER_GIM[r]:+.4f} | " + " | ".join(f"{res[k][0].gim[r]:+.5f}" for k in MESHES) + " |")
    print()
    for k in MESHES:
        m, fe, dt = res[k]
        share = np.sum(m.gim ** 2) / m.inertia_hinge
        print(f"{k[0]}×{k[1]}: {fe.n_free} free DOF, solve {dt:.2f} s, mass {fe.total_mass:.6f} kg, "
              f"I_xx {fe.inertia_hinge:.6f} (physical {fe.inertia_hinge_physical:.6f}) kg·m², 10-mode share {share:.5f}")
    whole = dc.replace(cfg, support=Support(clamped=(0.0, cfg.plate.chord), pinned=(0.0, 0.0)))
    print(f"whole-root clamp, 25×15: f1 = {solve_modes(whole, n_modes=1).frequencies_hz[0]:.3f} Hz (CalculiX S8R: 4.04)")


if __name__ == "__main__":
    main()
