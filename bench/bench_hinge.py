"""Per-call cost of the hinge loads (efw_ros.core.hinge), 10 modes of the paper's wing.

1. One instant, the node's path: HingeLoads.wrench(γ, γ̇, γ̈, η, η̇) (6 components in
   wing_hinge) and HingeLoads.moment (M_h alone), with η, η̇ as a Timeline.state returns them.
2. For scale: Timeline.state of one instant (what the node already computes for the cloud).
3. Many instants (10,000) at once: wrench and moment per instant.
4. sine_sizing of a 10 x 10 command grid.

The machine is shared: figures vary by ~2x between runs; medians of 7 rounds are printed.
Run: .venv/bin/python bench/bench_hinge.py
"""
import math
import statistics
import sys
import timeit
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from efw_ros.core.hinge import HingeLoads, sine_sizing  # noqa: E402
from efw_ros.core.model_sources import modal_model_for  # noqa: E402
from efw_ros.core.resources import installed_config  # noqa: E402
from efw_ros.core.scenario import load_scenario  # noqa: E402
from efw_ros.core.servo import Servo  # noqa: E402
from efw_ros.core.wing_config import load_wing_config  # noqa: E402


def per_call_us(fn, number):
    return statistics.median(timeit.repeat(fn, number=number, repeat=7)) / number * 1e6


def main():
    model = modal_model_for(load_wing_config(installed_config("rrs_wing.yaml"))).with_damping(0.07)
    tl = load_scenario(installed_config("scenario_paper.yaml")).timeline(model)
    loads = HingeLoads.from_model(model)
    s = tl.state(1_234_567_890)
    print(f"hinge loads, {model.n_modes} modes (medians of 7 rounds)")
    w = per_call_us(lambda: loads.wrench(s.gamma, s.gamma_dot, s.gamma_ddot, s.eta, s.eta_dot), 20000)
    m = per_call_us(lambda: loads.moment(s.gamma_ddot, s.eta, s.eta_dot), 20000)
    st = per_call_us(lambda: tl.state(1_234_567_890), 5000)
    print(f"  one instant: wrench (6 components, wing_hinge) {w:6.2f} us/call")
    print(f"  one instant: moment (M_h only)                 {m:6.2f} us/call")
    print(f"  for scale: Timeline.state of one instant       {st:6.2f} us/call")
    t_ns = np.arange(10_000, dtype=np.int64) * 1_000_000
    sa = tl.state(t_ns)
    wa = per_call_us(lambda: loads.wrench(sa.gamma, sa.gamma_dot, sa.gamma_ddot, sa.eta, sa.eta_dot), 20) / 1e4
    ma = per_call_us(lambda: loads.moment(sa.gamma_ddot, sa.eta, sa.eta_dot), 50) / 1e4
    print(f"  10,000 instants at once: wrench {1e3 * wa:6.1f} ns/instant, moment {1e3 * ma:6.1f} ns/instant")
    amp, freq = np.radians(np.linspace(5, 50, 10)), np.linspace(0.25, 5, 10)
    sz = per_call_us(lambda: sine_sizing(model, Servo(0.5, 6.0), amp, freq), 200)
    print(f"  sine_sizing of a 10 x 10 grid: {sz:6.1f} us")
    assert math.isfinite(w)


if __name__ == "__main__":
    main()
