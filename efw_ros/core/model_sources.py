"""Where a modal model comes from: a file, or the FEM solve of a wing config (cached).

- ``load_modal_model(path)`` dispatches on the file type: ``.npz`` (``ModalModel.save``),
  ``.yaml``/``.yml`` tables (``modal_tables``), a CalculiX ``.dat``/``.frd`` result (``calculix_results``).
- ``modal_model_for(cfg, cache_dir)``: the FEM modes of a WingConfig (``fem``), cached as
  ``modes_<digest>.npz``.
- ``wing_modal_model(...)``: the model that drives wing/points, from the parameters wing_node,
  ``efw analyze`` and ``efw demo`` share.

It sits above ``modal_model`` and the sources, so none of them imports another (no cycle).
"""
from __future__ import annotations

import math
import os
from dataclasses import replace
from pathlib import Path
from typing import Sequence

from . import calculix_results, fem
from .errors import InputError
from .modal_model import ModalModel
from .modal_tables import load_modal_tables
from .resources import installed_config
from .wing_config import Modes, load_wing_config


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
        return load_modal_tables(p)
    if suffix in (".dat", ".frd"):
        return calculix_results.read_frequency_result(p)
    raise InputError("modal_model", f"unknown file type {suffix!r} (expected .npz, .yaml, .yml, .dat or .frd)")


def default_cache_dir() -> Path:
    """$EFW_CACHE_DIR, else ~/.cache/efw_ros."""
    env = os.environ.get("EFW_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "efw_ros"


def modal_model_for(cfg, cache_dir=None) -> ModalModel:
    """The FEM modal model of ``cfg`` (cfg.modes.count modes, cfg.modes.damping), cached as
    ``<cache_dir>/modes_<cfg.digest()>.npz``; a stale or corrupt cache file is recomputed."""
    digest = cfg.digest()
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = cache / f"modes_{digest}.npz"
    if path.is_file():
        try:
            model = ModalModel.load(path)
            if (model.source == "fem" and model.input_digest == digest and model.n_modes == cfg.modes.count
                    and model.participation_z is not None):   # older cache files lack the hinge constants
                return model
        except InputError:
            pass
    model = fem.solve_modes(cfg)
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
