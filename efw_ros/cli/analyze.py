"""``efw analyze``: figures, animation and report of a recorded efw_ros run (a rosbag2 bag)."""
from __future__ import annotations

from ..analysis.bag import read_bag
from ..analysis.report import analyze
from ..core.model_sources import wing_modal_model
from ..interfaces.wire import FLAP_JOINT

HELP = "analyse a recorded run (rosbag2 bag, mcap or sqlite3): figures, GIF, report.md, re-evaluation"


def add_arguments(p) -> None:
    p.add_argument("bag", help="rosbag2 bag directory (efw record or ros2 bag record)")
    p.add_argument("--out", "-o", required=True, help="output directory (created)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--config", default=None, help="the wing node's wing YAML (default: installed rrs_wing.yaml)")
    src.add_argument("--modes", default=None, help="the wing node's modes file (.npz or CalculiX result) instead")
    p.add_argument("--n-modes", type=int, default=None,
                   help="modes kept by the wing node (default: as many as wing/modal_state carries, else 10)")
    p.add_argument("--damping", type=float, nargs="+", default=[0.07],
                   help="the wing node's modal_damping: one value or one per mode (default 0.07)")
    p.add_argument("--cache-dir", default="", help="modal-solve cache (default $EFW_CACHE_DIR or ~/.cache/efw_ros)")
    p.add_argument("--joint-name", default=FLAP_JOINT,
                   help=f"servo_node's joint_name: the joint_states entry that is the flap angle (default {FLAP_JOINT})")
    p.add_argument("--no-gif", action="store_true", help="skip the animated GIF")


def run(args) -> int:
    rec = read_bag(args.bag, joint_name=args.joint_name)
    n_modes = args.n_modes
    if n_modes is None:
        n_modes = int(rec.eta.shape[1]) if rec.eta.size else 10
    model = wing_modal_model(args.config or "", args.modes or "", n_modes, args.damping, args.cache_dir)
    label = args.modes or args.config or "installed rrs_wing.yaml (FEM)"
    result = analyze(rec, args.out, model, gif=not args.no_gif, model_label=label)
    k, r = result.key, result.reevaluation
    for f in result.files:
        print(f"wrote {f}")
    if k is not None:
        print(f"peak elastic displacement {1e3 * k.peak_w:+.3f} mm (node {k.peak_node}) at t = {k.peak_t:.3f} s; "
              f"residual TE tip {1e3 * k.residual_tip_w:+.4f} mm at t = {k.end_t:.2f} s")
    print(f"re-evaluation, largest |recorded - closed form|: gamma {r.gamma:.2e} rad, "
          f"points xyz {r.points_xyz_settled:.2e} m, w {r.points_w_settled:.2e} m "
          f"({r.n_extrapolated} cloud(s) computed before their segment arrived; {r.n_unexplained} unexplained)")
    return 0
