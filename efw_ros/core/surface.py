"""The deformed wing as a surface to look at (``wing/mesh``): two triangles per quad element over
the published node positions, each vertex coloured by its elastic displacement w with a
diverging colour map. Pure numpy (no matplotlib).

Colour map: Kenneth Moreland's "cool to warm" diverging map (*Diverging Color Maps for
Scientific Visualization*, ISVC 2009; the table CoolWarmUChar33 of
https://www.kennethmoreland.com/color-maps/, the same as matplotlib's ``coolwarm``): 33 sRGB
control points at s = k/32, linearly interpolated between them. s = 0 is blue (59, 76, 192),
s = ½ light grey (221, 221, 221), s = 1 red (180, 4, 38). A displacement w maps to
s = ½ + ½ w / range, clipped to [0, 1]: w ≤ −range (down) is blue, w = 0 grey, w ≥ +range
(up) red. The map's lightness falls symmetrically from the middle, so equal |w| look equally
strong on both sides.

Default range (``default_color_range``): 10 % of the wing's span. The paper scenario's peak
deflection is 62 mm = 12.5 % of the span, so a flapping like the paper's uses the whole colour
range (the tip saturates only near its peaks), and the range stays well inside the
small-deflection limit the wing's diagnostics warn at (25 % of the span,
``interfaces.health``).
"""
from __future__ import annotations

import numpy as np

from .errors import InputError, require_finite
from .kinematics import side_sign

#: Moreland's CoolWarmUChar33: sRGB (0-255) at s = k/32, k = 0..32
COOLWARM_RGB8 = (
    (59, 76, 192), (68, 90, 204), (77, 104, 215), (87, 117, 225), (98, 130, 234), (108, 142, 241),
    (119, 154, 247), (130, 165, 251), (141, 176, 254), (152, 185, 255), (163, 194, 255), (174, 201, 253),
    (184, 208, 249), (194, 213, 244), (204, 217, 238), (213, 219, 230), (221, 221, 221), (229, 216, 209),
    (236, 211, 197), (241, 204, 185), (245, 196, 173), (247, 187, 160), (247, 177, 148), (247, 166, 135),
    (244, 154, 123), (241, 141, 111), (236, 127, 99), (229, 112, 88), (222, 96, 77), (213, 80, 66),
    (203, 62, 56), (192, 40, 47), (180, 4, 38))
_S = np.linspace(0.0, 1.0, len(COOLWARM_RGB8))
_RGB = np.array(COOLWARM_RGB8, dtype=float).T / 255.0          # (3, 33)

#: default colour range as a fraction of the span (module docstring)
DEFAULT_RANGE_SPAN_FRACTION = 0.10


def diverging_colors(values, value_range: float, alpha: float = 1.0) -> np.ndarray:
    """(n, 4) float32 RGBA of ``values`` on the cool-warm map over [−value_range, +value_range]
    (module docstring): blue at −range, grey at 0, red at +range."""
    r = require_finite("value_range", value_range, positive=True)
    v = np.asarray(values, dtype=float).ravel()
    s = np.clip(v * (0.5 / r) + 0.5, 0.0, 1.0)
    out = np.empty((v.shape[0], 4), dtype=np.float32)
    for k in range(3):
        out[:, k] = np.interp(s, _S, _RGB[k])
    out[:, 3] = alpha
    return out


def wing_span(nodes) -> float:
    """Span [m] of the model's nodes (y from the root to the tip)."""
    y = np.asarray(nodes, dtype=float)[:, 1]
    return float(y.max() - y.min())


def default_color_range(model) -> float:
    """The default colour range of ``wing/mesh`` [m]: 10 % of the wing's span (module docstring)."""
    if model.nodes is None:
        raise InputError("nodes", "the modal model has no nodes")
    return DEFAULT_RANGE_SPAN_FRACTION * wing_span(model.nodes)


def quad_elements(model) -> np.ndarray:
    """(n_elements, 4) node indices of the model's quads, counter-clockwise seen from +z (the
    model's ``elements``, else the structured grid of ``grid`` in the node order of
    docs/architecture.md). InputError when the model has neither."""
    if model.elements is not None:
        return np.asarray(model.elements, dtype=np.int64)
    if model.grid is None:
        raise InputError("elements", "the modal model has neither elements nor a grid: no surface to draw")
    ns, nc = model.grid
    j, i = np.meshgrid(np.arange(ns), np.arange(nc), indexing="ij")
    k = (j * (nc + 1) + i).ravel()
    # (x aft, y out): i → i+1 is +x, j → j+1 is +y: (k, k+1, k+nc+2, k+nc+1) is counter-clockwise
    return np.column_stack([k, k + 1, k + nc + 2, k + nc + 1])


def triangle_indices(elements, side: str = "right") -> np.ndarray:
    """(2·n_elements, 3) node indices: each quad (a, b, c, d) as the triangles (a, b, c) and
    (a, c, d), which cover it. For the right wing both keep the quad's orientation
    (counter-clockwise seen from +z in the wing frame, which REP 103 turns by 180° about z: the
    surface faces up at γ = 0). The left wing is a mirror image, which reverses orientation, so its
    triangles are wound (a, c, b), (a, d, c): both wings face up."""
    e = np.asarray(elements, dtype=np.int64)
    if e.ndim != 2 or e.shape[1] != 4:
        raise InputError("elements", f"expected shape (n_elements, 4), got {e.shape}")
    a, b, c, d = e.T
    if side_sign(side) > 0:
        tri = np.stack([np.column_stack([a, b, c]), np.column_stack([a, c, d])], axis=1)
    else:
        tri = np.stack([np.column_stack([a, c, b]), np.column_stack([a, d, c])], axis=1)
    return tri.reshape(-1, 3)


class SurfaceMesh:
    """The triangle list of one wing, prepared: ``vertex_nodes`` (3 per triangle, element by
    element) index the node arrays; ``vertices(cloud)`` and ``colors(w)`` give the per-vertex
    positions (float64) and RGBA (float32) of one sample, ``write_vertices``/``write_colors`` the
    same into given arrays (a message template's fields)."""

    def __init__(self, elements, side: str, color_range: float):
        self.triangles = triangle_indices(elements, side)
        self.vertex_nodes = self.triangles.ravel()
        self.color_range = require_finite("mesh_color_range_m", color_range, positive=True)
        self._xyz = None

    @property
    def n_vertices(self) -> int:
        return int(self.vertex_nodes.shape[0])

    def write_vertices(self, cloud, out: np.ndarray) -> np.ndarray:
        """``out`` (n_vertices, 3) float64 = the cloud's x, y, z (``cloud`` (n_nodes, ≥ 3)) at each
        vertex. (np.take: cloud[idx, :3] costs ~10x more.)"""
        cloud = np.asarray(cloud)
        if self._xyz is None or self._xyz.shape[0] != cloud.shape[0]:
            self._xyz = np.empty((cloud.shape[0], 3))
        self._xyz[...] = cloud[:, :3]
        return np.take(self._xyz, self.vertex_nodes, axis=0, out=out)

    def write_colors(self, w, out: np.ndarray) -> np.ndarray:
        """``out`` (n_vertices, 4) float32 = the RGBA of the vertices from the nodes' w (n_nodes,)."""
        return np.take(diverging_colors(w, self.color_range), self.vertex_nodes, axis=0, out=out)

    def vertices(self, cloud) -> np.ndarray:
        return self.write_vertices(cloud, np.empty((self.n_vertices, 3)))

    def colors(self, w) -> np.ndarray:
        return self.write_colors(w, np.empty((self.n_vertices, 4), dtype=np.float32))
