"""The whole analysis of a recorded run (``efw analyze``, ``efw demo``): read the bag, re-evaluate
it, the key numbers, the servo-sizing numbers of the hinge moment, the figures and the GIF, and
``report.md`` with the numbers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from ..core.errors import InputError
from ..core.hinge import HingeLoads, HingeNumbers, hinge_numbers
from ..core.resources import writable_dir
from ..core.timeline import NS
from ..interfaces.topics import HINGE_WRENCH, JOINT_STATES, MODAL_STATE, POINTS, topic_namespace
from .bag import Recording, read_bag
from .figures import animate, plot_first_cycle, plot_flap_angle, plot_node_histories
from .hinge_figures import plot_hinge_moment
from .key_numbers import HINGE_STEP_NS, KeyNumbers, hinge_series, key_numbers, sample_nodes, scenario_start_ns
from .reevaluation import POINT_TOL, W_TOL, WRENCH_TOL, JointStateReplay, Reevaluation, check_model, reevaluate, replay


@dataclass
class Analysis:
    """What ``analyze`` found and wrote."""

    recording: Recording
    key: Optional[KeyNumbers]
    reevaluation: Reevaluation
    nodes: Dict[str, int]
    files: List[Path]
    segments: list
    hinge: Optional[HingeNumbers] = None     # servo sizing over [t_ref, end of the recording]
    hinge_span_s: float = math.nan           # that span [s]


def analyze(bag, out_dir, model, *, gif: bool = True, model_label: str = "") -> Analysis:
    """Read ``bag`` (a path or a Recording), re-evaluate it against ``model`` and write the figures
    and report.md into ``out_dir`` (created). Bad input raises InputError."""
    rec = bag if isinstance(bag, Recording) else read_bag(bag)
    out = writable_dir(out_dir)
    check_model(rec, model)
    follower = replay(rec, model)           # the segments, or the recorded joint_states (input: joint_states)
    # the segments in force (the chained history): a trajectory's pieces replaced by a later
    # command (version 2 bags) are not among them
    segments = [] if isinstance(follower, JointStateReplay) else follower.timeline.segments
    reev = reevaluate(rec, model, follower)
    nodes = sample_nodes(model)
    t_end = max([int(a[-1]) for a in (rec.joint_t_ns, rec.points_t_ns, rec.modal_t_ns) if a.size], default=0)
    if isinstance(follower, JointStateReplay):
        timeline = follower.follower
        t_ref, t_end = timeline.start_ns, min(t_end, timeline.end_ns)     # times from the first sample
    else:
        timeline, t_ref = follower.timeline, scenario_start_ns(segments)
    files = [plot_flap_angle(rec, segments, t_ref, out / "demo_flap_angle.png")]
    hinge, span = None, math.nan
    if "torque_x" in HingeLoads.from_model(model).available and t_end > t_ref + HINGE_STEP_NS:
        try:
            hs = hinge_series(timeline, model, t_ref, t_end)
        except InputError:      # joint states with a gap: the state across it is unknown
            hs = None
        if hs is not None:
            hinge, span = hinge_numbers(hs.t, hs.gamma_dot, hs.hinge_moment, hs.rigid_moment), float(hs.t[-1])
            files.append(plot_hinge_moment(hs.t, hs.hinge_moment, hs.rigid_moment, out / "hinge_moment.png",
                                           gamma_dot=hs.gamma_dot))
    key = None
    if rec.points_t_ns.size:
        key = key_numbers(rec.points_t_ns, rec.points[:, :, 3].astype(np.float64), nodes, t_ref)
        files.append(plot_node_histories(rec, nodes, model, t_ref, out / "demo_node_histories.png"))
        files.append(plot_first_cycle(rec, segments, model, t_ref, out / "demo_first_cycle.png"))
        if gif:
            files.append(animate(rec, model, t_ref, out / "demo_wing.gif"))
    result = Analysis(rec, key, reev, nodes, files, segments, hinge, span)
    report = out / "report.md"
    report.write_text(render_report(result, model, model_label))
    files.append(report)
    return result


def sizing_line(h: HingeNumbers) -> str:
    """One line of the servo-sizing numbers (efw analyze, efw demo)."""
    return (f"servo sizing: peak |M_h| {h.peak_moment:.4f} N·m (rigid wing {h.rigid_peak_moment:.4f}), "
            f"RMS {h.rms_moment:.4f} N·m ({h.rigid_rms_moment:.4f}), peak power {h.peak_power:.4f} W "
            f"({h.rigid_peak_power:.4f})")


def _mm(v: float) -> str:
    return f"{1e3 * v:+.3f} mm"


def render_report(a: Analysis, model, model_label: str = "") -> str:
    """report.md: message counts and rates, the servo segments, key numbers, re-evaluation."""
    rec, k, r = a.recording, a.key, a.reevaluation
    measured = r.input == "joint_states"
    t_ref = int(rec.joint_t_ns[0]) if measured else scenario_start_ns(a.segments)
    title = rec.path.name + (f" {rec.namespace}" if rec.namespace not in (None, "/") else "")
    lines = [f"# efw_ros run: {title}", "",
             f"Bag `{rec.path}` ({rec.storage}), {(rec.bag_end_ns - rec.bag_start_ns) * NS:.2f} s recorded. "
             f"Modal model: {model_label or model.source}, {model.n_modes} modes, {model.n_nodes} nodes "
             f"(f1 = {model.frequencies_hz[0]:.3f} Hz), the {rec.side} wing. Times are from the first "
             f"{'joint_states sample' if measured else 'command'} (t = 0).", "",
             "## Messages", "", "| topic | messages | rate from the stamps [Hz] |", "|---|---:|---:|"]
    stamps = {rec.topic_names.get(JOINT_STATES): rec.joint_t_ns, rec.topic_names.get(POINTS): rec.points_t_ns,
              rec.topic_names.get(MODAL_STATE): rec.modal_t_ns, rec.topic_names.get(HINGE_WRENCH): rec.wrench_t_ns}
    for topic, n in rec.counts.items():
        if rec.namespace is not None and topic_namespace(topic) not in (None, rec.namespace):
            continue                                  # another wing's
        t = stamps.get(topic)
        rate = f"{(t.size - 1) / ((t[-1] - t[0]) * NS):.1f}" if t is not None and t.size > 2 else ""
        lines.append(f"| `{topic}` | {n} | {rate} |")
    if measured:
        lines += ["", "## Input: measured joint_states", "",
                  f"A joint-state-driven wing (wing_node `input: joint_states`: no `servo/segment` in the bag), replayed "
                  f"from the {r.n_samples} recorded samples through `JointStateFollower` (Hermite γ, every mode exact "
                  f"per interval, at rest at the first sample; docs/nodes.md \"The two inputs\"): "
                  f"{r.n_samples_rejected} sample(s) rejected, {r.n_restarts} restart(s) at rest after a gap, "
                  f"{r.n_uncovered} wing message(s) stamped outside the samples' span (not compared)."]
    else:
        lines += ["", "## Servo segments", "", "| t0 [s] | command | γ0 [deg] | γ̇0 [deg/s] |", "|---:|---|---:|---:|"]
    for seg in a.segments:
        c = seg.command
        what = (f"polynomial of degree {c.degree} from {math.degrees(c.offset):.3f}° (trajectory piece)"
                if c.coefficients else
                f"hold {math.degrees(c.constant_value):.3f}°" if c.is_constant else
                f"sine {math.degrees(c.amplitude):.3f}° at {c.frequency_hz:g} Hz, offset "
                f"{math.degrees(c.offset):.3f}°, phase {c.phase:.4f} rad")
        lines.append(f"| {(seg.t0_ns - t_ref) * NS:.4f} | {what} (ζ_c {seg.servo.zeta_c:g}, ω_c {seg.servo.omega_c:g} rad/s)"
                     f" | {math.degrees(seg.gamma0):.4f} | {math.degrees(seg.gamma_dot0):.4f} |")
    if k is not None:
        inv = {v: n for n, v in a.nodes.items()}
        pk = inv.get(k.peak_node, f"node {k.peak_node}")
        lines += ["", "## Key numbers (recorded wing/points)", "",
                  f"- peak elastic displacement: {_mm(k.peak_w)} at {pk} (node {k.peak_node}), t = {k.peak_t:.3f} s",
                  f"- peak TE tip deflection: {_mm(k.tip_peak_w)} at t = {k.tip_peak_t:.3f} s",
                  f"- residual deflection at the end (t = {k.end_t:.3f} s): TE tip {_mm(k.residual_tip_w)}, "
                  f"largest |w| {1e3 * k.residual_max_w:.4f} mm", "",
                  "| node | index | peak w | at t [s] |", "|---|---:|---:|---:|"]
        for name, (w, t) in k.sample_peaks.items():
            lines.append(f"| {name} | {a.nodes[name]} | {_mm(w)} | {t:.3f} |")
    if a.hinge is not None:
        h = a.hinge
        lines += ["", "## Servo sizing: the hinge moment", "",
                  f"M_h = I_xx γ̈ − Σ Γ_r η̈_r (docs/dynamics.md §12), the moment the servo applies on the wing in the "
                  f"sense of positive γ, from the closed form replayed from the recorded segments every "
                  f"{HINGE_STEP_NS * 1e-6:g} ms over t = 0 … {a.hinge_span_s:.3f} s; the rigid wing: I_xx γ̈ "
                  f"(I_xx = {model.inertia_hinge:.6g} kg·m²). Figure: `hinge_moment.png`.", "",
                  "| | elastic wing | rigid wing | ratio |", "|---|---:|---:|---:|"]
        for label, elastic, rigid in (("peak \\|M_h\\| [N·m]", h.peak_moment, h.rigid_peak_moment),
                                      ("RMS M_h [N·m]", h.rms_moment, h.rigid_rms_moment),
                                      ("peak \\|M_h γ̇\\| [W]", h.peak_power, h.rigid_peak_power)):
            ratio = f"{elastic / rigid:.3f}" if rigid > 0 else ""
            lines.append(f"| {label} | {elastic:.4f} | {rigid:.4f} | {ratio} |")
    source = ("the modes replayed from the recorded `joint_states`" if measured else
              f"timeline replayed from the recorded `servo/segment` messages; {r.resynchronised} re-synchronised")
    lines += ["", "## Re-evaluation: recorded vs closed form at the recorded stamps", "",
              f"Largest |recorded − closed form| ({source}):", "",
              *([] if measured else [f"- γ (joint_states): {r.gamma:.3e} rad; γ̇: {r.gamma_dot:.3e} rad/s"]),
              f"- η (wing/modal_state): {r.eta:.3e} ({r.eta_rel:.2e} of max |η|)",
              f"- wing/points x, y, z: {r.points_xyz:.3e} m; w: {r.points_w:.3e} m (float32 fields)",
              (f"- tolerances: {POINT_TOL:g} m in x, y, z and {W_TOL:g} m in w (float32); the wing publishes only "
               "stamps its samples cover, so none is evaluated ahead of its input" if measured else
               f"- {r.n_extrapolated} cloud(s) and {r.n_extrapolated_eta} modal state(s) were evaluated by the wing "
               f"node before a new segment had reached it: they equal the previous segment's closed form "
               f"continued (to {POINT_TOL:g} m in x, y, z and {W_TOL:g} m in w). Without them: x, y, z "
               f"{r.points_xyz_settled:.3e} m, w {r.points_w_settled:.3e} m, η {r.eta_rel_settled:.2e} of max |η|"),
              *([f"- {HINGE_WRENCH} ({r.n_wrench} messages): M_x {r.hinge_moment:.3e} N·m; without the "
                 f"{r.n_extrapolated_wrench} evaluated before their segment: M_x {r.hinge_moment_settled:.3e} N·m, "
                 f"all six components {r.wrench_settled:.3e} (tolerance {WRENCH_TOL:g} of the largest)"]
                if r.n_wrench else []),
              f"- messages equal to neither: {r.n_unexplained}", "",
              "## Files", ""]
    lines += [f"- `{f.name}`" for f in a.files]
    return "\n".join(lines) + "\n"
