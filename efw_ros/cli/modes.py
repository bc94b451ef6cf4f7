"""``efw modes``: natural modes of the wing from its finite-element model, or of a modal model file."""
from __future__ import annotations

import json
import math

import numpy as np

from ..core.errors import InputError
from ..core.fem import assemble, solve_modes
from ..core.model_sources import load_modal_model
from ..core.resources import installed_config
from ..core.wing_config import load_wing_config
from ..plotting import plot_mode_shapes

HELP = ("natural frequencies, generalised inertial moments (Eq. 16) and mode shapes of the wing (FEM), "
        "or of a modal model file")


def add_arguments(parser) -> None:
    src = parser.add_mutually_exclusive_group()
    src.add_argument("--config", default=None, help="wing YAML (default: the installed rrs_wing.yaml)")
    src.add_argument("--model", default=None, metavar="FILE",
                     help="list a modal model file instead: .npz (--out), tables .yaml, CalculiX .dat/.frd")
    parser.add_argument("--modes", type=int, default=None, metavar="N", help="number of modes (default: the config's modes.count)")
    parser.add_argument("--out", default=None, metavar="MODES.npz", help="write the modal model (.npz)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    parser.add_argument("--plot", default=None, metavar="MODES.png", help="plot the first mode shapes (cf. Fig. 7)")


def _finite(v):
    return None if v is None or not math.isfinite(v) else float(v)


def run(args) -> int:
    fe = None
    if args.model:
        model = load_modal_model(args.model)
        if args.modes is not None:
            if not 1 <= args.modes <= model.n_modes:
                raise InputError("--modes", f"must be in 1..{model.n_modes} for {args.model}, got {args.modes}")
            model = model.truncated(args.modes)
    else:
        cfg = load_wing_config(args.config if args.config else installed_config("rrs_wing.yaml"))
        fe = assemble(cfg)
        model = solve_modes(cfg, n_modes=args.modes, fe=fe)
    if args.out:
        try:
            model.save(args.out)
        except OSError as exc:
            raise InputError("--out", f"cannot write {args.out}: {exc.strerror or exc}") from None
    if args.plot:
        try:
            plot_mode_shapes(model, args.plot)
        except OSError as exc:
            raise InputError("--plot", f"cannot write {args.plot}: {exc.strerror or exc}") from None
    share = float(np.sum(model.gim ** 2) / model.inertia_hinge) if math.isfinite(model.inertia_hinge) else None
    if args.json:
        out = {
            "source": model.source, "input_digest": model.input_digest,
            "grid": None if model.grid is None else list(model.grid),
            "nodes": model.n_nodes if model.nodes is not None else 0,
            "frequencies_hz": model.frequencies_hz.tolist(), "omega_rad_s": model.omega.tolist(),
            "gim_kg_m": model.gim.tolist(), "zeta": model.zeta.tolist(),
            "total_mass_kg": _finite(model.total_mass), "inertia_hinge_kg_m2": _finite(model.inertia_hinge),
            "gim_share": share, "out": args.out, "plot": args.plot,
        }
        if fe is not None:
            out.update(free_dof=fe.n_free, plate_mass_kg=fe.plate_mass, rod_mass_kg=fe.rod_mass,
                       inertia_hinge_physical_kg_m2=fe.inertia_hinge_physical)
        print(json.dumps(out))
        return 0
    if fe is not None:
        ns, nc = model.grid
        print(f"wing modes: {ns} x {nc} elements (span x chord), {model.n_nodes} nodes, {fe.n_free} free DOF")
    else:
        nodes = f"{model.n_nodes} nodes" if model.nodes is not None else "no mode shapes"
        print(f"modal model {args.model}: {model.source}, {model.n_modes} modes, {nodes}")
    print(f"{'mode':>4}  {'f [Hz]':>10}  {'Gamma_r [kg m]':>15}  {'zeta_r':>7}")
    for r in range(model.n_modes):
        print(f"{r + 1:>4}  {model.frequencies_hz[r]:>10.3f}  {model.gim[r]:>+15.5f}  {model.zeta[r]:>7.4f}")
    if fe is not None:
        print(f"total mass {model.total_mass:.6f} kg (plate {fe.plate_mass:.6f}, rod {fe.rod_mass:.6f})")
    elif math.isfinite(model.total_mass):
        print(f"total mass {model.total_mass:.6f} kg")
    if share is not None:
        print(f"I_xx (hinge) {model.inertia_hinge:.6f} kg m^2; sum Gamma^2 / I_xx over {model.n_modes} modes = {share:.5f}")
    if args.out:
        print(f"wrote {args.out}")
    if args.plot:
        print(f"wrote {args.plot}")
    return 0
