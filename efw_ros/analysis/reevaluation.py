"""Re-evaluating a recorded run: the closed form at the recorded stamps, from the recorded
``servo/segment`` messages and the modal model, against the recorded joint_states,
wing/modal_state and wing/points (``reevaluate``).

The replay chains the segments the way ``wing_node`` does, with the same
``core.timeline.SegmentFollower``: the first segment starts a ``Timeline`` with the modes at
rest; each next one continues it at its t0 from the modal state there and the servo state the
segment carries (re-synchronised if a segment is missing from the bag). The replay sorts the
segments by t0: it assumes the clock did not jump back during the recording. A left wing's
clouds and wrench are compared with the mirror image (``Recording.side``); a recorded
``wing/hinge_wrench`` with ``core.hinge.HingeLoads`` of the replayed state.

A joint-state-driven run (wing_node ``input: joint_states``: the bag has joint_states and wing
outputs but no ``servo/segment``, ``joint_state_driven``) is replayed from the recorded
joint_states through ``core.measured.JointStateFollower`` (``replay_joint_states``), the wing
node's own rules (Hermite γ, modes exact per interval, at rest at the first sample, a gap of more
than ``max_sample_gap_s`` — 0.1 s as the node's default — restarting them): it equals the node's
run when the bag holds the node's first sample (the recorder started first) or the wing was at
rest before the recording. Only stamps the recorded samples cover are compared (``n_uncovered``
the others); nothing is "evaluated before its segment" in this mode.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Optional, Sequence, Tuple

import numpy as np

from ..core.errors import InputError
from ..core.hinge import COMPONENTS, HingeLoads
from ..core.kinematics import deformed_wing, wrench_mirror
from ..core.measured import MAX_SAMPLE_GAP_NS, JointStateFollower
from ..core.response import ROW_GAMMA, ROW_GAMMA_DDOT, ROW_GAMMA_DOT
from ..core.timeline import NS, SegmentFollower, State
from ..interfaces.topics import JOINT_STATES, SEGMENT
from .bag import Recording


def unique_segments(rec: Recording) -> list:
    """The recorded segments in the order the servo issued them, each once (a segment received
    twice, e.g. transient-local history on a restart, counts once; the later one wins).

    Version 2 segments carry their issue time: ordered by (issued, t0), so the scheduled pieces
    of a trajectory come in their order and a later command that replaced some of them follows
    them (``SegmentFollower`` truncates there: REPLACED). Version 1 segments (no issue time,
    every one issued at its t0): one per t0, by t0."""
    segs = [seg for _, seg in rec.segments]
    v2 = bool(segs) and all(getattr(s, "issued_ns", None) is not None for s in segs)
    out = {}
    for seg in segs:
        out[(seg.issued_ns, seg.t0_ns) if v2 else seg.t0_ns] = seg
    return [out[k] for k in sorted(out)]


def replay_timeline(segments: Sequence, model) -> SegmentFollower:
    """The segments chained as wing_node chains them (module docstring): ``SegmentFollower``; ``.timeline`` is the
    result, ``.resynchronised`` counts the segments whose servo state did not follow on."""
    if not segments:
        raise InputError("bag", f"no {SEGMENT} messages: nothing to re-evaluate (record {SEGMENT} from the start, or "
                                f"{JOINT_STATES} with a joint-state-driven wing)")
    follower = SegmentFollower.from_model(model)
    for seg in segments:
        follower.follow(seg)
    return follower


def joint_state_driven(rec: Recording) -> bool:
    """A run of wing_node with ``input: joint_states``: wing outputs and joint_states recorded, no
    ``servo/segment``."""
    return not rec.segments and rec.joint_t_ns.size >= 2 and bool(rec.points_t_ns.size or rec.modal_t_ns.size)


@dataclass
class JointStateReplay:
    """A joint-state-driven run replayed: the follower and the samples it rejected."""

    follower: JointStateFollower
    rejected: int = 0


def replay_joint_states(rec: Recording, model, max_sample_gap_ns: int = MAX_SAMPLE_GAP_NS) -> JointStateReplay:
    """The recorded joint_states through a JointStateFollower as wing_node follows them (every
    interval kept; a sample it rejects — duplicate, older, non-finite — counted)."""
    n = int(rec.joint_t_ns.size)
    if n < 2:
        raise InputError("bag", f"fewer than two {JOINT_STATES} samples: nothing to re-evaluate")
    r = JointStateReplay(JointStateFollower.from_model(model, max_sample_gap_ns=max_sample_gap_ns, max_intervals=n))
    for t, g, gd in zip(rec.joint_t_ns, rec.gamma, rec.gamma_dot):
        try:
            r.follower.add(int(t), float(g), None if math.isnan(gd) else float(gd))
        except InputError:
            r.rejected += 1
    return r


def _covered(rec: Recording, f: JointStateFollower) -> Tuple[Recording, int]:
    """``rec`` with only the wing outputs whose stamps ``f`` covers, and how many were left out."""
    out, dropped = {}, 0
    for t_name, arrays in (("points_t_ns", ("points",)), ("modal_t_ns", ("eta", "eta_dot")),
                           ("wrench_t_ns", ("wrench",))):
        t = getattr(rec, t_name)
        keep = np.array([f.covers(int(v)) for v in t], bool)
        dropped += int(np.sum(~keep))
        out[t_name] = t[keep]
        for a in arrays:
            v = getattr(rec, a)
            out[a] = v[keep] if v.shape[:1] == t.shape else v
    return replace(rec, **out), dropped


def check_model(rec: Recording, model) -> None:
    """The modal model must be the wing node's: same node count and chordwise positions, same
    number of modes."""
    if model.shapes is None or model.nodes is None:
        raise InputError("modes", "the modal model has no mode shapes and nodes")
    if rec.n_nodes and rec.n_nodes != model.n_nodes:
        raise InputError("config", f"the bag's wing/points have {rec.n_nodes} points but the modal model "
                                   f"has {model.n_nodes} nodes: pass the wing node's --config/--modes")
    if rec.n_nodes and rec.points.shape[0]:
        # Eq. 62 keeps the chordwise coordinate: x (REP 103, forward) = −x_aft of the node
        dx = float(np.max(np.abs(rec.points[0, :, 0] + model.nodes[:, 0])))
        if dx > 1e-5:
            raise InputError("config", f"the recorded chordwise positions differ from the model's nodes by up to "
                                       f"{dx:.3g} m: pass the wing node's --config/--modes")
    if rec.eta.size and rec.eta.shape[1] != model.n_modes:
        raise InputError("n_modes", f"the bag's wing/modal_state has {rec.eta.shape[1]} modes, the model "
                                    f"{model.n_modes}: pass --n-modes {rec.eta.shape[1]}")


POINT_TOL = 2e-7     # m: float32 x, y, z equal a closed form to this (a few ulp at ~0.5 m)
W_TOL = 5e-8         # m: float32 w likewise (|w| below ~0.4 m). Both are checked: a cloud computed a
                     # fraction of a ms before the segment arrived has x, y, z within ~1e-8 m of the
                     # new closed form (the absolute motion is continuous to second order: rigid
                     # rotation and elastic response shift in opposite directions), but not w
ETA_TOL = 1e-9       # relative to max |η|
WRENCH_TOL = 1e-9    # relative to the largest recorded |component|: float64 of the same closed form


@dataclass
class Reevaluation:
    """Largest |recorded − closed form| at the recorded stamps.

    The wing node evaluates each tick with the segments it has; a tick shortly after a new
    command, before that segment has reached the node, extrapolates the previous segment. Those
    messages are recognised by equalling that extrapolation (``n_extrapolated``); the
    ``*_settled`` values leave them out, ``n_unexplained`` counts messages that equal neither."""

    points_xyz: float = math.nan     # m, over every point and coordinate
    points_w: float = math.nan       # m
    gamma: float = math.nan          # rad (joint_states)
    gamma_dot: float = math.nan      # rad/s
    eta: float = math.nan            # wing/modal_state
    eta_rel: float = math.nan        # over max |η|
    points_xyz_settled: float = math.nan
    points_w_settled: float = math.nan
    eta_rel_settled: float = math.nan
    n_extrapolated: int = 0          # clouds
    n_extrapolated_eta: int = 0      # modal states
    n_unexplained: int = 0           # clouds, modal states or wrenches equal to neither
    resynchronised: int = 0          # segments whose servo state did not follow on (one missing)
    hinge_moment: float = math.nan          # N·m: |recorded M_x − closed form| (wing/hinge_wrench)
    hinge_moment_settled: float = math.nan
    wrench_settled: float = math.nan        # N or N·m: over all six components, without the extrapolated
    n_wrench: int = 0
    n_extrapolated_wrench: int = 0
    input: str = "segments"          # or "joint_states": replayed from the recorded joint_states
    n_samples: int = 0               # joint_states samples replayed
    n_samples_rejected: int = 0      # of them rejected (duplicate, older or non-finite)
    n_restarts: int = 0              # modes restarted at rest (a gap in the samples)
    n_uncovered: int = 0             # wing messages stamped outside the recorded samples' span


def extrapolated_state(timeline, t_ns: np.ndarray) -> State:
    """The state at ``t_ns`` from the segment *before* the one in force (its closed form
    continued past its end); NaN where there is no earlier segment."""
    segs = timeline.segments
    t_ns = np.asarray(t_ns, np.int64)
    starts = np.array([s.t0_ns for s in segs], np.int64)
    k = np.searchsorted(starts, t_ns, side="right") - 1
    n = timeline.n_modes
    gamma, gamma_dot, gamma_ddot = (np.full(t_ns.size, np.nan) for _ in range(3))
    eta, eta_dot = np.full((n, t_ns.size), np.nan), np.full((n, t_ns.size), np.nan)
    for i in np.unique(k[k >= 1]):
        sel = k == i
        prev = segs[i - 1]
        resp = prev.response
        y = resp.evaluate((t_ns[sel] - np.int64(prev.t0_ns)) * NS)
        gamma[sel], gamma_dot[sel], gamma_ddot[sel] = y[ROW_GAMMA], y[ROW_GAMMA_DOT], y[ROW_GAMMA_DDOT]
        eta[:, sel], eta_dot[:, sel] = y[resp.eta_rows], y[resp.eta_dot_rows]
    return State(t_ns, gamma, gamma_dot, gamma_ddot, eta, eta_dot)


def closed_form_points(model, state: State, side: str = "right") -> Tuple[np.ndarray, np.ndarray]:
    """(xyz (n_t, n_nodes, 3), w (n_t, n_nodes)) of the ``side`` wing at the timeline ``state``
    (Eq. 58–62), the way wing_node computes them."""
    return deformed_wing(model.nodes, model.shapes, state.eta, state.gamma, side=side)


def closed_form_wrench(loads: HingeLoads, state: State, side: str = "right") -> np.ndarray:
    """(n_t, 6) hinge wrench on the ``side`` wing at the timeline ``state``, as wing_node publishes it."""
    w = loads.wrench(state.gamma, state.gamma_dot, state.gamma_ddot, state.eta, state.eta_dot)
    return (w * wrench_mirror(side)[:, None]).T


def _largest(d: np.ndarray, keep: np.ndarray) -> float:
    return float(np.max(d[keep])) if np.any(keep) else math.nan


def replay(rec: Recording, model):
    """The bag's replay: ``replay_joint_states`` for a joint-state-driven run, else
    ``replay_timeline`` of its segments."""
    return replay_joint_states(rec, model) if joint_state_driven(rec) else replay_timeline(unique_segments(rec), model)


def reevaluate(rec: Recording, model, follower: Optional[object] = None) -> Reevaluation:
    """Compare the recorded joint_states, wing/modal_state and wing/points with the closed form of
    the replay (``follower``, else ``replay(rec, model)``) at their stamps: a SegmentFollower's
    timeline, or a JointStateReplay (joint-state-driven run) at the stamps it covers."""
    follower = replay(rec, model) if follower is None else follower
    measured = isinstance(follower, JointStateReplay)
    if measured:
        tl = follower.follower
        rec, uncovered = _covered(rec, tl)
        out = Reevaluation(input="joint_states", n_samples=int(rec.joint_t_ns.size),
                           n_samples_rejected=follower.rejected, n_restarts=tl.restarts, n_uncovered=uncovered)
    else:
        tl = follower.timeline
        out = Reevaluation(resynchronised=follower.resynchronised)
    if rec.joint_t_ns.size and not measured:   # (a joint-state replay interpolates the samples themselves)
        st = tl.state(rec.joint_t_ns)
        out.gamma = float(np.max(np.abs(st.gamma - rec.gamma)))
        out.gamma_dot = float(np.nanmax(np.abs(st.gamma_dot - rec.gamma_dot)))
    if rec.modal_t_ns.size:
        st = tl.state(rec.modal_t_ns)
        d = np.abs(st.eta.T - rec.eta).max(axis=1)
        scale = max(float(np.max(np.abs(rec.eta))), 1e-300)
        off = d > ETA_TOL * scale
        extrap = np.zeros_like(off)
        if np.any(off) and not measured:
            se = extrapolated_state(tl, rec.modal_t_ns[off])
            de = np.abs(se.eta.T - rec.eta[off]).max(axis=1)
            extrap[off] = de <= ETA_TOL * scale          # NaN (no earlier segment) compares False
        out.eta, out.eta_rel = float(np.max(d)), float(np.max(d)) / scale
        out.eta_rel_settled = _largest(d, ~extrap) / scale
        out.n_extrapolated_eta = int(np.sum(extrap))
        out.n_unexplained += int(np.sum(off & ~extrap))
    side = rec.side
    if rec.points_t_ns.size:
        xyz, w = closed_form_points(model, tl.state(rec.points_t_ns), side)
        dx = np.abs(xyz - rec.points[:, :, :3]).max(axis=(1, 2))
        dw = np.abs(w - rec.points[:, :, 3]).max(axis=1)
        off = (dx > POINT_TOL) | (dw > W_TOL)
        extrap = np.zeros_like(off)
        if np.any(off) and not measured:
            se = extrapolated_state(tl, rec.points_t_ns[off])
            ok = ~np.isnan(se.gamma)
            xe, we = closed_form_points(model, replace(se, gamma=np.nan_to_num(se.gamma), eta=np.nan_to_num(se.eta)),
                                        side)
            de = np.abs(xe - rec.points[off, :, :3]).max(axis=(1, 2))
            dwe = np.abs(we - rec.points[off, :, 3]).max(axis=1)
            extrap[off] = ok & (de <= POINT_TOL) & (dwe <= W_TOL)
        out.points_xyz, out.points_w = float(np.max(dx)), float(np.max(dw))
        out.points_xyz_settled, out.points_w_settled = _largest(dx, ~extrap), _largest(dw, ~extrap)
        out.n_extrapolated = int(np.sum(extrap))
        out.n_unexplained += int(np.sum(off & ~extrap))
    loads = HingeLoads.from_model(model)
    if rec.wrench_t_ns.size and loads.available == COMPONENTS:
        ref = closed_form_wrench(loads, tl.state(rec.wrench_t_ns), side)
        d = np.abs(ref - rec.wrench)
        scale = max(float(np.max(np.abs(rec.wrench))), 1e-300)
        off = d.max(axis=1) > WRENCH_TOL * scale
        extrap = np.zeros_like(off)
        if np.any(off) and not measured:
            se = extrapolated_state(tl, rec.wrench_t_ns[off])
            fill = replace(se, **{k: np.nan_to_num(getattr(se, k)) for k in
                                  ("gamma", "gamma_dot", "gamma_ddot", "eta", "eta_dot")})
            de = np.abs(closed_form_wrench(loads, fill, side) - rec.wrench[off]).max(axis=1)
            extrap[off] = ~np.isnan(se.gamma) & (de <= WRENCH_TOL * scale)
        out.n_wrench = int(rec.wrench_t_ns.size)
        out.hinge_moment = float(np.max(d[:, 3]))
        out.hinge_moment_settled = _largest(d[:, 3], ~extrap)
        out.wrench_settled = _largest(d.max(axis=1), ~extrap)
        out.n_extrapolated_wrench = int(np.sum(extrap))
        out.n_unexplained += int(np.sum(off & ~extrap))
    return out
