"""The figure helpers every figure-drawing layer shares (matplotlib on the Agg backend): ``pyplot()``,
``save_figure``, and the figure of a core object they all may draw, the mode shapes of a
ModalModel (cf. the paper's Fig. 7). The figures themselves live in the layer that draws them
(the paper's studies in efw_ros.paper, a recorded run's in efw_ros.analysis). This module sits
between those layers and the core: it may import efw_ros.core and matplotlib, nothing else of
efw_ros; matplotlib is imported when the first figure is drawn.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .core.errors import InputError


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display needed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save_figure(fig, path, dpi=None) -> Path:
    """Save ``fig`` as ``path`` (parent directories created), close it and return the Path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=dpi)
    pyplot().close(fig)
    return p


def plot_mode_shapes(model, path, n_modes: int = 6) -> Path:
    """Contours of w (the mass-normalised mode shapes, +z up) over the wing planform for the
    first ``n_modes`` modes (cf. the paper's Fig. 7); x aft (chord), y along the span."""
    if model.shapes is None or model.nodes is None:
        raise InputError("modal_model", f"a {model.source!r} model has no mode shapes to plot")
    n = min(int(n_modes), model.n_modes)
    if n < 1:
        raise InputError("n_modes", f"must be >= 1, got {n_modes!r}")
    plt = pyplot()
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.3 * cols, 4.2 * rows), squeeze=False)
    x, y = model.nodes[:, 0], model.nodes[:, 1]
    for r in range(rows * cols):
        ax = axes[r // cols][r % cols]
        if r >= n:
            ax.set_visible(False)
            continue
        w = model.shapes[r]
        lim = float(np.max(np.abs(w))) or 1.0
        levels = np.linspace(-lim, lim, 21)
        if model.grid is not None:
            ns, nc = model.grid
            cs = ax.contourf(x.reshape(ns + 1, nc + 1), y.reshape(ns + 1, nc + 1), w.reshape(ns + 1, nc + 1),
                             levels=levels, cmap="RdBu_r")
        else:
            cs = ax.tricontourf(x, y, w, levels=levels, cmap="RdBu_r")
        ax.plot([0, 0], [y.min(), y.max()], color="k", lw=2)  # leading-edge rod
        ax.set_aspect("equal")
        ax.set_title(f"mode {r + 1}: {model.frequencies_hz[r]:.2f} Hz\nΓ = {model.gim[r]:+.4f} kg·m", fontsize=9)
        ax.set_xlabel("x (chord) [m]")
        ax.set_ylabel("y (span) [m]")
        fig.colorbar(cs, ax=ax, shrink=0.8, label="w [1/√kg]")
    fig.suptitle(f"Mode shapes w (+z up), {model.source} model", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)
