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
"""
from __future__ import annotations

import numpy as np

from .errors import InputError

FRAMES = ("rep103", "paper")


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


def deformed_positions(nodes, w, gamma, frame: str = "rep103") -> np.ndarray:
    """Inertial positions (Eq. 62) of the wing nodes with out-of-plane displacement ``w`` at flap
    angle ``gamma`` [rad]. ``nodes`` (n_nodes, 2) = (x aft, y span) or (n_nodes, 3) with z up;
    ``w`` (..., n_nodes); ``gamma`` scalar or (...). Returns (..., n_nodes, 3) in ``frame``:
    "rep103" (x forward, y left, z up) or "paper" (the ICS: x forward, y right, z down)."""
    nodes = np.asarray(nodes, dtype=float)
    if nodes.ndim != 2 or nodes.shape[1] not in (2, 3):
        raise InputError("nodes", f"expected shape (n_nodes, 2) or (n_nodes, 3), got {nodes.shape}")
    w = np.asarray(w, dtype=float)
    if w.ndim < 1 or w.shape[-1] != nodes.shape[0]:
        raise InputError("w", f"expected shape (..., {nodes.shape[0]}), got {w.shape}")
    if frame not in FRAMES:
        raise InputError("frame", f"expected one of {FRAMES}, got {frame!r}")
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
    return out


def deformed_wing(nodes, shapes, eta, gamma, frame: str = "rep103"):
    """(positions (..., n_nodes, 3), z_E (..., n_nodes)) of the wing at modal state ``eta``
    ((n_modes,) or (n_modes, n_t)) and flap angle ``gamma``: Eq. 61 then Eq. 62 — what
    wing_node publishes and the bag analysis re-evaluates."""
    w = elastic_displacement(shapes, eta)
    return deformed_positions(nodes, w, gamma, frame=frame), w
