"""Figures of the hinge loads (``efw_ros.hinge``): M_h(t) against the rigid-wing I_xx γ̈, and the
steady-sine sizing heat maps. matplotlib through ``efw_ros.plotting``."""
from __future__ import annotations

import math

import numpy as np

from ..core.errors import InputError, require_array
from ..plotting import pyplot, save_figure


def plot_hinge_moment(t, hinge_moment, rigid_moment, path, gamma_dot=None, title: str = ""):
    """M_h(t) [N·m] against I_xx γ̈ (the rigid wing); with ``gamma_dot`` a second panel of the
    power M_h γ̇ and I_xx γ̈ γ̇ [W]. Returns the PNG path."""
    t = require_array("t", t)
    mh = require_array("hinge_moment", hinge_moment, t.shape[0])
    mr = require_array("rigid_moment", rigid_moment, t.shape[0])
    gd = None if gamma_dot is None else require_array("gamma_dot", gamma_dot, t.shape[0])
    plt = pyplot()
    rows = 1 if gd is None else 2
    fig, axes = plt.subplots(rows, 1, figsize=(7.2, 2.9 * rows + 0.4), sharex=True, squeeze=False)
    ax = axes[0][0]
    ax.plot(t, mr, color="0.55", lw=1.2, label="rigid wing: $I_{xx}\\ddot\\gamma$")
    ax.plot(t, mh, color="C3", lw=1.2, label="elastic wing: $M_h = I_{xx}\\ddot\\gamma - \\sum\\Gamma_r\\ddot\\eta_r$")
    ax.set_ylabel("hinge moment [N·m]")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(title or (f"servo moment on the wing: peak |M_h| {np.abs(mh).max():.3f} N·m, "
                           f"rigid {np.abs(mr).max():.3f} N·m"), fontsize=9)
    if gd is not None:
        ax = axes[1][0]
        ax.plot(t, mr * gd, color="0.55", lw=1.2, label="rigid wing")
        ax.plot(t, mh * gd, color="C0", lw=1.2, label="elastic wing: $M_h\\dot\\gamma$")
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel("hinge power [W]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[-1][0].set_xlabel("t [s]")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges around the (sorted) centres ``v`` for pcolormesh."""
    if v.shape[0] == 1:
        h = 0.5 * max(abs(v[0]), 1.0)
        return np.array([v[0] - h, v[0] + h])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def plot_sizing_heatmap(sizing, path):
    """Heat maps over the command grid (frequency × amplitude) of the steady peak |M_h|, the peak
    power and the ratio elastic/rigid peak moment (``hinge.SineSizing``). Returns the PNG path."""
    f = np.asarray(sizing.frequency_hz, dtype=float)
    a_deg = np.degrees(np.asarray(sizing.amplitude, dtype=float))
    if np.any(np.diff(f) <= 0) or np.any(np.diff(a_deg) <= 0):
        raise InputError("sizing", "the heat map needs strictly increasing amplitudes and frequencies")
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(sizing.rigid_peak_moment > 0, sizing.peak_moment / sizing.rigid_peak_moment, math.nan)
    panels = (("steady peak |M_h| [N·m]", sizing.peak_moment, "viridis"),
              ("steady peak |M_h γ̇| [W]", sizing.peak_power, "magma"),
              ("peak |M_h| / rigid I_xx|γ̈|", ratio, "RdBu_r"))
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(13.0, 4.0))
    fe, ae = _edges(f), _edges(a_deg)
    small = f.size * a_deg.size <= 64
    for ax, (label, data, cmap) in zip(axes, panels):
        kw = {}
        if cmap == "RdBu_r":          # diverging around 1 (the rigid estimate), log scale
            span = np.nanmax(np.abs(np.log(ratio))) if np.isfinite(ratio).any() else 1.0
            span = span if span > 0 else 0.1
            from matplotlib.colors import LogNorm
            kw = dict(norm=LogNorm(vmin=math.exp(-span), vmax=math.exp(span)))
        im = ax.pcolormesh(fe, ae, data, cmap=cmap, shading="flat", **kw)
        fig.colorbar(im, ax=ax, shrink=0.9, label=label)
        if small:
            for i, a in enumerate(a_deg):
                for j, fr in enumerate(f):
                    ax.text(fr, a, f"{data[i, j]:.3g}", ha="center", va="center", fontsize=7,
                            bbox=dict(boxstyle="round,pad=0.15", fc="w", ec="none", alpha=0.6))
        ax.set_xlabel("command frequency [Hz]")
        ax.set_ylabel("command amplitude [deg]")
        ax.set_title(label, fontsize=9)
    sv = sizing.servo
    fig.suptitle(f"steady sine command through the servo (ζ_c = {sv.zeta_c:g}, ω_c = {sv.omega_c:g} rad/s)",
                 fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)
