"""Modal tables: a ModalModel from a YAML of frequencies and generalised inertial moments, such
as the paper's Table 1 and Table 2 (``config/paper_modes.yaml``)::

    frequencies_hz: [2.56, 6.81, ...]      # f_r [Hz], > 0
    gim_kg_m: [0.1837, -0.0334, ...]        # Γ_r (Eq. 16) [kg·m], one per mode
    damping: 0.07                           # ζ_r: one value or one per mode (default 0)
    total_mass_kg: 0.4235                   # optional
    inertia_hinge_kg_m2: 0.0353             # optional: ∫y² dm about the root axis

Tables carry no mode shapes: they drive the closed form (``efw response``), not wing/points.
"""
from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np

from .errors import InputError, load_yaml, require_array, require_finite
from .modal_model import ModalModel


def load_modal_tables(path) -> ModalModel:
    """A ModalModel (source "table", no mode shapes) from a tables YAML (module docstring)."""
    path = Path(path)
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
