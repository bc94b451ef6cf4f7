"""``efw modes``: natural modes of the wing from its finite-element model."""
from __future__ import annotations

import json

import numpy as np

HELP = "natural frequencies, generalised inertial moments (Eq. 16) and mode shapes of the wing (FEM)"


def add_arguments(parser) -> None:
    parser.add_argument("--config", default=None, help="wing YAML (default: the installed rrs_wing.yaml)")
    parser.add_argument("--modes", type=int, default=None, metavar="N", help="number of modes (default: the config's modes.count)")
    parser.add_argument("--out", default=None, metavar="MODES.npz", help="write the modal model (.npz)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    parser.add_argument("--plot", default=None, metavar="MODES.png", help="plot the first mode shapes (cf. Fig. 7)")


def run(args) -> int:
    from ..fem import assemble, solve_modes
    from ..wing_config import installed_config, load_wing_config

    cfg = load_wing_config(args.config if args.config else installed_config("rrs_wing.yaml"))
    fe = assemble(cfg)
    model = solve_modes(cfg, n_modes=args.modes, fe=fe)
    if args.out:
        model.save(args.out)
    if args.plot:
        from ..plotting import plot_mode_shapes
        plot_mode_shapes(model, args.plot)
    share = float(np.sum(model.gim ** 2) / model.inertia_hinge)
    if args.json:
        print(json.dumps({
            "source": model.source, "input_digest": model.input_digest,
            "grid": list(model.grid), "nodes": model.n_nodes, "free_dof": fe.n_free,
            "frequencies_hz": model.frequencies_hz.tolist(), "omega_rad_s": model.omega.tolist(),
            "gim_kg_m": model.gim.tolist(), "zeta": model.zeta.tolist(),
            "plate_mass_kg": fe.plate_mass, "rod_mass_kg": fe.rod_mass, "total_mass_kg": model.total_mass,
            "inertia_hinge_kg_m2": model.inertia_hinge, "inertia_hinge_physical_kg_m2": fe.inertia_hinge_physical,
            "gim_share": share, "out": args.out, "plot": args.plot,
        }))
        return 0
    ns, nc = model.grid
    print(f"wing modes: {ns} x {nc} elements (span x chord), {model.n_nodes} nodes, {fe.n_free} free DOF")
    print(f"{'mode':>4}  {'f [Hz]':>10}  {'Gamma_r [kg m]':>15}")
    for r in range(model.n_modes):
        print(f"{r + 1:>4}  {model.frequencies_hz[r]:>10.3f}  {model.gim[r]:>+15.5f}")
    print(f"total mass {model.total_mass:.6f} kg (plate {fe.plate_mass:.6f}, rod {fe.rod_mass:.6f})")
    print(f"I_xx (hinge) {model.inertia_hinge:.6f} kg m^2; sum Gamma^2 / I_xx over {model.n_modes} modes = {share:.5f}")
    if args.out:
        print(f"wrote {args.out}")
    if args.plot:
        print(f"wrote {args.plot}")
    return 0
