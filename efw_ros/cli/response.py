"""``efw response``: the exact closed-form servo and modal response over a scenario, as CSV."""
from __future__ import annotations

import sys

import numpy as np

from ..core.errors import InputError, require_finite
from ..core.hinge import HingeLoads, hinge_power
from ..core.model_sources import load_modal_model, modal_model_for
from ..core.resources import installed_config
from ..core.scenario import load_scenario, seconds_to_ns
from ..core.wing_config import load_wing_config

HELP = "exact closed-form response (γ, γ̇, γ̈, η_r, hinge moment and power) over a scenario, written as CSV"


def add_arguments(p) -> None:
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--modes", metavar="FILE", help="modal model: .npz, tables .yaml (config/paper_modes.yaml), CalculiX .dat/.frd")
    src.add_argument("--config", metavar="WING_YAML", help="wing YAML: FEM modes (cached)")
    p.add_argument("--scenario", metavar="YAML", default=None,
                   help="scenario YAML (default: the installed config/scenario_paper.yaml); "
                        "its modal_damping, if set, overrides the modes' damping")
    p.add_argument("--t-end", type=float, default=None, help="end time [s] (default: the scenario's t_end, else 10)")
    p.add_argument("--dt", type=float, default=0.001, help="output step [s] (default 0.001)")
    p.add_argument("--n-modes", type=int, default=None, help="use only the first N modes")
    p.add_argument("--csv", metavar="FILE", default="-", help="output CSV (default: stdout)")


def run(args) -> int:
    if args.modes is not None:
        model = load_modal_model(args.modes)
    else:
        model = modal_model_for(load_wing_config(args.config))
    if args.n_modes is not None:
        model = model.truncated(args.n_modes)
    scenario = load_scenario(args.scenario if args.scenario else installed_config("scenario_paper.yaml"))
    t_end = args.t_end if args.t_end is not None else (scenario.t_end or 10.0)
    t_end = require_finite("--t-end", t_end, positive=True)
    dt = require_finite("--dt", args.dt, positive=True)
    end_ns, dt_ns = seconds_to_ns("--t-end", t_end), seconds_to_ns("--dt", dt)
    if dt_ns < 1:
        raise InputError("--dt", f"must be at least 1 ns, got {dt}")
    n_t = end_ns // dt_ns + 1
    if n_t > 20_000_000:
        raise InputError("--dt", f"{n_t} output rows (limit 20,000,000): choose a larger --dt or a smaller --t-end")
    timeline = scenario.timeline(model)
    n = model.n_modes
    # the hinge moment needs the damping the timeline runs with (η̈ from Eq. 15)
    loads = HingeLoads.from_model(model if scenario.modal_damping is None else model.with_damping(scenario.modal_damping))
    header = (["t", "gamma", "gamma_dot", "gamma_ddot"] + [f"eta_{r + 1}" for r in range(n)]
              + ["hinge_moment", "hinge_power"])
    fmt = ["%.15g"] + ["%.17g"] * (5 + n)
    try:
        out = sys.stdout if args.csv == "-" else open(args.csv, "w", newline="")
    except OSError as exc:
        raise InputError("--csv", f"cannot write {args.csv}: {exc.strerror or exc}") from None
    if "torque_x" not in loads.available:
        print("efw response: note: hinge_moment and hinge_power are nan: the modal model has no "
              "inertia_hinge (I_xx)", file=sys.stderr)
    try:
        out.write(",".join(header) + "\n")
        for i0 in range(0, n_t, 100_000):               # blocks: bounded memory for long runs
            t_ns = np.arange(i0, min(n_t, i0 + 100_000), dtype=np.int64) * dt_ns
            st = timeline.state(t_ns)
            mh = loads.moment(st.gamma_ddot, st.eta, st.eta_dot)
            np.savetxt(out, np.column_stack([t_ns * 1e-9, st.gamma, st.gamma_dot, st.gamma_ddot, st.eta.T, mh,
                                             hinge_power(mh, st.gamma_dot)]), delimiter=",", fmt=fmt)
    finally:
        if out is not sys.stdout:
            out.close()
    if args.csv != "-":
        print(f"efw response: wrote {n_t} rows x {len(header)} columns to {args.csv}", file=sys.stderr)
    return 0
