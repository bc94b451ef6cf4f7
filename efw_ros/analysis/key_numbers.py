"""Key numbers of a recorded run: the sample nodes (LE tip, TE tip, mid-span), the scenario's start
(the first commanded segment), the peaks and residual of the recorded elastic displacement, and
the servo-sizing numbers of the hinge moment (``hinge_series``, ``core.hinge.hinge_numbers``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Sequence, Tuple

import numpy as np

from ..core.hinge import HingeLoads
from ..core.timeline import NS, starts_at_rest

#: the hinge moment is evaluated on this grid [ns] for the sizing numbers and the figure
HINGE_STEP_NS = 1_000_000


def grid_shape(model) -> Tuple[int, int]:
    """(nodes along the span, nodes along the chord) of the model's mesh."""
    if model.grid is not None:
        ns, nc = model.grid
        return ns + 1, nc + 1
    nc1 = int(np.sum(np.isclose(model.nodes[:, 1], model.nodes[0, 1])))
    return model.n_nodes // nc1, nc1


def sample_nodes(model) -> Dict[str, int]:
    """Leading-edge tip, trailing-edge tip and the mid-span mid-chord node (node order of
    docs/architecture.md)."""
    nsp, nch = grid_shape(model)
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


@dataclass
class HingeSeries:
    """M_h(t) of a replayed run on a uniform grid: ``t`` [s from t_ref], γ̇ [rad/s], M_h and the
    rigid wing's I_xx γ̈ [N·m]."""

    t: np.ndarray
    gamma_dot: np.ndarray
    hinge_moment: np.ndarray
    rigid_moment: np.ndarray


def hinge_series(timeline, model, t_ref_ns: int, t_end_ns: int, step_ns: int = HINGE_STEP_NS) -> HingeSeries:
    """The hinge moment M_h = I_xx γ̈ − Σ Γ_r η̈_r (docs/dynamics.md §12) of the replayed ``timeline``
    every ``step_ns`` from ``t_ref_ns`` to ``t_end_ns`` (the closed form, not the recorded samples:
    the peaks do not depend on the publication rate). InputError if the model has no I_xx."""
    loads = HingeLoads.from_model(model)
    loads.require("torque_x")
    t_ns = np.arange(int(t_ref_ns), int(t_end_ns) + 1, int(step_ns), dtype=np.int64)
    st = timeline.state(t_ns)
    return HingeSeries(t=(t_ns - np.int64(t_ref_ns)) * NS, gamma_dot=np.asarray(st.gamma_dot),
                       hinge_moment=loads.moment(st.gamma_ddot, st.eta, st.eta_dot),
                       rigid_moment=loads.rigid_moment(st.gamma_ddot))
