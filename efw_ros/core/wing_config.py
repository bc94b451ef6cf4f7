"""The wing description: a rectangular plate with a leading-edge rod, its mesh, support and modes.

Frame of the wing model (the FE frame, right-handed): x from the leading edge aft [0, chord],
y along the span from the root hinge out [0, span], z = x × y, so that z is *up* for the paper's
right wing at γ = 0 (the paper's body axis z^R points down: z^R = -z). The out-of-plane
displacement w is along +z. With this sign the paper's Eq. 15 holds as printed:
η_r'' + 2ζ_rω_rη_r' + ω_r²η_r = Γ_r γ̈, Γ_r = Σ φ_r y dm (Eq. 16).

A wing YAML (``config/rrs_wing.yaml`` is the paper's Reinforced Rectangular Structure)::

    plate:    {chord: 0.300, span: 0.500, thickness: 0.001}          # m
    material: {youngs_modulus: 70.0e9, shear_modulus: 26.0e9, density: 2710.0}   # Pa, Pa, kg/m³
    rod:      {radius: 0.002, wall_thickness: null}   # null: solid; a number: a tube of that wall
    mesh:     {span_elements: 25, chord_elements: 15}
    support:                                          # on the root edge y = 0, x in metres aft
      clamped: [0.0, 0.0]      # all DOF fixed for root nodes with x in [a, b] (rod root included)
      pinned:  [0.0, 0.020]    # w = 0, rotations free, for root nodes with x in [a, b]
    modes:    {count: 10, damping: 0.07}              # ζ_r: one value or one per mode

Every field is validated on load; errors name the field (``InputError``).
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field
from typing import Optional, Tuple

from .errors import InputError, load_yaml, require_finite


@dataclass(frozen=True)
class Plate:
    chord: float = 0.300
    span: float = 0.500
    thickness: float = 0.001


@dataclass(frozen=True)
class Material:
    youngs_modulus: float = 70.0e9
    shear_modulus: float = 26.0e9
    density: float = 2710.0

    @property
    def poisson_ratio(self) -> float:
        """ν = E/2G − 1 (isotropic)."""
        return self.youngs_modulus / (2.0 * self.shear_modulus) - 1.0


@dataclass(frozen=True)
class Rod:
    radius: float = 0.002
    wall_thickness: Optional[float] = None  # None: solid

    @property
    def _inner_radius(self) -> float:
        return 0.0 if self.wall_thickness is None else self.radius - self.wall_thickness

    @property
    def area(self) -> float:
        """Cross-section area of the circular (tube) section [m²]."""
        return math.pi * (self.radius ** 2 - self._inner_radius ** 2)

    @property
    def second_moment(self) -> float:
        """I of the circular (tube) section about a diameter [m⁴]."""
        return math.pi / 4.0 * (self.radius ** 4 - self._inner_radius ** 4)

    @property
    def polar_moment(self) -> float:
        """J = 2I for a circular (tube) section [m⁴]."""
        return 2.0 * self.second_moment


@dataclass(frozen=True)
class Mesh:
    span_elements: int = 25
    chord_elements: int = 15


@dataclass(frozen=True)
class Support:
    clamped: Tuple[float, float] = (0.0, 0.0)
    pinned: Tuple[float, float] = (0.0, 0.020)


@dataclass(frozen=True)
class Modes:
    count: int = 10
    damping: Tuple[float, ...] = (0.07,)

    def damping_per_mode(self, n: Optional[int] = None) -> Tuple[float, ...]:
        n = self.count if n is None else n
        if len(self.damping) == 1:
            return tuple(self.damping) * n
        return tuple(self.damping[:n])


@dataclass(frozen=True)
class WingConfig:
    plate: Plate = field(default_factory=Plate)
    material: Material = field(default_factory=Material)
    rod: Optional[Rod] = field(default_factory=Rod)
    mesh: Mesh = field(default_factory=Mesh)
    support: Support = field(default_factory=Support)
    modes: Modes = field(default_factory=Modes)

    def __post_init__(self):
        validate(self)

    def to_dict(self) -> dict:
        return asdict(self)

    def digest(self) -> str:
        """SHA-256 of the canonical JSON of every field: the cache key of a modal solve."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()


def _interval(name: str, value, chord: float) -> Tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise InputError(name, f"expected [x_min, x_max] in metres, got {value!r}")
    a = require_finite(f"{name}[0]", value[0])
    b = require_finite(f"{name}[1]", value[1])
    if a > b:
        raise InputError(name, f"x_min {a} > x_max {b}")
    tol = 1e-12
    if a < -tol or b > chord + tol:
        raise InputError(name, f"interval [{a}, {b}] lies outside the root edge [0, {chord}]")
    return (a, b)


def validate(cfg: WingConfig) -> None:
    """Raise InputError naming the first bad field."""
    for name in ("chord", "span", "thickness"):
        require_finite(f"plate.{name}", getattr(cfg.plate, name), positive=True)
    for name in ("youngs_modulus", "shear_modulus", "density"):
        require_finite(f"material.{name}", getattr(cfg.material, name), positive=True)
    nu = cfg.material.poisson_ratio
    if not -1.0 < nu < 0.5:
        raise InputError("material.shear_modulus", f"gives Poisson ratio E/2G-1 = {nu:.4f}, outside (-1, 0.5)")
    if cfg.rod is not None:
        require_finite("rod.radius", cfg.rod.radius, positive=True)
        if cfg.rod.wall_thickness is not None:
            wt = require_finite("rod.wall_thickness", cfg.rod.wall_thickness, positive=True)
            if wt > cfg.rod.radius:
                raise InputError("rod.wall_thickness", f"{wt} exceeds rod.radius {cfg.rod.radius}")
    for name in ("span_elements", "chord_elements"):
        v = getattr(cfg.mesh, name)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise InputError(f"mesh.{name}", f"must be an integer >= 1, got {v!r}")
    _interval("support.clamped", cfg.support.clamped, cfg.plate.chord)
    _interval("support.pinned", cfg.support.pinned, cfg.plate.chord)
    c = cfg.modes.count
    if isinstance(c, bool) or not isinstance(c, int) or c < 1:
        raise InputError("modes.count", f"must be an integer >= 1, got {c!r}")
    d = cfg.modes.damping
    if len(d) not in (1, c):
        raise InputError("modes.damping", f"give one value or {c} (one per mode), got {len(d)}")
    for i, z in enumerate(d):
        zz = require_finite(f"modes.damping[{i}]", z, nonnegative=True)
        if zz >= 1.0:
            raise InputError(f"modes.damping[{i}]", f"modal damping must be in [0, 1), got {zz}")


_SECTIONS = {"plate": Plate, "material": Material, "rod": Rod, "mesh": Mesh, "support": Support, "modes": Modes}


def from_dict(data: dict) -> WingConfig:
    """Build a validated WingConfig from a parsed YAML mapping (unknown keys are errors)."""
    if not isinstance(data, dict):
        raise InputError("wing", f"expected a mapping at the top level, got {type(data).__name__}")
    unknown = set(data) - set(_SECTIONS)
    if unknown:
        raise InputError(sorted(unknown)[0], f"unknown section (expected one of {sorted(_SECTIONS)})")
    parts = {}
    for name, cls in _SECTIONS.items():
        section = data.get(name, {})
        if name == "rod" and section is None:
            parts["rod"] = None
            continue
        if section is None:
            section = {}
        if not isinstance(section, dict):
            raise InputError(name, f"expected a mapping, got {section!r}")
        allowed = set(cls.__dataclass_fields__)
        bad = set(section) - allowed
        if bad:
            raise InputError(f"{name}.{sorted(bad)[0]}", f"unknown key (expected one of {sorted(allowed)})")
        kwargs = dict(section)
        if name == "support":
            for k in ("clamped", "pinned"):
                if k in kwargs:
                    v = kwargs[k]
                    kwargs[k] = tuple(v) if isinstance(v, (list, tuple)) else v
        if name == "modes" and "damping" in kwargs:
            dmp = kwargs["damping"]
            kwargs["damping"] = tuple(dmp) if isinstance(dmp, (list, tuple)) else (dmp,)
        for k, v in list(kwargs.items()):
            if name in ("plate", "material") or (name == "rod" and v is not None):
                kwargs[k] = require_finite(f"{name}.{k}", v)
        parts[name] = cls(**kwargs)
    return WingConfig(**parts)


def load_wing_config(path) -> WingConfig:
    """Read and validate a wing YAML file."""
    return from_dict(load_yaml(path, "wing_config"))
