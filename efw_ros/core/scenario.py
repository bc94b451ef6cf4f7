"""Timed command lists (the paper's flapping-then-glide scenario, Table 3) and their YAML files.

A scenario YAML (``config/scenario_paper.yaml`` is Table 3)::

    servo: {zeta_c: 0.5, omega_c: 6.0}        # Eq. 17 (ω_c in rad/s)
    initial_angle_deg: 0                      # or initial_angle [rad]; the wing starts at rest there
    modal_damping: 0.07                       # optional ζ_r for every mode (else the model's own)
    t_end: 10.0                               # optional end of the run [s]
    commands:                                 # t [s] from the start, strictly increasing, >= 0
      - {t: 0.0, sine: {amplitude_deg: 30, frequency_hz: 1.0}}   # also offset, phase
      - {t: 4.2, hold: {angle_deg: 5}}

Angles take radians (``amplitude``, ``offset``, ``phase``, ``angle``) or degrees (the same names
with ``_deg``), never both. Every error names the offending key (``commands[1].hold.angle_deg``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

from .errors import InputError, load_yaml, require_finite
from .servo import FlapCommand, Servo, require_command, require_servo
from .timeline import Timeline

NS_PER_S = 1_000_000_000


def seconds_to_ns(field: str, t: float) -> int:
    """Integer nanoseconds of ``t`` seconds (rounded to the nearest ns)."""
    return int(round(require_finite(field, t) * NS_PER_S))


@dataclass(frozen=True)
class Scenario:
    """Servo, initial angle [rad] (at rest) and the commands ((t [s], FlapCommand), increasing t)."""

    servo: Servo
    initial_angle: float = 0.0
    commands: Tuple[Tuple[float, FlapCommand], ...] = ()
    modal_damping: Optional[float] = None
    t_end: Optional[float] = None

    def __post_init__(self):
        require_servo("servo", self.servo)
        object.__setattr__(self, "initial_angle", require_finite("initial_angle", self.initial_angle))
        cmds = []
        last = -math.inf
        for i, item in enumerate(self.commands):
            try:
                t, cmd = item
            except (TypeError, ValueError):
                raise InputError(f"commands[{i}]", f"expected (t, FlapCommand), got {item!r}") from None
            t = require_finite(f"commands[{i}].t", t, nonnegative=True)
            require_command(f"commands[{i}]", cmd)
            if not t > last:
                raise InputError(f"commands[{i}].t", f"times must increase strictly ({t} after {last})")
            last = t
            cmds.append((t, cmd))
        object.__setattr__(self, "commands", tuple(cmds))
        if self.modal_damping is not None:
            z = require_finite("modal_damping", self.modal_damping, nonnegative=True)
            if not z < 1:
                raise InputError("modal_damping", f"must be in [0, 1), got {z}")
            object.__setattr__(self, "modal_damping", z)
        if self.t_end is not None:
            te = require_finite("t_end", self.t_end, positive=True)
            if cmds and te < cmds[-1][0]:
                raise InputError("t_end", f"{te} s is before the last command at {cmds[-1][0]} s")
            object.__setattr__(self, "t_end", te)

    def timeline(self, model, *, t0_ns: int = 0, max_segments: Optional[int] = None):
        """A Timeline of ``model`` (a ModalModel; ``modal_damping`` applied if set) with every
        command queued at t0_ns + t: from rest at ``initial_angle``."""
        if self.modal_damping is not None:
            model = model.with_damping(self.modal_damping)
        tl = Timeline.from_model(model, self.servo, t0_ns=t0_ns, gamma0=self.initial_angle,
                                 max_segments=max_segments)
        for i, (t, cmd) in enumerate(self.commands):
            tl.command(t0_ns + seconds_to_ns(f"commands[{i}].t", t), cmd)
        return tl


def _angle(d: dict, key: str, where: str, default: Optional[float] = None) -> Optional[float]:
    rad, deg = key in d, f"{key}_deg" in d
    if rad and deg:
        raise InputError(f"{where}.{key}", f"give {key} [rad] or {key}_deg, not both")
    if deg:
        return math.radians(require_finite(f"{where}.{key}_deg", d[f"{key}_deg"]))
    if rad:
        return require_finite(f"{where}.{key}", d[key])
    return default


def _check_keys(d, allowed, where: str) -> dict:
    if not isinstance(d, dict):
        raise InputError(where, f"expected a mapping, got {d!r}")
    bad = sorted(set(d) - set(allowed))
    if bad:
        raise InputError(f"{where}.{bad[0]}", f"unknown key (expected {sorted(allowed)})")
    return d


def _command(item, i: int) -> Tuple[float, FlapCommand]:
    where = f"commands[{i}]"
    _check_keys(item, {"t", "sine", "hold"}, where)
    if "t" not in item:
        raise InputError(f"{where}.t", "missing")
    t = require_finite(f"{where}.t", item["t"])
    kinds = [k for k in ("sine", "hold") if k in item]
    if len(kinds) != 1:
        raise InputError(where, "needs exactly one of 'sine' or 'hold'")
    kind = kinds[0]
    body = _check_keys(item[kind], {"amplitude", "amplitude_deg", "frequency_hz", "offset", "offset_deg",
                                    "phase", "phase_deg"} if kind == "sine" else {"angle", "angle_deg"},
                       f"{where}.{kind}")
    w = f"{where}.{kind}"
    try:
        if kind == "hold":
            angle = _angle(body, "angle", w)
            if angle is None:
                raise InputError(f"{w}.angle_deg", "missing (or angle [rad])")
            return t, FlapCommand.hold(angle)
        amp = _angle(body, "amplitude", w)
        if amp is None:
            raise InputError(f"{w}.amplitude_deg", "missing (or amplitude [rad])")
        if "frequency_hz" not in body:
            raise InputError(f"{w}.frequency_hz", "missing")
        return t, FlapCommand.sine(amp, require_finite(f"{w}.frequency_hz", body["frequency_hz"]),
                                   offset=_angle(body, "offset", w, 0.0), phase=_angle(body, "phase", w, 0.0))
    except InputError as exc:
        if exc.field.startswith(where):
            raise
        key = f"{exc.field}_deg" if f"{exc.field}_deg" in body else exc.field
        raise InputError(f"{w}.{key}", str(exc).split(": ", 1)[-1]) from None


def scenario_from_dict(data) -> Scenario:
    """Validate a scenario mapping (the YAML's content)."""
    d = _check_keys(data, {"servo", "initial_angle", "initial_angle_deg", "modal_damping", "t_end", "commands"},
                    "scenario")
    if "servo" not in d:
        raise InputError("servo", "missing")
    sv = _check_keys(d["servo"], {"zeta_c", "omega_c"}, "servo")
    for k in ("zeta_c", "omega_c"):
        if k not in sv:
            raise InputError(f"servo.{k}", "missing")
    try:
        servo = Servo(sv["zeta_c"], sv["omega_c"])
    except InputError as exc:
        raise InputError(f"servo.{exc.field}", str(exc).split(": ", 1)[-1]) from None
    angle = _angle(d, "initial_angle", "scenario", 0.0)
    cmds = d.get("commands")
    if not isinstance(cmds, list) or not cmds:
        raise InputError("commands", f"expected a non-empty list, got {cmds!r}")
    commands = tuple(_command(item, i) for i, item in enumerate(cmds))
    return Scenario(servo=servo, initial_angle=angle, commands=commands,
                    modal_damping=d.get("modal_damping"), t_end=d.get("t_end"))


def load_scenario(path) -> Scenario:
    """Read and validate a scenario YAML file."""
    return scenario_from_dict(load_yaml(path, "scenario"))
