"""The wing's modal model: natural frequencies ω_r, mode shapes φ_r, generalised inertial moments
Γ_r (Eq. 16) and modal damping ζ_r, and its own ``.npz`` file.

This is the bottom of the model's sources: the plate + rod finite-element model (``fem``), the
paper's tables (``modal_tables``) and CalculiX results (``calculix_results``) each build a ModalModel, and
``model_sources`` picks one of them for a file or a wing config. Nothing here imports them.

Mode shapes are the out-of-plane displacement w (+z, the wing frame of docs/architecture.md) of the
mass-normalised modes (φᵀMφ = 1) at the mesh nodes, in the node order
k = j·(n_chord+1) + i (i along the chord from the leading edge, j along the span from the root).

``.npz`` file (``ModalModel.save``/``load``, format_version 1)::

    format_version   int      1
    kind             str      "efw_ros.modal_model"
    efw_ros_version  str      package version that wrote the file
    omega            (n,)     natural circular frequencies ω_r [rad/s]
    gim              (n,)     generalised inertial moments Γ_r [kg·m]
    zeta             (n,)     modal damping ratios ζ_r
    total_mass       ()       [kg] (nan if unknown)
    inertia_hinge    ()       ∫y² dm about the root axis [kg·m²] (nan if unknown)
    source           str      "fem" | "table" | "calculix"
    input_digest     str      WingConfig.digest() for FEM models (else a digest of the input file)
    nodes            (N, 2)   optional: node x (aft), y (span) [m]
    elements         (E, 4)   optional: quad node indices, counter-clockwise seen from +z
    shapes           (n, N)   optional: w of the mass-normalised modes [1/√kg]
    grid             (2,)     optional: (n_span_elements, n_chord_elements)
    static_moment    ()       optional: S_y = ∫y dm about the hinge axis [kg·m]
    product_xy       ()       optional: P_xy = ∫x y dm [kg·m²]
    participation_z  (n,)     optional: p_r = φ_rᵀ M e, e the rigid translation w = 1 (= ∫φ_r dm)
    participation_ry (n,)     optional: c_r = φ_rᵀ M s, s the rigid rotation about +y (w = −x, twist 1)

The last four are the hinge-load constants (``efw_ros.core.hinge``, docs/dynamics.md §12): for FEM
models from the consistent mass matrix on all DOF (``fem.hinge_constants``), for CalculiX models
from its participation factors (Z-COMPONENT, Y-ROTATION) and EMAS output, absent for tables.
Files written before they existed load with them missing (None / nan); the hinge loads that need
them are then unavailable (the hinge moment needs only Γ_r and inertia_hinge). φ_r is in 1/√kg, so
p_r is in √kg, c_r (like Γ_r) in √kg·m (the paper writes kg·m).
"""
from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Optional, Sequence, Tuple, Union

import numpy as np

from .. import __version__
from .errors import InputError, require_array, require_finite

FORMAT_VERSION = 1
KIND = "efw_ros.modal_model"
SOURCES = ("fem", "table", "calculix")


def _frozen(a: Optional[np.ndarray]) -> Optional[np.ndarray]:
    if a is not None:
        a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class ModalModel:
    """Modal model of the wing (see the module docstring for units and node order)."""

    omega: np.ndarray
    gim: np.ndarray
    zeta: np.ndarray
    nodes: Optional[np.ndarray] = None
    elements: Optional[np.ndarray] = None
    shapes: Optional[np.ndarray] = None
    total_mass: float = math.nan
    inertia_hinge: float = math.nan
    source: str = "table"
    input_digest: str = ""
    grid: Optional[Tuple[int, int]] = None
    static_moment: float = math.nan
    product_xy: float = math.nan
    participation_z: Optional[np.ndarray] = None
    participation_ry: Optional[np.ndarray] = None

    def __post_init__(self):
        omega = require_array("omega", self.omega)
        n = omega.shape[0]
        if n < 1:
            raise InputError("omega", "needs at least one mode")
        if not np.all(omega > 0):
            raise InputError("omega", "natural frequencies must be > 0")
        gim = require_array("gim", self.gim, n)
        zeta = require_array("zeta", self.zeta, n, broadcast=True)
        if not np.all((zeta >= 0) & (zeta < 1)):
            raise InputError("zeta", "modal damping ratios must be in [0, 1)")
        nodes = None
        if self.nodes is not None:
            nodes = require_array("nodes", self.nodes, vector=False)
            if nodes.ndim != 2 or nodes.shape[1] != 2 or nodes.shape[0] < 1:
                raise InputError("nodes", f"expected shape (n_nodes, 2), got {nodes.shape}")
        elements = None
        if self.elements is not None:
            if nodes is None:
                raise InputError("elements", "given without nodes")
            e = np.asarray(self.elements)
            if e.ndim != 2 or e.shape[1] != 4 or not np.issubdtype(e.dtype, np.integer):
                raise InputError("elements", f"expected an integer array of shape (n_elem, 4), got {e.dtype} {e.shape}")
            if e.size and (e.min() < 0 or e.max() >= nodes.shape[0]):
                raise InputError("elements", "node index out of range")
            elements = e.astype(np.int64)
        shapes = None
        if self.shapes is not None:
            if nodes is None:
                raise InputError("shapes", "given without nodes")
            shapes = require_array("shapes", self.shapes, vector=False)
            if shapes.shape != (n, nodes.shape[0]):
                raise InputError("shapes", f"expected shape (n_modes, n_nodes) = ({n}, {nodes.shape[0]}), got {shapes.shape}")
        grid = None
        if self.grid is not None:
            g = tuple(int(v) for v in np.asarray(self.grid).ravel())
            if len(g) != 2 or min(g) < 1:
                raise InputError("grid", f"expected (n_span_elements, n_chord_elements) >= 1, got {self.grid!r}")
            if nodes is not None and (g[0] + 1) * (g[1] + 1) != nodes.shape[0]:
                raise InputError("grid", f"{g} does not match {nodes.shape[0]} nodes")
            grid = g
        tm = float(self.total_mass)
        ih = float(self.inertia_hinge)
        for name, v in (("total_mass", tm), ("inertia_hinge", ih)):
            if not math.isnan(v):
                require_finite(name, v, positive=True)
        sm = float(self.static_moment)
        pxy = float(self.product_xy)
        for name, v in (("static_moment", sm), ("product_xy", pxy)):
            if not math.isnan(v):
                require_finite(name, v)
        pz = None if self.participation_z is None else require_array("participation_z", self.participation_z, n)
        pry = None if self.participation_ry is None else require_array("participation_ry", self.participation_ry, n)
        if self.source not in SOURCES:
            raise InputError("source", f"expected one of {SOURCES}, got {self.source!r}")
        if not isinstance(self.input_digest, str):
            raise InputError("input_digest", f"expected a string, got {self.input_digest!r}")
        for name, v in (("omega", omega), ("gim", gim), ("zeta", zeta), ("nodes", nodes),
                        ("elements", elements), ("shapes", shapes), ("participation_z", pz),
                        ("participation_ry", pry)):
            object.__setattr__(self, name, _frozen(v))
        object.__setattr__(self, "grid", grid)
        object.__setattr__(self, "total_mass", tm)
        object.__setattr__(self, "inertia_hinge", ih)
        object.__setattr__(self, "static_moment", sm)
        object.__setattr__(self, "product_xy", pxy)

    # -- derived quantities -------------------------------------------------------------------
    @property
    def frequencies_hz(self) -> np.ndarray:
        return self.omega / (2.0 * math.pi)

    @property
    def n_modes(self) -> int:
        return int(self.omega.shape[0])

    @property
    def n_nodes(self) -> int:
        return 0 if self.nodes is None else int(self.nodes.shape[0])

    @property
    def gim_share(self) -> float:
        """Σ Γ_r² / I_xx: the share of the hinge inertia the modes capture (nan if unknown)."""
        return float(np.sum(self.gim ** 2) / self.inertia_hinge)

    def truncated(self, n: int) -> "ModalModel":
        """The first ``n`` modes."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= self.n_modes:
            raise InputError("n_modes", f"must be an integer in [1, {self.n_modes}], got {n!r}")
        def first(a):
            return None if a is None else a[:n]
        return replace(self, omega=self.omega[:n], gim=self.gim[:n], zeta=self.zeta[:n], shapes=first(self.shapes),
                       participation_z=first(self.participation_z), participation_ry=first(self.participation_ry))

    def with_damping(self, zeta: Union[float, Sequence[float]]) -> "ModalModel":
        """The same modes with damping ζ (one value for all modes or one per mode)."""
        return replace(self, zeta=zeta)

    # -- files --------------------------------------------------------------------------------
    def save(self, path) -> Path:
        """Write the documented ``.npz`` (atomically: a temporary file then rename)."""
        p = Path(path)
        data = dict(format_version=np.int64(FORMAT_VERSION), kind=np.str_(KIND),
                    efw_ros_version=np.str_(__version__), omega=self.omega, gim=self.gim,
                    zeta=self.zeta, total_mass=np.float64(self.total_mass),
                    inertia_hinge=np.float64(self.inertia_hinge), source=np.str_(self.source),
                    input_digest=np.str_(self.input_digest))
        for name in ("nodes", "elements", "shapes", "participation_z", "participation_ry"):
            if getattr(self, name) is not None:
                data[name] = getattr(self, name)
        for name in ("static_moment", "product_xy"):
            if not math.isnan(getattr(self, name)):
                data[name] = np.float64(getattr(self, name))
        if self.grid is not None:
            data["grid"] = np.array(self.grid, dtype=np.int64)
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=p.name + ".", suffix=".tmp.npz")
        os.close(fd)
        try:
            np.savez(tmp, **data)
            os.replace(tmp, p)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        return p

    @classmethod
    def load(cls, path) -> "ModalModel":
        """Read a ``.npz`` written by ``save``; a malformed or foreign file raises InputError."""
        p = Path(path)
        if not p.is_file():
            raise InputError("modal_model", f"no such file: {p}")
        try:
            with np.load(p, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except Exception as exc:
            raise InputError("modal_model", f"{p} is not a readable .npz file ({exc})") from None
        if "format_version" not in data:
            raise InputError("format_version", f"{p} is not an efw_ros modal model (no format_version)")
        if "kind" in data and str(data["kind"]) != KIND:
            raise InputError("kind", f"{p} holds {str(data['kind'])!r}, not {KIND!r}")
        try:
            version = int(data["format_version"])
        except (TypeError, ValueError):
            raise InputError("format_version", f"not an integer: {data['format_version']!r}") from None
        if version != FORMAT_VERSION:
            raise InputError("format_version", f"{p} has format_version {version}; this efw_ros reads {FORMAT_VERSION}")
        for key in ("omega", "gim", "zeta", "source"):
            if key not in data:
                raise InputError(key, f"missing from {p}")

        def scalar(key, default=math.nan):
            if key not in data:
                return default
            v = data[key]
            if v.shape != ():
                raise InputError(key, f"expected a scalar, got shape {v.shape}")
            return v.item()

        return cls(omega=data["omega"], gim=data["gim"], zeta=data["zeta"],
                   nodes=data.get("nodes"), elements=data.get("elements"), shapes=data.get("shapes"),
                   total_mass=scalar("total_mass"), inertia_hinge=scalar("inertia_hinge"),
                   source=str(scalar("source")), input_digest=str(scalar("input_digest", "")),
                   grid=None if "grid" not in data else tuple(int(v) for v in data["grid"].ravel()),
                   static_moment=scalar("static_moment"), product_xy=scalar("product_xy"),
                   participation_z=data.get("participation_z"), participation_ry=data.get("participation_ry"))
