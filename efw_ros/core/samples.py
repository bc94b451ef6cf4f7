"""What wing_node publishes at a block of upcoming stamps, computed at once.

The closed form gives the state at any instant the timeline already knows, so while no new
segment arrives the node's next K samples can be evaluated together: ``WingSampler.block``
takes the rows γ, γ̇, γ̈, η, η̇ at K stamps (``Timeline.evaluate``) and computes, with a few array
operations for all K, what each sample publishes: the cloud (``kinematics.deformed_wing``, Eq.
61–62, float32 x, y, z, w), the hinge wrench (``hinge.HingeLoads.wrench`` times the side's
mirror factors) and the peak |w| the diagnostics track. A node publishing at 100 Hz pays mostly
for the number of array operations per tick, each from cold caches (docs/nodes.md
"Performance"), so a block of 16 samples costs about as much as three single ones. The node
drops the block when its timeline changes (``Lookahead``, below); the single-sample path
(``kinematics.WingKinematics``) serves the samples right after a change.

Pure numpy: no ROS.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from .errors import InputError
from .hinge import HingeLoads
from .kinematics import deformed_wing, require_side, wrench_mirror


class SampleBlock:
    """The samples at stamps ``t_ns`` (K,) int64: ``gamma``, ``gamma_dot``, ``gamma_ddot`` (lists
    of K floats), ``eta``, ``eta_dot`` (n_modes, K), ``cloud`` (K, n_nodes, 4) little-endian
    float32 x, y, z, w (REP 103), ``w`` (K, n_nodes) float64, ``wrench`` (K, 6) (None without
    hinge loads), ``peak_abs_w`` (list of K floats)."""

    __slots__ = ("t_ns", "gamma", "gamma_dot", "gamma_ddot", "eta", "eta_dot", "cloud", "w", "wrench",
                 "peak_abs_w")

    def __init__(self, t_ns, gamma, gamma_dot, gamma_ddot, eta, eta_dot, cloud, w, wrench, peak_abs_w):
        self.t_ns, self.gamma, self.gamma_dot, self.gamma_ddot = t_ns, gamma, gamma_dot, gamma_ddot
        self.eta, self.eta_dot, self.cloud, self.w, self.wrench, self.peak_abs_w = (eta, eta_dot, cloud, w, wrench,
                                                                                     peak_abs_w)

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])


class WingSampler:
    """One wing's published quantities for blocks of stamps: ``nodes`` (n_nodes, 2), mass-normalised
    ``shapes`` (n_modes, n_nodes), ``loads`` (or None: no wrench), ``side``."""

    def __init__(self, nodes, shapes, side: str = "right", loads: Optional[HingeLoads] = None):
        self.nodes = np.asarray(nodes, dtype=float)
        self.shapes = np.asarray(shapes, dtype=float)
        if self.nodes.ndim != 2 or self.nodes.shape[1] != 2:
            raise InputError("nodes", f"expected shape (n_nodes, 2), got {self.nodes.shape}")
        if self.shapes.ndim != 2 or self.shapes.shape[1] != self.nodes.shape[0]:
            raise InputError("shapes", f"expected shape (n_modes, {self.nodes.shape[0]}), got {self.shapes.shape}")
        self.side = require_side(side)
        self.loads = loads
        self.mirror = wrench_mirror(side)        # factors of [F; M] for this side

    @property
    def n_modes(self) -> int:
        return int(self.shapes.shape[0])

    def block(self, t_ns, rows) -> SampleBlock:
        """The block at stamps ``t_ns`` (K,) from the timeline's ``rows`` (3+2n, K) there."""
        rows = np.asarray(rows, dtype=float)
        n = self.n_modes
        t = np.asarray(t_ns, dtype=np.int64)
        if rows.shape != (3 + 2 * n, t.shape[0]):
            raise InputError("rows", f"expected shape ({3 + 2 * n}, {t.shape[0]}), got {rows.shape}")
        g, gd, gdd = rows[0], rows[1], rows[2]
        eta, eta_dot = rows[3:3 + n], rows[3 + n:]
        xyz, w = deformed_wing(self.nodes, self.shapes, eta, g, side=self.side)
        cloud = np.empty(xyz.shape[:2] + (4,), dtype="<f4")
        cloud[..., :3] = xyz
        cloud[..., 3] = w
        wrench = None
        if self.loads is not None:
            wrench = np.ascontiguousarray((self.loads.wrench(g, gd, gdd, eta, eta_dot) * self.mirror[:, None]).T)
        peak = np.abs(w).max(axis=1).tolist()
        return SampleBlock(t, g.tolist(), gd.tolist(), gdd.tolist(), eta, eta_dot, cloud, w, wrench, peak)


class Lookahead:
    """Which samples of a publication grid (period ``period_ns``) come from a block: right after
    the timeline changed (``changed``: a new segment, a clock jump), the samples are evaluated one
    by one; each sample published since lets the next block cover one stamp more, up to
    ``max_block``. So a command stream that changes the timeline every tick costs no wasted
    blocks, and a steady command is evaluated ``max_block`` stamps at a time. ``index(t)``: t's
    row in the current block, or −1; ``stamps_from(t)``: the stamps of the next block from t
    (None: evaluate t alone)."""

    def __init__(self, period_ns: int, max_block: int):
        self.period_ns = max(1, int(period_ns))
        self.max_block = max(1, int(max_block))
        self.block: Optional[SampleBlock] = None
        self._t0 = 0
        self._stable = 0

    def changed(self) -> None:
        self.block = None
        self._stable = 0

    def set(self, block: SampleBlock) -> None:
        self.block = block
        self._t0 = int(block.t_ns[0])

    def index(self, t_ns: int) -> int:
        b = self.block
        if b is None:
            return -1
        j, r = divmod(t_ns - self._t0, self.period_ns)
        return j if r == 0 and 0 <= j < len(b) else -1

    def stamps_from(self, t_ns: int) -> Optional[np.ndarray]:
        k = min(self.max_block, self._stable)
        return None if k < 2 else t_ns + self.period_ns * np.arange(k, dtype=np.int64)

    def served(self) -> None:
        self._stable += 1
