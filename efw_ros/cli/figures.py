"""``efw figures``: the paper's figures that need no recording (Fig. 2-3, 7, 8, 11, glide restart)."""
from __future__ import annotations

from ..core.model_sources import modal_model_for
from ..core.resources import installed_config, writable_dir
from ..core.wing_config import load_wing_config
from ..paper.convergence import mode_convergence, plot_mode_convergence
from ..paper.paper_solution import plot_glide_restart
from ..paper.sensitivity import plot_sensitivity
from ..paper.verification import plot_point_force_check, point_force_check
from ..plotting import plot_mode_shapes

HELP = "figures needing no bag: sensitivity maps (Fig. 2-3), mode shapes (Fig. 7), FE check (Fig. 8), mode convergence (Fig. 11)"


def add_arguments(p) -> None:
    p.add_argument("--out", "-o", required=True, help="output directory (created)")
    p.add_argument("--config", default=None, help="wing YAML (default: the installed rrs_wing.yaml)")
    p.add_argument("--cache-dir", default=None, help="modal-solve cache (default $EFW_CACHE_DIR or ~/.cache/efw_ros)")
    p.add_argument("--fig8-dt", type=float, default=1e-3, help="time step of the full-order transient [s] (Fig. 8)")


def run(args) -> int:
    out = writable_dir(args.out)
    cfg = load_wing_config(args.config if args.config else installed_config("rrs_wing.yaml"))
    written = list(plot_sensitivity(out))
    model = modal_model_for(cfg, args.cache_dir)
    written.append(plot_mode_shapes(model, out / "fig7_mode_shapes.png"))
    check = point_force_check(cfg, n_modes=model.n_modes, zeta=float(model.zeta[0]), dt=args.fig8_dt)
    written.append(plot_point_force_check(check, out / "fig8_point_force_check.png"))
    conv = mode_convergence(model)
    written.append(plot_mode_convergence(conv, out / "fig11_mode_convergence.png"))
    written.append(plot_glide_restart(model, out / "glide_restart.png"))
    for f in written:
        print(f"wrote {f}")
    print(f"Fig. 8: {check.n_modes}-mode closed form vs full-order transient ({check.n_dof} DOF) at node "
          f"{check.node}: largest difference {1e3 * check.max_difference:.4f} mm = "
          f"{100 * check.relative_difference:.2f} % of the {1e3 * check.peak:.3f} mm peak")
    k = 2 if conv.peak_rel_diff.size > 2 else conv.peak_rel_diff.size - 1
    print(f"Fig. 11: node {conv.node}, peak with {k + 1} modes within {100 * conv.peak_rel_diff[k]:.3f} % "
          f"of {conv.peak_rel_diff.size} modes")
    return 0
