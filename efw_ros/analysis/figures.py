"""The figures of a recorded run (the paper's scenario figures) and its animation:

- ``plot_flap_angle``      commanded γ_in and servo output γ (Fig. 4)
- ``plot_node_histories``  elastic displacement w of sample nodes (Fig. 9–10)
- ``plot_first_cycle``     the wing at nine instants of the first flapping cycle (Fig. 12)
- ``animate``              the whole run as a GIF (≤ ``MAX_GIF_FRAMES`` frames)
"""
from __future__ import annotations

from pathlib import Path
from typing import Dict, Sequence, Tuple

import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.colors import Normalize

from ..core.kinematics import deformed_positions
from ..core.timeline import NS
from ..plotting import pyplot, save_figure
from .bag import Recording
from .key_numbers import grid_shape

MAX_GIF_FRAMES = 100
PLOT_LEAD_S = 0.5     # histories start this long before the first command (the idle wait is cut)
VIEW_ELEV, VIEW_AZIM = 12.0, 215.0   # from behind and above the right wing (REP 103: x forward, y left)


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
    plt = pyplot()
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
    return save_figure(fig, path)


def plot_node_histories(rec: Recording, nodes: Dict[str, int], model, t_ref_ns: int, path) -> Path:
    """Fig. 9–10: w of the sample nodes (recorded), with the node positions on the planform."""
    plt = pyplot()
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
    return save_figure(fig, path)


def _draw_wing(ax, pts: np.ndarray, shape, wmax: float, cmap, limits):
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
    plt = pyplot()
    idx, period = first_cycle_indices(rec, segments)
    nsp, nch = grid_shape(model)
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
    return save_figure(fig, path)


def animate(rec: Recording, model, t_ref_ns: int, path, max_frames: int = MAX_GIF_FRAMES, fps: int = 10) -> Path:
    """Animated GIF of the recorded run (≤ ``max_frames`` frames, evenly spread)."""
    plt = pyplot()
    first = int(np.searchsorted(rec.points_t_ns, t_ref_ns - int(PLOT_LEAD_S * 1e9)))
    n = rec.points_t_ns.size - first
    if n < 1:
        first, n = 0, rec.points_t_ns.size
    idx = first + np.unique(np.linspace(0, n - 1, min(max_frames, n)).round().astype(int))
    shape = grid_shape(model)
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
