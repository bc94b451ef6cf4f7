"""Mode-count convergence of the elastic displacement (the paper's Fig. 10–11).

The elastic displacement z^E = Σ_r φ_r η_r (Eq. 61; here w, +z up) at a wing node is computed with
the first 1, 2, …, n modes over a flapping scenario. The modal equations (Eq. 9, 15) are uncoupled
and the servo does not depend on the modes, so η_r is the same whatever the number of modes kept:
one exact timeline with n modes gives all the truncations as partial sums over r.

``scenario`` is anything with ``.timeline(model) -> efw_ros.core.timeline.Timeline`` (e.g. a
``efw_ros.core.scenario.Scenario``); ``None`` is the paper's case study, ``config/scenario_paper.yaml``
(Table 3): γ_max = 30°, 1 Hz sine from rest, hold γ_glide = 5° from 4.2 s, servo ζ_c = 0.5,
ω_c = 6 rad/s.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from ..core.errors import InputError, require_finite
from ..core.resources import installed_config
from ..core.scenario import load_scenario, seconds_to_ns
from ..plotting import pyplot, save_figure


@dataclass(frozen=True)
class ModeConvergence:
    """z^E at one node with the first 1..n modes (row k: k+1 modes) and its convergence."""

    node: int                 # node index (docs/architecture.md node order)
    node_xy: np.ndarray       # (2,) x aft, y span [m]
    t: np.ndarray             # (n_t,) [s]
    z: np.ndarray             # (n, n_t) w at the node with 1..n modes [m]
    peak: np.ndarray          # (n,) max_t |z| [m]
    peak_rel_diff: np.ndarray     # (n,) |peak_k − peak_n| / peak_n
    history_rel_diff: np.ndarray  # (n,) max_t |z_k − z_n| / peak_n (both nan if peak_n = 0)

    @property
    def mode_counts(self) -> np.ndarray:
        return np.arange(1, self.z.shape[0] + 1)


def mode_convergence(model, scenario=None, node: Optional[int] = None, n_max: Optional[int] = None,
                     t_end: float = 10.0, dt: float = 1e-3) -> ModeConvergence:
    """Displacement history of ``node`` (default: the node of largest max_t|z^E| with n_max modes)
    over ``scenario`` (default the paper's, ``config/scenario_paper.yaml``) from 0 to ``t_end`` [s] every ``dt`` [s], with
    1..n_max modes (default all of the model's modes)."""
    if model.shapes is None or model.nodes is None:
        raise InputError("modal_model", f"a {model.source!r} model has no mode shapes")
    n = model.n_modes if n_max is None else int(n_max)
    if not 1 <= n <= model.n_modes:
        raise InputError("n_max", f"must be in 1..{model.n_modes}, got {n_max!r}")
    t_end = require_finite("t_end", t_end, positive=True)
    dt = require_finite("dt", dt, positive=True)
    if node is not None and not (isinstance(node, (int, np.integer)) and 0 <= node < model.n_nodes):
        raise InputError("node", f"must be a node index in 0..{model.n_nodes - 1}, got {node!r}")
    if scenario is None:
        scenario = load_scenario(installed_config("scenario_paper.yaml"))
    sub = model.truncated(n)
    step = max(1, seconds_to_ns("dt", dt))
    t_ns = np.arange(0, seconds_to_ns("t_end", t_end) + 1, step, dtype=np.int64)
    eta = scenario.timeline(sub).state(t_ns).eta             # (n, n_t)
    shapes = np.asarray(sub.shapes)                           # (n, n_nodes)
    if node is None:
        peak_all = np.zeros(model.n_nodes)
        for lo in range(0, t_ns.size, 2000):                  # w = Φᵀη in blocks (bounded memory)
            peak_all = np.maximum(peak_all, np.abs(shapes.T @ eta[:, lo:lo + 2000]).max(axis=1))
        node = int(np.argmax(peak_all))
    z = np.cumsum(shapes[:, node][:, None] * eta, axis=0)     # row k: Σ_{r<=k+1} φ_r η_r
    peak = np.abs(z).max(axis=1)
    ref = peak[-1]
    if ref > 0:
        peak_rel, hist_rel = np.abs(peak - ref) / ref, np.abs(z - z[-1]).max(axis=1) / ref
    else:  # a node that does not move (the hinge): relative differences are undefined
        peak_rel = hist_rel = np.full(n, np.nan)
    return ModeConvergence(node=int(node), node_xy=np.array(model.nodes[node], dtype=float), t=t_ns * 1e-9, z=z,
                           peak=peak, peak_rel_diff=peak_rel, history_rel_diff=hist_rel)


def plot_mode_convergence(result: ModeConvergence, path) -> Path:
    """Two panels: z^E(t) at the node with 1, 2, 3 and all modes; max|z^E| and its relative
    difference to all modes against the mode count (cf. the paper's Fig. 11)."""
    plt = pyplot()
    n = result.z.shape[0]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for k in sorted({0, 1, 2, n - 1} & set(range(n))):
        a.plot(result.t, result.z[k] * 1e3, lw=1.6 if k == n - 1 else 0.9, label=f"{k + 1} mode{'s' if k else ''}")
    a.set_xlabel("t [s]")
    a.set_ylabel("z^E = w [mm]")
    x, y = result.node_xy
    a.set_title(f"node {result.node} (x = {x * 1e3:.0f} mm, y = {y * 1e3:.0f} mm)", fontsize=10)
    a.grid(alpha=0.3)
    a.legend(fontsize=8)
    counts = result.mode_counts
    b.plot(counts, result.peak * 1e3, "o-", color="C0")
    b.set_xlabel("number of modes")
    b.set_ylabel("max |z^E| [mm]", color="C0")
    b.set_xticks(counts)
    b.grid(alpha=0.3)
    c = b.twinx()
    rel = np.where(result.peak_rel_diff > 0, result.peak_rel_diff, np.nan) * 100
    c.semilogy(counts, rel, "s--", color="C3", label="|Δ max| / max (all modes)")
    c.semilogy(counts, np.where(result.history_rel_diff > 0, result.history_rel_diff, np.nan) * 100,
               "^:", color="C2", label="max|Δ z(t)| / max (all modes)")
    c.axhline(0.5, color="0.5", lw=0.8)
    c.set_ylabel("difference to all modes [%]")
    c.legend(fontsize=8, loc="center right")
    b.set_title("convergence with the number of modes (cf. Fig. 11)", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, dpi=85)
