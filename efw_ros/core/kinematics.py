"""Positions of the deformed, flapping wing (the paper's Eq. 58–62).

Wing (FE) frame: x from the leading edge aft, y along the span from the root hinge, w (and z) up.
The paper's rigid body frame R has x^R forward, y^R along the right wing, z^R down, so a wing
point is (x^R, y^R, z^R) = (−x, y, −(z + w)); the flap rotation (Eq. 58, positive γ = downstroke)
takes it to the inertial frame I (origin at the hinge = root leading edge, x^I forward, y^I right,
z^I down)::

    x^I = −x,   y^I = y cosγ + h sinγ,   z^I = y sinγ − h cosγ,   h = z + w.

(The printed Eq. 61–62 put z^E = Σ η_rφ_r in the z^R slot; with w measured up, as Eq. 15 needs,
the body-frame component is −w: see docs/dynamics.md.) The ROS REP 103 frame (x forward, y left,
z up) is the inertial frame turned 180° about x: (x^I, −y^I, −z^I).

Two wings (``side``): the model is a right wing (along −y of REP 103, +y of the ICS). The left
wing is its mirror image in the body's plane of symmetry, y → −y (in either frame), so it lies
along +y of REP 103, and a positive γ is the downstroke for both wings. The mirror lives here
only: the cloud, the mesh and the hinge wrench all follow it (``side_sign``, ``wrench_mirror``).
A mirror maps a force (a vector) to (F_x, −F_y, F_z) and a moment (a pseudovector, det = −1) to
(−M_x, M_y, −M_z).
"""
from __future__ import annotations

import math

import numpy as np

from .errors import InputError

FRAMES = ("rep103", "paper")
#: the right wing is the model's; the left is its mirror image y → −y
SIDES = ("right", "left")


def require_side(side: str) -> str:
    """``side`` if it is 'right' or 'left', else InputError('side')."""
    if side not in SIDES:
        raise InputError("side", f"expected 'right' or 'left', got {side!r}")
    return side


def side_sign(side: str) -> float:
    """The factor of y of ``side``'s wing: +1 for the right wing (the model's), −1 for the left."""
    return 1.0 if require_side(side) == "right" else -1.0


def wrench_mirror(side: str) -> np.ndarray:
    """Factors of [F_x, F_y, F_z, M_x, M_y, M_z] (``hinge.HingeLoads.wrench``) for ``side``: ones
    for the right wing; for the left, the mirror y → −y: force (F_x, −F_y, F_z), moment (a
    pseudovector) (−M_x, M_y, −M_z). M_x of the left wing is −M_h: its positive γ (the
    downstroke) turns it about −x."""
    s = side_sign(side)
    return np.array([1.0, s, 1.0, s, 1.0, s])


def elastic_displacement(shapes, eta) -> np.ndarray:
    """z_E = Σ_r η_r φ_r (Eq. 61), along +z (up). ``shapes`` (n_modes, n_nodes); ``eta`` (n_modes,)
    gives (n_nodes,), ``eta`` (n_modes, n_t) gives (n_t, n_nodes)."""
    shapes = np.asarray(shapes, dtype=float)
    eta = np.asarray(eta, dtype=float)
    if shapes.ndim != 2:
        raise InputError("shapes", f"expected shape (n_modes, n_nodes), got {shapes.shape}")
    if eta.ndim not in (1, 2) or eta.shape[0] != shapes.shape[0]:
        raise InputError("eta", f"expected shape ({shapes.shape[0]},) or ({shapes.shape[0]}, n_t), got {eta.shape}")
    return eta @ shapes if eta.ndim == 1 else eta.T @ shapes


def deformed_positions(nodes, w, gamma, frame: str = "rep103", side: str = "right") -> np.ndarray:
    """Inertial positions (Eq. 62) of the wing nodes with out-of-plane displacement ``w`` at flap
    angle ``gamma`` [rad]. ``nodes`` (n_nodes, 2) = (x aft, y span) or (n_nodes, 3) with z up;
    ``w`` (..., n_nodes); ``gamma`` scalar or (...). Returns (..., n_nodes, 3) in ``frame``:
    "rep103" (x forward, y left, z up) or "paper" (the ICS: x forward, y right, z down), of the
    ``side`` wing ('left': the mirror image y → −y)."""
    nodes = np.asarray(nodes, dtype=float)
    if nodes.ndim != 2 or nodes.shape[1] not in (2, 3):
        raise InputError("nodes", f"expected shape (n_nodes, 2) or (n_nodes, 3), got {nodes.shape}")
    w = np.asarray(w, dtype=float)
    if w.ndim < 1 or w.shape[-1] != nodes.shape[0]:
        raise InputError("w", f"expected shape (..., {nodes.shape[0]}), got {w.shape}")
    if frame not in FRAMES:
        raise InputError("frame", f"expected one of {FRAMES}, got {frame!r}")
    left = side_sign(side) < 0
    g = np.asarray(gamma, dtype=float)
    try:
        lead = np.broadcast_shapes(w.shape[:-1], g.shape)
    except ValueError:
        raise InputError("gamma", f"shape {g.shape} does not broadcast with w's leading shape {w.shape[:-1]}") from None
    c = np.cos(g)[..., None]
    s = np.sin(g)[..., None]
    h = w + nodes[:, 2] if nodes.shape[1] == 3 else w
    y = nodes[:, 1]
    out = np.empty(lead + (nodes.shape[0], 3))
    out[..., 0] = -nodes[:, 0]
    if frame == "paper":
        out[..., 1] = y * c + h * s
        out[..., 2] = y * s - h * c
    else:
        out[..., 1] = -(y * c + h * s)
        out[..., 2] = h * c - y * s
    if left:
        out[..., 1] *= -1.0
    return out


def deformed_wing(nodes, shapes, eta, gamma, frame: str = "rep103", side: str = "right"):
    """(positions (..., n_nodes, 3), z_E (..., n_nodes)) of the ``side`` wing at modal state
    ``eta`` ((n_modes,) or (n_modes, n_t)) and flap angle ``gamma``: Eq. 61 then Eq. 62 — what
    wing_node publishes and the bag analysis re-evaluates."""
    w = elastic_displacement(shapes, eta)
    return deformed_positions(nodes, w, gamma, frame=frame, side=side), w


class WingKinematics:
    """``deformed_wing`` (REP 103) prepared for one wing and evaluated once per published sample:
    the same arithmetic into preallocated buffers, without the checks and temporaries.

    ``update(eta, gamma)`` fills ``cloud``, a (n_nodes, 4) little-endian float32 array of
    x, y, z, w (the ``wing/points`` layout; x = −x_aft is set once), and ``w`` (float64, z_E of
    Eq. 61), and returns ``cloud``. The arrays are overwritten by the next update. ``cloud``
    may be given (e.g. a message template's field, so the update writes the message in place).

    Per sample: w = η Φ (one product), then Eq. 62's rotation of (w, ∓y) as one 2×2 product, and
    one cast copy of y, z, w into the float32 cloud: three array operations (a 100 Hz node pays
    mostly for the number of them, each starting from cold caches: docs/nodes.md "Performance")."""

    def __init__(self, nodes, shapes, side: str = "right", cloud: np.ndarray = None):
        nodes = np.asarray(nodes, dtype=float)
        shapes = np.asarray(shapes, dtype=float)
        if nodes.ndim != 2 or nodes.shape[1] != 2:
            raise InputError("nodes", f"expected shape (n_nodes, 2), got {nodes.shape}")
        if shapes.ndim != 2 or shapes.shape[1] != nodes.shape[0]:
            raise InputError("shapes", f"expected shape (n_modes, {nodes.shape[0]}), got {shapes.shape}")
        n = nodes.shape[0]
        self.side = require_side(side)
        self._sign = side_sign(side)
        self._shapes = np.ascontiguousarray(shapes)
        if cloud is None:
            cloud = np.zeros((n, 4), dtype="<f4")
        elif cloud.shape != (n, 4) or cloud.dtype != np.dtype("<f4"):
            raise InputError("cloud", f"expected a ({n}, 4) <f4 array, got {cloud.shape} {cloud.dtype}")
        self.cloud = cloud
        self.cloud[:, 0] = -nodes[:, 0]
        # float64 rows [y, z, w, ∓y], contiguous: rows 2–3 (w, ∓y) are the rotation's input, rows
        # 0–1 (y, z) its output, rows 0–2 the cloud's y, z, w (one cast copy; a ufunc writing a
        # strided float32 column with a cast costs several times the arithmetic)
        self._rows = np.zeros((4, n))
        self.w = self._rows[2]
        self._rows[3] = nodes[:, 1] * -self._sign        # −y for the right wing (negation is exact)
        self._rot = np.zeros((2, 2))

    @property
    def n_nodes(self) -> int:
        return int(self._rows.shape[1])

    @property
    def n_modes(self) -> int:
        return int(self._shapes.shape[0])

    def update(self, eta, gamma: float) -> np.ndarray:
        """x, y, z, w of the nodes at modal state ``eta`` (n_modes,) and flap angle ``gamma``."""
        rows, rot = self._rows, self._rot
        np.dot(eta, self._shapes, out=self.w)                   # Eq. 61
        c, s = math.cos(gamma), math.sin(gamma)
        # Eq. 62 in REP 103, as deformed_positions: y = ∓(y cos γ + w sin γ) = (∓y) cos γ ∓ w sin γ,
        # z = w cos γ − y sin γ = w cos γ + (∓y)(±sin γ): [y; z] = [[∓s, c], [c, ±s]] [w; ∓y]
        ss = self._sign * s
        rot[0, 0], rot[0, 1], rot[1, 0], rot[1, 1] = -ss, c, c, ss
        np.dot(rot, rows[2:], out=rows[:2])
        self.cloud[:, 1:] = rows[:3].T                          # y, z, w into the float32 cloud
        return self.cloud
