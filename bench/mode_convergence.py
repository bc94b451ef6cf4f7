"""Mode-count convergence like the paper's Fig. 11: the elastic displacement z^E (w, +z up) of the
most-displaced node of the FEM wing (config/rrs_wing.yaml) over the paper's scenario (Table 3,
10 s) with 1..10 modes, via efw_ros.paper.convergence.mode_convergence (exact timeline).

Prints max|z^E| per mode count and the relative differences to 10 modes (of the peak, and the
largest difference of the history), and writes docs/figures/mode_convergence.png. The paper's
Table 1/2 model has no mode shapes, so it cannot be used here.

Run: .venv/bin/python bench/mode_convergence.py [--out docs/figures/mode_convergence.png]
"""
import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from efw_ros.core.model_sources import modal_model_for  # noqa: E402
from efw_ros.core.wing_config import load_wing_config  # noqa: E402
from efw_ros.paper.convergence import mode_convergence, plot_mode_convergence  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "figures" / "mode_convergence.png"))
    args = ap.parse_args(argv)
    model = modal_model_for(load_wing_config(ROOT / "config" / "rrs_wing.yaml"))
    c0 = time.perf_counter()
    res = mode_convergence(model)
    c1 = time.perf_counter()
    x, y = res.node_xy
    print(f"FEM wing, {model.n_modes} modes, {res.t.size} samples over {res.t[-1]:.1f} s: {c1 - c0:.3f} s")
    print(f"most-displaced node: {res.node} (x = {x:.3f} m aft of the LE, y = {y:.3f} m span)")
    print(f"{'modes':>5} {'max|z_E| [mm]':>14} {'|d max|/max10 [%]':>18} {'max|d z(t)|/max10 [%]':>22}")
    for k in range(res.z.shape[0]):
        print(f"{k + 1:5d} {res.peak[k] * 1e3:14.4f} {res.peak_rel_diff[k] * 100:18.4f} {res.history_rel_diff[k] * 100:22.4f}")
    plot_mode_convergence(res, args.out)
    print(f"wrote {args.out} ({Path(args.out).stat().st_size // 1024} kB)")


if __name__ == "__main__":
    main()
