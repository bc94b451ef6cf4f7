"""``efw sizing``: steady-state hinge moment and power of a sine command grid, in closed form."""
from __future__ import annotations

import math
import sys

import numpy as np

from ..analysis.hinge_figures import plot_sizing_heatmap
from ..core.errors import InputError, require_array, require_finite
from ..core.hinge import sine_sizing
from ..core.model_sources import load_modal_model, modal_model_for
from ..core.resources import installed_config
from ..core.servo import Servo
from ..core.wing_config import load_wing_config

HELP = ("servo sizing: steady-state peak hinge moment and power for a grid of sine commands "
        "(amplitude x frequency), elastic and rigid wing, in closed form")
MAX_GRID = 100_000


def add_arguments(p) -> None:
    src = p.add_mutually_exclusive_group()
    src.add_argument("--config", default=None, metavar="WING_YAML",
                     help="wing YAML: FEM modes, cached (default: the installed rrs_wing.yaml)")
    src.add_argument("--model", default=None, metavar="FILE",
                     help="modal model file: .npz, tables .yaml (needs inertia_hinge_kg_m2), CalculiX .dat/.frd")
    p.add_argument("--n-modes", type=int, default=None, metavar="N", help="use only the first N modes")
    p.add_argument("--damping", type=float, default=None, metavar="ZETA",
                   help="modal damping ratio for every mode (default: the model's)")
    p.add_argument("--amplitude-deg", default="10,20,30", metavar="LIST",
                   help="command amplitudes [deg], comma-separated (default 10,20,30)")
    p.add_argument("--frequency-hz", default="0.5,1,1.5,2,2.5,3", metavar="LIST",
                   help="command frequencies [Hz], comma-separated (default 0.5,1,1.5,2,2.5,3)")
    p.add_argument("--zeta-c", type=float, default=0.5, help="servo damping ratio ζ_c (default 0.5, the paper's)")
    p.add_argument("--omega-c", type=float, default=6.0, help="servo natural frequency ω_c [rad/s] (default 6)")
    p.add_argument("--csv", default=None, metavar="FILE", help="write the table as CSV")
    p.add_argument("--plot", default=None, metavar="PNG", help="write the heat maps")


def parse_list(field: str, text: str):
    """Comma-separated numbers, strictly increasing, finite and >= 0 (InputError naming ``field``)."""
    parts = [s.strip() for s in str(text).split(",")]
    if not parts or any(s == "" for s in parts):
        raise InputError(field, f"expected comma-separated numbers, got {text!r}")
    try:
        values = [float(s) for s in parts]
    except ValueError:
        raise InputError(field, f"expected comma-separated numbers, got {text!r}") from None
    a = require_array(field, values, nonnegative=True)
    if np.any(np.diff(a) <= 0):
        raise InputError(field, f"values must increase strictly, got {text!r}")
    return a


def run(args) -> int:
    amp_deg = parse_list("--amplitude-deg", args.amplitude_deg)
    freq = parse_list("--frequency-hz", args.frequency_hz)
    if amp_deg.size * freq.size > MAX_GRID:
        raise InputError("--frequency-hz", f"{amp_deg.size} x {freq.size} grid points (limit {MAX_GRID})")
    servo = Servo(zeta_c=require_finite("--zeta-c", args.zeta_c, nonnegative=True),
                  omega_c=require_finite("--omega-c", args.omega_c, positive=True))
    if args.model:
        model = load_modal_model(args.model)
        source = args.model
    else:
        source = args.config or installed_config("rrs_wing.yaml")
        model = modal_model_for(load_wing_config(source))
    if args.n_modes is not None:
        model = model.truncated(args.n_modes)
    if args.damping is not None:
        z = require_finite("--damping", args.damping, nonnegative=True)
        if not z < 1.0:
            raise InputError("--damping", f"must be in [0, 1), got {z}")
        model = model.with_damping(z)
    sz = sine_sizing(model, servo, np.radians(amp_deg), freq)

    cols = ["amplitude_deg", "amplitude_rad", "frequency_hz", "gamma_amplitude_rad", "peak_hinge_moment",
            "rigid_peak_hinge_moment", "peak_hinge_power", "rigid_peak_hinge_power", "mean_hinge_power"]
    rows = []
    for i, a in enumerate(amp_deg):
        for j, f in enumerate(freq):
            rows.append([a, sz.amplitude[i], f, sz.gamma_amplitude[i, j], sz.peak_moment[i, j],
                         sz.rigid_peak_moment[i, j], sz.peak_power[i, j], sz.rigid_peak_power[i, j],
                         sz.mean_power[i, j]])
    print(f"efw sizing: {source}, {model.n_modes} modes, I_xx {model.inertia_hinge:.6g} kg m^2; "
          f"servo zeta_c {servo.zeta_c:g}, omega_c {servo.omega_c:g} rad/s; steady state of A sin(2 pi f t)")
    print(f"{'A [deg]':>8} {'f [Hz]':>7} {'gamma [rad]':>11} {'|M_h| [N m]':>12} {'rigid':>9} {'ratio':>6} "
          f"{'|P| [W]':>9} {'rigid':>9} {'mean P [W]':>10}")
    for r in rows:
        ratio = r[4] / r[5] if r[5] > 0 else math.nan
        print(f"{r[0]:>8.4g} {r[2]:>7.4g} {r[3]:>11.5f} {r[4]:>12.5f} {r[5]:>9.5f} {ratio:>6.3f} "
              f"{r[6]:>9.5f} {r[7]:>9.5f} {r[8]:>10.3e}")
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            fh.write(",".join(cols) + "\n")
            np.savetxt(fh, np.array(rows), delimiter=",", fmt="%.17g")
        print(f"wrote {args.csv}")
    if args.plot:
        print(f"wrote {plot_sizing_heatmap(sz, args.plot)}")
    sys.stdout.flush()
    return 0
