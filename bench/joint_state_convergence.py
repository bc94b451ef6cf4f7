"""Joint-state input (efw_ros.core.measured.JointStateFollower) against the segment-driven closed form.

The paper's scenario (Table 3: 30°, 1 Hz sine from rest, hold 5° at 4.2 s, ζ_c = 0.5,
ω_c = 6 rad/s) on the paper's wing (config/rrs_wing.yaml, FE, 10 modes, ζ_r = 0.07). The exact
servo response is sampled at 100, 200, 400, 1000 Hz (with and without the rate) and fed to the
follower; the error is max over every node and every 100 Hz cloud stamp (0–10 s) of
|w − w_exact|, w = Σ η_r φ_r (Eq. 61), over the peak |w|. Prints the table (and the observed
order) and writes the figure (``--figure PATH``, default docs/figures/joint_state_convergence.png),
plus the cost per sample.

Run: .venv/bin/python bench/joint_state_convergence.py [--figure PATH]
"""
import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from efw_ros.core.fem import solve_modes  # noqa: E402
from efw_ros.core.measured import JointStateFollower  # noqa: E402
from efw_ros.core.resources import installed_config  # noqa: E402
from efw_ros.core.servo import FlapCommand, Servo  # noqa: E402
from efw_ros.core.timeline import Timeline  # noqa: E402
from efw_ros.core.wing_config import load_wing_config  # noqa: E402

RATES = (100, 200, 400, 1000)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--figure", default=str(ROOT / "docs" / "figures" / "joint_state_convergence.png"))
    args = ap.parse_args()
    model = solve_modes(load_wing_config(installed_config("rrs_wing.yaml")), n_modes=10).with_damping(0.07)
    tl = Timeline.from_model(model, Servo(0.5, 6.0), initial_command=FlapCommand.sine(math.radians(30), 1.0))
    tl.command(4_200_000_000, FlapCommand.hold(math.radians(5)))
    stamps = np.arange(0, 10_000_000_000, 10_000_000)
    exact = model.shapes.T @ tl.state(stamps).eta
    peak = np.abs(exact).max()
    table = {}
    print("joint-state input vs the segment-driven closed form, paper scenario, FE wing, 10 modes")
    print(f"   peak |w| = {peak * 1e3:.3f} mm; error = max over nodes and 100 Hz stamps of |Δw| / peak")
    print(f"   {'rate [Hz]':>10s} {'γ and γ̇':>12s} {'γ only':>12s} {'µs/sample':>10s}")
    for rate in RATES:
        h = 1_000_000_000 // rate
        ts = np.arange(0, 10_000_000_000 + 3 * h, h)
        s = tl.state(ts)
        row = []
        for with_rates in (True, False):
            f = JointStateFollower.from_model(model, max_intervals=20_000)
            t0 = time.perf_counter()
            for k in range(ts.size):
                f.add(int(ts[k]), float(s.gamma[k]), float(s.gamma_dot[k]) if with_rates else None)
            cost = (time.perf_counter() - t0) / ts.size
            row.append(np.abs(model.shapes.T @ f.state(stamps).eta - exact).max() / peak)
        table[rate] = row
        print(f"   {rate:10d} {row[0]:12.2e} {row[1]:12.2e} {cost * 1e6:10.1f}")
    err = np.array([table[r] for r in RATES])
    order = np.diff(np.log(err), axis=0) / np.diff(np.log(1.0 / np.array(RATES)))[:, None]
    print("   observed order (between successive rates): with rates", np.round(order[:, 0], 2),
          "without", np.round(order[:, 1], 2))
    from efw_ros.plotting import pyplot, save_figure
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.0, 3.4), dpi=90)
    r = np.array(RATES, dtype=float)
    ax.loglog(r, err[:, 0], "o-", label="γ and γ̇ sampled (Hermite)")
    ax.loglog(r, err[:, 1], "s-", label="γ only (three-point rate)")
    ax.loglog(r, err[0, 1] * (r / r[0]) ** -2, "k:", lw=1, label="∝ h²")
    ax.loglog(r, err[0, 0] * (r / r[0]) ** -4, "k--", lw=1, label="∝ h⁴")
    ax.axhline(2e-3, color="r", lw=0.8)
    ax.set_xlabel("sample rate [Hz]")
    ax.set_ylabel("max |Δw| / peak |w|")
    ax.set_title("joint-state input vs segment-driven closed form", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    print("   figure:", save_figure(fig, args.figure))


if __name__ == "__main__":
    main()
