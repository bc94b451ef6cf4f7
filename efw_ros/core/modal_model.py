"""The wing's modal model: natural frequencies ω_r, mode shapes φ_r, generalised inertial moments
Γ_r (Eq. 16) and modal damping ζ_r, and the files that hold them.

Sources: the plate + rod finite-element model (``efw_ros.core.fem``), the paper's tables
(``config/paper_modes.yaml``, Table 1 and Table 2) or a CalculiX result (``efw_ros.core.calculix``).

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
"""
from __future__ import annotations

import hashlib
import math
import os
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Optional, Sequence, Tuple, Union

import numpy as np

from .errors import InputError, load_yaml, require_array, require_finite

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
        if self.source not in SOURCES:
            raise InputError("source", f"expected one of {SOURCES}, got {self.source!r}")
        if not isinstance(self.input_digest, str):
            raise InputError("input_digest", f"expected a string, got {self.input_digest!r}")
        for name, v in (("omega", omega), ("gim", gim), ("zeta", zeta), ("nodes", nodes),
                        ("elements", elements), ("shapes", shapes)):
            object.__setattr__(self, name, _frozen(v))
        object.__setattr__(self, "grid", grid)
        object.__setattr__(self, "total_mass", tm)
        object.__setattr__(self, "inertia_hinge", ih)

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
        return replace(self, omega=self.omega[:n], gim=self.gim[:n], zeta=self.zeta[:n],
                       shapes=None if self.shapes is None else self.shapes[:n])

    def with_damping(self, zeta: Union[float, Sequence[float]]) -> "ModalModel":
        """The same modes with damping ζ (one value for all modes or one per mode)."""
        return replace(self, zeta=zeta)

    # -- files --------------------------------------------------------------------------------
    def save(self, path) -> Path:
        """Write the documented ``.npz`` (atomically: a temporary file then rename)."""
        from .. import __version__
        p = Path(path)
        data = dict(format_version=np.int64(FORMAT_VERSION), kind=np.str_(KIND),
                    efw_ros_version=np.str_(__version__), omega=self.omega, gim=self.gim,
                    zeta=self.zeta, total_mass=np.float64(self.total_mass),
                    inertia_hinge=np.float64(self.inertia_hinge), source=np.str_(self.source),
                    input_digest=np.str_(self.input_digest))
        for name in ("nodes", "elements", "shapes"):
            if getattr(self, name) is not None:
                data[name] = getattr(self, name)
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
                   grid=None if "grid" not in data else tuple(int(v) for v in data["grid"].ravel()))


def _load_tables(path: Path) -> ModalModel:
    """Modal tables from YAML: frequencies_hz, gim_kg_m, damping (one value or one per mode),
    optionally total_mass_kg and inertia_hinge_kg_m2. No mode shapes."""
    data = load_yaml(path, "modal_tables")
    if not isinstance(data, dict):
        raise InputError("modal_tables", f"expected a mapping in {path}")
    allowed = {"frequencies_hz", "gim_kg_m", "damping", "total_mass_kg", "inertia_hinge_kg_m2"}
    bad = set(data) - allowed
    if bad:
        raise InputError(sorted(bad)[0], f"unknown key in {path} (expected {sorted(allowed)})")
    for key in ("frequencies_hz", "gim_kg_m"):
        if key not in data:
            raise InputError(key, f"missing from {path}")
        if not isinstance(data[key], list):
            raise InputError(key, f"expected a list of numbers, got {data[key]!r}")
    f = require_array("frequencies_hz", data["frequencies_hz"], positive=True)
    gim = require_array("gim_kg_m", data["gim_kg_m"], f.shape[0])
    d = data.get("damping", 0.0)
    zeta = require_array("damping", d if isinstance(d, list) else [d] * f.shape[0], f.shape[0])
    if not np.all((zeta >= 0) & (zeta < 1)):
        raise InputError("damping", "modal damping ratios must be in [0, 1)")
    tm = require_finite("total_mass_kg", data["total_mass_kg"], positive=True) if "total_mass_kg" in data else math.nan
    ih = (require_finite("inertia_hinge_kg_m2", data["inertia_hinge_kg_m2"], positive=True)
          if "inertia_hinge_kg_m2" in data else math.nan)
    return ModalModel(omega=2.0 * math.pi * f, gim=gim, zeta=zeta, total_mass=tm, inertia_hinge=ih,
                      source="table", input_digest=hashlib.sha256(path.read_bytes()).hexdigest())


def load_modal_model(path) -> ModalModel:
    """A modal model from a file: ``.npz`` (ModalModel.save), ``.yaml``/``.yml`` (tables such as
    config/paper_modes.yaml) or a CalculiX ``.dat``/``.frd`` frequency result."""
    p = Path(path)
    if not p.is_file():
        raise InputError("modal_model", f"no such file: {p}")
    suffix = p.suffix.lower()
    if suffix == ".npz":
        return ModalModel.load(p)
    if suffix in (".yaml", ".yml"):
        return _load_tables(p)
    if suffix in (".dat", ".frd"):
        from .calculix import read_frequency_result
        return read_frequency_result(p)
    raise InputError("modal_model", f"unknown file type {suffix!r} (expected .npz, .yaml, .yml, .dat or .frd)")


def default_cache_dir() -> Path:
    """$EFW_CACHE_DIR, else ~/.cache/efw_ros."""
    env = os.environ.get("EFW_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "efw_ros"


def modal_model_for(cfg, cache_dir=None) -> ModalModel:
    """The FEM modal model of ``cfg`` (cfg.modes.count modes, cfg.modes.damping), cached as
    ``<cache_dir>/modes_<cfg.digest()>.npz``; a stale or corrupt cache file is recomputed."""
    from .fem import solve_modes
    digest = cfg.digest()
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = cache / f"modes_{digest}.npz"
    if path.is_file():
        try:
            model = ModalModel.load(path)
            if model.source == "fem" and model.input_digest == digest and model.n_modes == cfg.modes.count:
                return model
        except InputError:
            pass
    model = solve_modes(cfg)
    try:
        model.save(path)
    except OSError:
        pass  # an unwritable cache is not an error: the model is still correct
    return model


def wing_modal_model(wing_config: str = "", modes_file: str = "", n_modes: int = 10,
                     modal_damping: Sequence[float] = (0.07,), cache_dir: str = "") -> ModalModel:
    """The modal model that drives wing/points (wing_node, efw analyze, efw demo): the first
    ``n_modes`` modes of ``modes_file`` (.npz or a CalculiX result) or of the FEM solve of
    ``wing_config`` (default: the installed config/rrs_wing.yaml; cached), with damping
    ``modal_damping`` (one value or one per mode). Bad input raises InputError naming the
    parameter."""
    from .wing_config import Modes, installed_config, load_wing_config
    if wing_config and modes_file:
        raise InputError("modes_file", "give either wing_config or modes_file, not both")
    if isinstance(n_modes, bool) or not isinstance(n_modes, int) or n_modes < 1:
        raise InputError("n_modes", f"must be an integer >= 1, got {n_modes!r}")
    if modes_file:
        model = load_modal_model(modes_file)
        if model.shapes is None or model.nodes is None:
            raise InputError("modes_file", f"{modes_file} has no mode shapes and nodes; wing/points needs them "
                                           "(a frequency table cannot drive wing_node)")
        if n_modes > model.n_modes:
            raise InputError("n_modes", f"{n_modes} requested but {modes_file} holds {model.n_modes} modes")
    else:
        cfg = load_wing_config(wing_config or installed_config("rrs_wing.yaml"))
        if n_modes > cfg.modes.count:
            cfg = replace(cfg, modes=Modes(count=n_modes, damping=(cfg.modes.damping_per_mode()[0],)))
        model = modal_model_for(cfg, cache_dir or None)
        if model.shapes is None or model.nodes is None:
            raise InputError("wing_config", "the FEM model came without mode shapes")
    model = model.truncated(n_modes)
    z = [float(v) for v in modal_damping]
    if len(z) not in (1, n_modes):
        raise InputError("modal_damping", f"give one value or {n_modes} (one per mode), got {len(z)}")
    for i, v in enumerate(z):
        if not (math.isfinite(v) and 0.0 <= v < 1.0):
            raise InputError(f"modal_damping[{i}]", f"must be in [0, 1), got {v}")
    return model.with_damping(z[0] if len(z) == 1 else z)
