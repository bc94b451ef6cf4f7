#!/usr/bin/env python3
"""Modal-solve time of efw_ros.core.fem.solve_modes against CalculiX (ccx *FREQUENCY, S8R + B32R) for
the paper's wing (config/rrs_wing.yaml) on 25×15, 50×30 and 100×60 meshes, and the 25×15
comparison ours / CalculiX / paper (f, MAC, Γ).

    .venv/bin/python bench/bench_modes.py [--no-ccx-fine] [--repeat N]

Times: efw_ros best of --repeat runs (the 100×60 solve once); ccx one run (OMP_NUM_THREADS=1),
wall time of the ccx process only (deck writing and reading excluded).
"""
import argparse
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from efw_ros.core import calculix  # noqa: E402
from efw_ros.core.fem import solve_modes  # noqa: E402
from efw_ros.core.wing_config import Mesh, load_wing_config  # noqa: E402

PAPER_F = [2.56, 6.81, 16.57, 27.11, 44.33, 59.24, 68.65, 71.97, 102.52]      # Table 1 w/o mode 6
PAPER_GIM = [0.1837, -0.0334, -0.0178, 0.0092, 0.0064, 0.0007, 0.0027, -0.0011, -0.0032]


def best_time(fn, repeat):
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-ccx-fine", action="store_true", help="skip the 100x60 CalculiX run (~35 s)")
    ap.add_argument("--repeat", type=int, default=3, help="efw_ros solves per mesh (best time)")
    args = ap.parse_args(argv)
    base = load_wing_config(ROOT / "config" / "rrs_wing.yaml")
    n = base.modes.count
    rows, results = [], {}
    for ns, nc in ((25, 15), (50, 30), (100, 60)):
        cfg = replace(base, mesh=Mesh(span_elements=ns, chord_elements=nc))
        t_fem, fem = best_time(lambda cfg=cfg: solve_modes(cfg), 1 if ns >= 100 else args.repeat)
        ccx, t_ccx = None, float("nan")
        if not (ns >= 100 and args.no_ccx_fine):
            with tempfile.TemporaryDirectory(prefix="efw_bench_ccx_") as work:
                ccx, t_ccx = calculix.solve_modes_ccx(cfg, work, n_modes=n)
        results[(ns, nc)] = (fem, ccx)
        rows.append((f"{ns}x{nc}", fem.nodes.shape[0], t_fem, t_ccx))

    print(f"Modal solve, {n} out-of-plane modes (ccx asks for {calculix.eigenpairs_requested(n)} eigenpairs)")
    print(f"{'mesh':>8} {'FE nodes':>9} {'efw_ros [s]':>12} {'ccx [s]':>9} {'ccx/efw_ros':>12}")
    for mesh, nn, tf, tc in rows:
        ratio = tc / tf if tc == tc else float("nan")
        tcs = f"{tc:9.2f}" if tc == tc else f"{'skipped':>9}"
        print(f"{mesh:>8} {nn:9d} {tf:12.3f} {tcs} {ratio:12.1f}")

    print("\nFrequencies [Hz] by mesh (efw_ros / ccx)")
    print(f"{'mode':>4} " + " ".join(f"{m[0]:>19}" for m in rows))
    for r in range(n):
        cells = []
        for key in results:
            fem, ccx = results[key]
            c = f"{ccx.frequencies_hz[r]:8.3f}" if ccx is not None else f"{'-':>8}"
            cells.append(f"{fem.frequencies_hz[r]:8.3f} / {c}")
        print(f"{r + 1:4d} " + " ".join(f"{c:>19}" for c in cells))

    fem, ccx = results[(25, 15)]
    a, b = fem.shapes, ccx.shapes
    mac = np.sum(a * b, axis=1) ** 2 / (np.sum(a * a, axis=1) * np.sum(b * b, axis=1))
    sign = np.sign(np.sum(a * b, axis=1))
    print("\n25x15: efw_ros vs CalculiX vs the paper (Table 1 without the in-plane 6th mode; Table 2)")
    print(f"{'mode':>4} {'f ours':>8} {'f ccx':>8} {'f paper':>8} {'ours/ccx-1':>10} {'MAC':>7}"
          f" {'Γ ours':>9} {'Γ ccx':>9} {'Γ paper':>8}")
    for r in range(n):
        pf = f"{PAPER_F[r]:8.2f}" if r < len(PAPER_F) else f"{'-':>8}"
        pg = f"{PAPER_GIM[r]:+8.4f}" if r < len(PAPER_GIM) else f"{'-':>8}"
        print(f"{r + 1:4d} {fem.frequencies_hz[r]:8.3f} {ccx.frequencies_hz[r]:8.3f} {pf}"
              f" {100 * (fem.frequencies_hz[r] / ccx.frequencies_hz[r] - 1):+9.2f}% {mac[r]:7.4f}"
              f" {fem.gim[r]:+9.5f} {sign[r] * ccx.gim[r]:+9.5f} {pg}")
    print(f"total mass [kg]: ours {fem.total_mass:.6f}  ccx {ccx.total_mass:.6f};"
          f"  ∫y²dm [kg·m²]: ours {fem.inertia_hinge:.6f}  ccx {ccx.inertia_hinge:.6f}")
    print("(Γ ccx: sign aligned to ours by the shapes; eigenvector signs are arbitrary)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
