"""Offline analysis of a recorded run (no ROS import): read a rosbag2 bag (mcap or sqlite3, written
by ``efw record`` or by ``ros2 bag record``) with ``rosbags`` and the Jazzy typestore, decode the
efw_ros topics, re-evaluate the closed form at the recorded stamps from the recorded
``servo/segment`` messages and the modal model, and write the paper's scenario figures:

- ``demo_flap_angle.png``      commanded γ_in and servo output γ (Fig. 4)
- ``demo_node_histories.png``  elastic displacement w of sample nodes (Fig. 9–10)
- ``demo_first_cycle.png``     the wing at nine instants of the first flapping cycle (Fig. 12)
- ``demo_wing.gif``            the whole run, animated (≤ 100 frames)
- ``report.md``                message counts, key numbers, re-evaluation differences

Re-evaluation replays the segments the way ``wing_node`` chains them, with the same
``timeline.SegmentFollower``: the first segment starts a ``Timeline`` with the modes at rest; each
next one continues it at its t0 from the modal state there and the servo state the segment
carries (re-synchronised if a segment is missing from the bag). The replay sorts the segments by
t0: it assumes the clock did not jump back during the recording.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from .core.errors import InputError
from .core.resources import writable_dir
from .core.timeline import NS, SegmentFollower, starts_at_rest
from .interfaces.topics import EFW_TOPICS

MAX_GIF_FRAMES = 100
PLOT_LEAD_S = 0.5     # histories start this long before the first command (the idle wait is cut)
VIEW_ELEV, VIEW_AZIM = 12.0, 215.0   # from behind and above the right wing (REP 103: x forward, y left)


@dataclass
class Recording:
    """The efw_ros content of a bag. Times are integer ns: ``*_t_ns`` the message stamps (the
    exact evaluation times of the nodes), ``*_recv_ns`` the bag's receive stamps."""

    path: Path
    storage: str
    counts: Dict[str, int]                     # every topic of the bag -> messages
    topic_names: Dict[str, str]                # efw name -> topic in the bag
    bag_start_ns: int = 0
    bag_end_ns: int = 0
    joint_t_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    gamma: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gamma_dot: np.ndarray = field(default_factory=lambda: np.zeros(0))
    segments: list = field(default_factory=list)             # [(recv_ns, ServoSegment)]
    points_t_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 4), np.float32))
    points_frame: str = ""
    modal_t_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    eta: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    eta_dot: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    angle_cmds: list = field(default_factory=list)           # [(recv_ns, angle)]
    sine_cmds: list = field(default_factory=list)            # [(recv_ns, [amplitude, frequency_hz, offset])]

    @property
    def n_nodes(self) -> int:
        return int(self.points.shape[1]) if self.points.ndim == 3 else 0


def _find_topic(names: Sequence[str], efw_name: str) -> Optional[str]:
    """'/name' if present, else the single topic ending in '/name' (a namespaced run)."""
    fq = "/" + efw_name
    if fq in names:
        return fq
    ends = [n for n in names if n.endswith(fq)]
    return ends[0] if len(ends) == 1 else None


def read_bag(path) -> Recording:
    """Read and decode the efw_ros topics of the bag at ``path`` (a rosbag2 directory, or its
    metadata.yaml). Bad input raises InputError('bag', ...)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from .interfaces.wire import cloud_array, decode_segment, stamp_ns

    p = Path(path)
    if p.name == "metadata.yaml":
        p = p.parent
    if not p.exists():
        raise InputError("bag", f"no such bag: {p}")
    if not (p / "metadata.yaml").is_file():
        raise InputError("bag", f"{p} is not a rosbag2 bag directory (no metadata.yaml)")
    typestore = get_typestore(Stores.ROS2_JAZZY)
    try:
        reader = AnyReader([p], default_typestore=typestore)
        reader.open()
    except Exception as exc:
        raise InputError("bag", f"cannot read {p}: {' '.join(str(exc).split())}") from None
    try:
        conns = list(reader.connections)
        names = sorted({c.topic for c in conns})
        counts = {t: 0 for t in names}
        for c in conns:
            counts[c.topic] += int(c.msgcount)
        found = {}
        for efw in EFW_TOPICS:
            t = _find_topic(names, efw)
            if t is None:
                continue
            types = {c.msgtype for c in conns if c.topic == t}
            if types != {EFW_TOPICS[efw]}:
                raise InputError("bag", f"topic {t} has type {sorted(types)}, expected {EFW_TOPICS[efw]}")
            found[efw] = t
        if not found:
            raise InputError("bag", f"{p} holds none of the efw_ros topics {list(EFW_TOPICS)} (topics: {names})")
        storage = "mcap" if any(f.suffix == ".mcap" for f in p.iterdir()) else "sqlite3"
        rec = Recording(path=p, storage=storage, counts=counts, topic_names=found,
                        bag_start_ns=int(reader.start_time), bag_end_ns=int(reader.end_time))
        by_topic = {v: k for k, v in found.items()}
        wanted = [c for c in conns if c.topic in by_topic]
        joint, clouds, modal = [], [], []
        frame = ""
        mode_names: Optional[list] = None
        for conn, t_recv, raw in reader.messages(connections=wanted):
            efw = by_topic[conn.topic]
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception as exc:
                raise InputError("bag", f"cannot decode a {conn.msgtype} message on {conn.topic}: {exc}") from None
            if efw == "joint_states":
                if "flap" in list(msg.name) or len(msg.name) == 1:
                    i = list(msg.name).index("flap") if "flap" in list(msg.name) else 0
                    joint.append((stamp_ns(msg.header.stamp), float(msg.position[i]),
                                  float(msg.velocity[i]) if len(msg.velocity) > i else math.nan))
            elif efw == "servo/segment":
                rec.segments.append((int(t_recv), decode_segment(msg)))
            elif efw == "wing/points":
                clouds.append((stamp_ns(msg.header.stamp), cloud_array(msg).astype(np.float32)))
                frame = str(msg.header.frame_id)
            elif efw == "wing/modal_state":
                names_m = list(msg.name)
                if mode_names is None:
                    mode_names = names_m
                if names_m == mode_names:
                    modal.append((stamp_ns(msg.header.stamp), np.array(msg.position, float),
                                  np.array(msg.velocity, float)))
            elif efw == "flap_angle_cmd":
                rec.angle_cmds.append((int(t_recv), float(msg.data)))
            elif efw == "flap_sine_cmd":
                rec.sine_cmds.append((int(t_recv), [float(v) for v in msg.data]))
    except InputError:
        raise
    except Exception as exc:
        raise InputError("bag", f"cannot read {p}: {' '.join(str(exc).split())}") from None
    finally:
        reader.close()
    if joint:
        joint.sort(key=lambda r: r[0])
        rec.joint_t_ns = np.array([r[0] for r in joint], np.int64)
        rec.gamma = np.array([r[1] for r in joint])
        rec.gamma_dot = np.array([r[2] for r in joint])
    if clouds:
        clouds.sort(key=lambda r: r[0])
        n = {c[1].shape[0] for c in clouds}
        if len(n) != 1:
            raise InputError("bag", f"wing/points changes its number of points during the run: {sorted(n)}")
        rec.points_t_ns = np.array([c[0] for c in clouds], np.int64)
        rec.points = np.stack([c[1] for c in clouds])
        rec.points_frame = frame
    if modal:
        modal.sort(key=lambda r: r[0])
        rec.modal_t_ns = np.array([m[0] for m in modal], np.int64)
        rec.eta = np.stack([m[1] for m in modal])
        rec.eta_dot = np.stack([m[2] for m in modal])
    rec.segments.sort(key=lambda s: (s[1].t0_ns, s[0]))
    return rec


# -- re-evaluation -----------------------------------------------------------------------------
def unique_segments(rec: Recording) -> list:
    """The recorded segments, one per t0 (a segment received twice, e.g. transient-local history
    on a restart, counts once; at equal t0 the later one wins, as in the Timeline)."""
    out = {}
    for _, seg in rec.segments:
        out[seg.t0_ns] = seg
    return [out[k] for k in sorted(out)]


def replay_timeline(segments: Sequence, model) -> SegmentFollower:
    """The segments chained as wing_node chains them (module docstring); ``.timeline`` is the
    result, ``.resynchronised`` counts the segments whose servo state did not follow on."""
    if not segments:
        raise InputError("bag", "no servo/segment messages: nothing to re-evaluate (record servo/segment from the start)")
    follower = SegmentFollower.from_model(model)
    for seg in segments:
        follower.follow(seg)
    return follower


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
    n_unexplained: int = 0           # clouds or modal states equal to neither
    resynchronised: int = 0          # segments whose servo state did not follow on (one missing)


def extrapolated_rows(timeline, t_ns: np.ndarray) -> np.ndarray:
    """Timeline rows at ``t_ns`` from the segment *before* the one in force (its closed form
    continued past its end); NaN where there is no earlier segment."""
    segs = timeline.segments
    t_ns = np.asarray(t_ns, np.int64)
    starts = np.array([s.t0_ns for s in segs], np.int64)
    k = np.searchsorted(starts, t_ns, side="right") - 1
    n = timeline.n_modes
    y = np.full((3 + 2 * n, t_ns.size), np.nan)
    for i in np.unique(k[k >= 1]):
        sel = k == i
        prev = segs[i - 1]
        y[:, sel] = prev.response.evaluate((t_ns[sel] - np.int64(prev.t0_ns)) * NS)
    return y


def closed_form_points(model, y: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """(xyz (n_t, n_nodes, 3), w (n_t, n_nodes)) from Timeline rows ``y`` (Eq. 58–62), the way
    wing_node computes them."""
    from .core.kinematics import deformed_wing
    return deformed_wing(model.nodes, model.shapes, y[3:3 + model.n_modes], y[0])


def _largest(d: np.ndarray, keep: np.ndarray) -> float:
    return float(np.max(d[keep])) if np.any(keep) else math.nan


def reevaluate(rec: Recording, model, follower: Optional[SegmentFollower] = None) -> Reevaluation:
    """Compare the recorded joint_states, wing/modal_state and wing/points with the closed form of
    the replayed segments (``follower``, else ``replay_timeline`` of the bag's) at their stamps."""
    follower = replay_timeline(unique_segments(rec), model) if follower is None else follower
    tl = follower.timeline
    out = Reevaluation(resynchronised=follower.resynchronised)
    n = model.n_modes
    if rec.joint_t_ns.size:
        y, _ = tl.evaluate(rec.joint_t_ns)
        out.gamma = float(np.max(np.abs(y[0] - rec.gamma)))
        out.gamma_dot = float(np.nanmax(np.abs(y[1] - rec.gamma_dot)))
    if rec.modal_t_ns.size:
        y, _ = tl.evaluate(rec.modal_t_ns)
        d = np.abs(y[3:3 + n].T - rec.eta).max(axis=1)
        scale = max(float(np.max(np.abs(rec.eta))), 1e-300)
        off = d > ETA_TOL * scale
        extrap = np.zeros_like(off)
        if np.any(off):
            ye = extrapolated_rows(tl, rec.modal_t_ns[off])
            de = np.abs(ye[3:3 + n].T - rec.eta[off]).max(axis=1)
            extrap[off] = de <= ETA_TOL * scale          # NaN (no earlier segment) compares False
        out.eta, out.eta_rel = float(np.max(d)), float(np.max(d)) / scale
        out.eta_rel_settled = _largest(d, ~extrap) / scale
        out.n_extrapolated_eta = int(np.sum(extrap))
        out.n_unexplained += int(np.sum(off & ~extrap))
    if rec.points_t_ns.size:
        y, _ = tl.evaluate(rec.points_t_ns)
        xyz, w = closed_form_points(model, y)
        dx = np.abs(xyz - rec.points[:, :, :3]).max(axis=(1, 2))
        dw = np.abs(w - rec.points[:, :, 3]).max(axis=1)
        off = (dx > POINT_TOL) | (dw > W_TOL)
        extrap = np.zeros_like(off)
        if np.any(off):
            ye = extrapolated_rows(tl, rec.points_t_ns[off])
            ok = ~np.isnan(ye[0])
            xe, we = closed_form_points(model, np.nan_to_num(ye))
            de = np.abs(xe - rec.points[off, :, :3]).max(axis=(1, 2))
            dwe = np.abs(we - rec.points[off, :, 3]).max(axis=1)
            extrap[off] = ok & (de <= POINT_TOL) & (dwe <= W_TOL)
        out.points_xyz, out.points_w = float(np.max(dx)), float(np.max(dw))
        out.points_xyz_settled, out.points_w_settled = _largest(dx, ~extrap), _largest(dw, ~extrap)
        out.n_extrapolated = int(np.sum(extrap))
        out.n_unexplained += int(np.sum(off & ~extrap))
    return out


# -- key numbers -------------------------------------------------------------------------------
def sample_nodes(model) -> Dict[str, int]:
    """Leading-edge tip, trailing-edge tip and the mid-span mid-chord node (node order of
    docs/architecture.md)."""
    nsp, nch = _grid_shape(model)
    ns, nc = nsp - 1, nch - 1
    return {"LE tip": ns * (nc + 1), "TE tip": ns * (nc + 1) + nc, "mid-span": (ns // 2) * (nc + 1) + nc // 2}


def scenario_start_ns(segments: Sequence) -> int:
    """t0 of the first commanded segment (the first that is not the servo's initial hold at rest)."""
    for seg in segments:
        if not starts_at_rest(seg):
            return int(seg.t0_ns)
    return int(segments[0].t0_ns) if segments else 0


@dataclass
class KeyNumbers:
    """Key numbers of a run, from the recorded wing/points (w = 4th field)."""

    t_ref_ns: int
    peak_w: float            # largest |w| over all nodes and samples [m], signed
    peak_node: int
    peak_t: float            # s after t_ref
    tip_peak_w: float        # TE tip, signed [m]
    tip_peak_t: float
    residual_tip_w: float    # TE tip w at the last sample [m]
    residual_max_w: float    # largest |w| over nodes at the last sample [m]
    end_t: float
    sample_peaks: Dict[str, Tuple[float, float]]   # name -> (signed peak w, t)


def key_numbers(t_ns: np.ndarray, w: np.ndarray, nodes: Dict[str, int], t_ref_ns: int) -> KeyNumbers:
    """From w (n_t, n_nodes) at times ``t_ns``."""
    t = (np.asarray(t_ns, np.int64) - np.int64(t_ref_ns)) * NS
    k, j = np.unravel_index(int(np.argmax(np.abs(w))), w.shape)
    tip = nodes["TE tip"]
    kt = int(np.argmax(np.abs(w[:, tip])))
    peaks = {}
    for name, node in nodes.items():
        kk = int(np.argmax(np.abs(w[:, node])))
        peaks[name] = (float(w[kk, node]), float(t[kk]))
    return KeyNumbers(t_ref_ns=int(t_ref_ns), peak_w=float(w[k, j]), peak_node=int(j), peak_t=float(t[k]),
                      tip_peak_w=float(w[kt, tip]), tip_peak_t=float(t[kt]), residual_tip_w=float(w[-1, tip]),
                      residual_max_w=float(np.max(np.abs(w[-1]))), end_t=float(t[-1]), sample_peaks=peaks)


# -- figures -----------------------------------------------------------------------------------
def _plt():
    from .plotting import pyplot
    return pyplot()


def commanded_angle(segments: Sequence, t_ns: np.ndarray) -> np.ndarray:
    """γ_in(t) of the segments in force at ``t_ns`` (NaN before the first)."""
    starts = np.array([s.t0_ns for s in segments], np.int64)
    k = np.searchsorted(starts, t_ns, side="right") - 1
    out = np.full(t_ns.shape, np.nan)
    for i in np.unique(k[k >= 0]):
        sel = k == i
        out[sel] = segments[i].command.angle((t_ns[sel] - starts[i]) * NS)
    return out


def plot_flap_angle(rec: Recording, segments, t_ref_ns: int, path) -> Path:
    """Fig. 4: commanded angle and the servo output (recorded joint_states and the closed form)."""
    plt = _plt()
    t_ns = rec.joint_t_ns
    if t_ns.size == 0:
        t_ns = np.linspace(segments[0].t0_ns, max(s.t0_ns for s in segments) + 1, 500).astype(np.int64)
    t = (t_ns - t_ref_ns) * NS
    fig, ax = plt.subplots(figsize=(6.4, 3.4), dpi=90)
    ax.plot(t, np.degrees(commanded_angle(segments, t_ns)), "k--", lw=1.2, label="commanded γ_in")
    if rec.joint_t_ns.size:
        ax.plot(t, np.degrees(rec.gamma), "b-", lw=1.6, label="servo γ (joint_states)")
    for seg in segments:
        tt = (seg.t0_ns - t_ref_ns) * NS
        if tt > t[0]:
            ax.axvline(tt, color="0.7", lw=0.8)
    ax.set_xlim(left=max(float(t[0]), -PLOT_LEAD_S))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("flap angle [deg]")
    ax.set_title("Flap angle: command and servo (Eq. 17), cf. Fig. 4", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def plot_node_histories(rec: Recording, nodes: Dict[str, int], model, t_ref_ns: int, path) -> Path:
    """Fig. 9–10: w of the sample nodes (recorded), with the node positions on the planform."""
    plt = _plt()
    t = (rec.points_t_ns - t_ref_ns) * NS
    fig, (ax0, ax) = plt.subplots(1, 2, figsize=(8.0, 3.4), dpi=90, gridspec_kw={"width_ratios": [1, 3.2]})
    xy = model.nodes
    ax0.plot(xy[:, 0], xy[:, 1], ".", color="0.8", ms=2)
    colors = ["tab:blue", "tab:red", "tab:green", "tab:orange"]
    for (name, k), c in zip(nodes.items(), colors):
        ax0.plot(xy[k, 0], xy[k, 1], "o", color=c, ms=6)
        ax0.annotate(name, xy[k], fontsize=7, xytext=(3, -10), textcoords="offset points")
        ax.plot(t, 1e3 * rec.points[:, k, 3], "-", color=c, lw=1.3, label=f"{name} (node {k})")
    ax0.set_xlabel("x aft [m]")
    ax0.set_ylabel("y span [m]")
    ax0.set_aspect("equal")
    ax0.set_title("sample nodes", fontsize=8)
    ax.set_xlim(left=max(float(t[0]), -PLOT_LEAD_S))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("elastic displacement w [mm]")
    ax.set_title("Elastic displacement of sample nodes, cf. Fig. 9-10", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def _grid_shape(model) -> Tuple[int, int]:
    """(nodes along the span, nodes along the chord) of the model's mesh."""
    if model.grid is not None:
        ns, nc = model.grid
        return ns + 1, nc + 1
    nc1 = int(np.sum(np.isclose(model.nodes[:, 1], model.nodes[0, 1])))
    return model.n_nodes // nc1, nc1


def _draw_wing(ax, pts: np.ndarray, shape, wmax: float, cmap, limits):
    from matplotlib.colors import Normalize
    X, Y, Z = (pts[:, i].reshape(shape) for i in range(3))
    W = pts[:, 3].reshape(shape)
    colors = cmap(Normalize(-wmax, wmax)(W))
    ax.plot_surface(X, Y, Z, facecolors=colors, rstride=1, cstride=1, linewidth=0, antialiased=False, shade=False)
    (x0, x1), (y0, y1), (z0, z1) = limits
    ax.plot([x0, x1], [0, 0], [0, 0], "k-", lw=1.0)        # hinge axis (x)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_zlim(z0, z1)
    ax.set_box_aspect((x1 - x0, y1 - y0, z1 - z0))
    ax.set_xticklabels([])
    ax.set_yticklabels([])
    ax.set_zticklabels([])
    ax.view_init(elev=VIEW_ELEV, azim=VIEW_AZIM)


def _limits(points: np.ndarray):
    lo = points[:, :, :3].min(axis=(0, 1))
    hi = points[:, :, :3].max(axis=(0, 1))
    pad = 0.02
    return [(float(lo[i]) - pad, float(hi[i]) + pad) for i in range(3)]


def first_cycle_indices(rec: Recording, segments, n: int = 9) -> Tuple[np.ndarray, float]:
    """Indices of the first recorded clouds at or after n instants evenly spread over the first
    flapping cycle (from the first sine segment), and that cycle's period [s]."""
    sine = next((s for s in segments if not s.command.is_constant), None)
    if sine is None:
        t0, period = int(rec.points_t_ns[0]), (rec.points_t_ns[-1] - rec.points_t_ns[0]) * NS
    else:
        t0, period = int(sine.t0_ns), 1.0 / sine.command.frequency_hz
    want = t0 + np.round(np.linspace(0.0, period, n) / NS).astype(np.int64)
    return np.clip(np.searchsorted(rec.points_t_ns, want), 0, rec.points_t_ns.size - 1), period


def plot_first_cycle(rec: Recording, segments, model, t_ref_ns: int, path) -> Path:
    """Fig. 12 (and the rear view of Fig. 6): the recorded wing at nine instants of the first
    cycle, seen from behind (span to the right, z up, REP 103 frame of the clouds): the leading
    and trailing edges as recorded, and the rigid wing at the servo's γ (Eq. 62 with z^E = 0)."""
    from .core.kinematics import deformed_positions
    plt = _plt()
    idx, period = first_cycle_indices(rec, segments)
    nsp, nch = _grid_shape(model)
    le = np.arange(nsp) * nch                      # node order: k = j·(n_chord+1) + i
    te = le + nch - 1
    pts = rec.points[idx, :, :3].astype(float)
    span_out, z = -pts[:, :, 1], pts[:, :, 2]      # right wing: out along −y
    zlim = max(float(np.max(np.abs(z))), 1e-3) * 1.1
    smax = max(float(np.max(span_out)), 1e-3) * 1.04
    fig, axes = plt.subplots(3, 3, figsize=(10.0, 2.2 + 2.0 * 3 * (2 * zlim) / (smax + 0.02)), dpi=72,
                             sharex=True, sharey=True)
    for n, (ax, k) in enumerate(zip(axes.ravel(), idx)):
        t_ns = int(rec.points_t_ns[k])
        if rec.joint_t_ns.size:
            gamma = float(np.interp(t_ns, rec.joint_t_ns, rec.gamma))
            rigid = deformed_positions(model.nodes[le], np.zeros(le.size), gamma, frame="rep103")
            ax.plot(-rigid[:, 1], rigid[:, 2], color="0.6", ls="--", lw=1.2, label="rigid wing at γ")
            ax.set_title(f"t = {(t_ns - t_ref_ns) * NS:.3f} s, γ = {np.degrees(gamma):+.1f}°", fontsize=9)
        else:
            ax.set_title(f"t = {(t_ns - t_ref_ns) * NS:.3f} s", fontsize=9)
        ax.plot(span_out[n, le], z[n, le], color="tab:blue", lw=1.6, label="leading edge")
        ax.plot(span_out[n, te], z[n, te], color="tab:red", lw=1.6, label="trailing edge")
        ax.plot([0.0], [0.0], "ko", ms=3)
        ax.set_xlim(-0.02, smax)
        ax.set_ylim(-zlim, zlim)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("span out (−y) [m]")
    for ax in axes[:, 0]:
        ax.set_ylabel("z [m]")
    axes[0, 0].legend(fontsize=7, loc="lower left")
    frame = rec.points_frame or "wing frame"
    fig.suptitle(f"Rear view of the wing over the first cycle ({period:.2f} s), {frame} (REP 103), cf. Fig. 6 and 12",
                 fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def animate(rec: Recording, model, t_ref_ns: int, path, max_frames: int = MAX_GIF_FRAMES, fps: int = 10) -> Path:
    """Animated GIF of the recorded run (≤ ``max_frames`` frames, evenly spread)."""
    plt = _plt()
    from matplotlib.animation import FuncAnimation, PillowWriter
    first = int(np.searchsorted(rec.points_t_ns, t_ref_ns - int(PLOT_LEAD_S * 1e9)))
    n = rec.points_t_ns.size - first
    if n < 1:
        first, n = 0, rec.points_t_ns.size
    idx = first + np.unique(np.linspace(0, n - 1, min(max_frames, n)).round().astype(int))
    shape = _grid_shape(model)
    wmax = max(float(np.max(np.abs(rec.points[:, :, 3]))), 1e-12)
    cmap = plt.get_cmap("coolwarm")
    lim = _limits(rec.points)
    fig = plt.figure(figsize=(5.6, 4.4), dpi=72)
    ax = fig.add_subplot(projection="3d")

    def draw(i):
        ax.clear()
        k = idx[i]
        _draw_wing(ax, rec.points[k], shape, wmax, cmap, lim)
        ax.set_title(f"t = {(rec.points_t_ns[k] - t_ref_ns) * NS:5.2f} s   w_max = {1e3 * wmax:.1f} mm", fontsize=8)
        return []

    anim = FuncAnimation(fig, draw, frames=len(idx), blit=False)
    anim.save(str(path), writer=PillowWriter(fps=fps))
    plt.close(fig)
    return Path(path)


# -- the whole analysis ------------------------------------------------------------------------
@dataclass
class Analysis:
    recording: Recording
    key: Optional[KeyNumbers]
    reevaluation: Reevaluation
    nodes: Dict[str, int]
    files: List[Path]
    segments: list


def analyze(bag, out_dir, model, *, gif: bool = True, model_label: str = "") -> Analysis:
    """Read ``bag`` (a path or a Recording), re-evaluate it against ``model`` and write the figures and report.md into
    ``out_dir`` (created). Bad input raises InputError."""
    rec = bag if isinstance(bag, Recording) else read_bag(bag)
    out = writable_dir(out_dir)
    check_model(rec, model)
    segments = unique_segments(rec)
    reev = reevaluate(rec, model, replay_timeline(segments, model))
    nodes = sample_nodes(model)
    t_ref = scenario_start_ns(segments)
    files = [plot_flap_angle(rec, segments, t_ref, out / "demo_flap_angle.png")]
    key = None
    if rec.points_t_ns.size:
        key = key_numbers(rec.points_t_ns, rec.points[:, :, 3].astype(np.float64), nodes, t_ref)
        files.append(plot_node_histories(rec, nodes, model, t_ref, out / "demo_node_histories.png"))
        files.append(plot_first_cycle(rec, segments, model, t_ref, out / "demo_first_cycle.png"))
        if gif:
            files.append(animate(rec, model, t_ref, out / "demo_wing.gif"))
    result = Analysis(rec, key, reev, nodes, files, segments)
    report = out / "report.md"
    report.write_text(render_report(result, model, model_label))
    files.append(report)
    return result


def _mm(v: float) -> str:
    return f"{1e3 * v:+.3f} mm"


def render_report(a: Analysis, model, model_label: str = "") -> str:
    rec, k, r = a.recording, a.key, a.reevaluation
    t_ref = scenario_start_ns(a.segments)
    lines = [f"# efw_ros run: {rec.path.name}", "",
             f"Bag `{rec.path}` ({rec.storage}), {(rec.bag_end_ns - rec.bag_start_ns) * NS:.2f} s recorded. "
             f"Modal model: {model_label or model.source}, {model.n_modes} modes, {model.n_nodes} nodes "
             f"(f1 = {model.frequencies_hz[0]:.3f} Hz). Times are from the first command (t = 0).", "",
             "## Messages", "", "| topic | messages | rate from the stamps [Hz] |", "|---|---:|---:|"]
    stamps = {rec.topic_names.get("joint_states"): rec.joint_t_ns, rec.topic_names.get("wing/points"): rec.points_t_ns,
              rec.topic_names.get("wing/modal_state"): rec.modal_t_ns}
    for topic, n in rec.counts.items():
        t = stamps.get(topic)
        rate = f"{(t.size - 1) / ((t[-1] - t[0]) * NS):.1f}" if t is not None and t.size > 2 else ""
        lines.append(f"| `{topic}` | {n} | {rate} |")
    lines += ["", "## Servo segments", "", "| t0 [s] | command | γ0 [deg] | γ̇0 [deg/s] |", "|---:|---|---:|---:|"]
    for seg in a.segments:
        c = seg.command
        what = (f"hold {math.degrees(c.constant_value):.3f}°" if c.is_constant else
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
    lines += ["", "## Re-evaluation: recorded vs closed form at the recorded stamps", "",
              "Largest |recorded − closed form| (timeline replayed from the recorded `servo/segment`"
              f" messages; {r.resynchronised} re-synchronised):", "",
              f"- γ (joint_states): {r.gamma:.3e} rad; γ̇: {r.gamma_dot:.3e} rad/s",
              f"- η (wing/modal_state): {r.eta:.3e} ({r.eta_rel:.2e} of max |η|)",
              f"- wing/points x, y, z: {r.points_xyz:.3e} m; w: {r.points_w:.3e} m (float32 fields)",
              f"- {r.n_extrapolated} cloud(s) and {r.n_extrapolated_eta} modal state(s) were evaluated by the wing "
              f"node before a new segment had reached it: they equal the previous segment's closed form "
              f"continued (to {POINT_TOL:g} m in x, y, z and {W_TOL:g} m in w). Without them: x, y, z {r.points_xyz_settled:.3e} m, "
              f"w {r.points_w_settled:.3e} m, η {r.eta_rel_settled:.2e} of max |η|",
              f"- messages equal to neither: {r.n_unexplained}", "",
              "## Files", ""]
    lines += [f"- `{f.name}`" for f in a.files]
    return "\n".join(lines) + "\n"
