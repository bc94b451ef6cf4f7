"""Timed command lists (the paper's flapping-then-glide scenario, Table 3) and their YAML files.

A scenario YAML (``config/scenario_paper.yaml`` is Table 3)::

    servo: {zeta_c: 0.5, omega_c: 6.0}        # Eq. 17 (ω_c in rad/s)
    initial_angle_deg: 0                      # or initial_angle [rad]; the wing starts at rest there
    modal_damping: 0.07                       # optional ζ_r for every mode (else the model's own)
    t_end: 10.0                               # optional end of the run [s]
    commands:                                 # t [s] from the start, strictly increasing, >= 0
      - {t: 0.0, sine: {amplitude_deg: 30, frequency_hz: 1.0}}   # also offset, phase
      - {t: 4.2, hold: {angle_deg: 5}}
      - t: 6.0                                # a trajectory (servo_node's joint_trajectory rules)
        trajectory:
          time_from_start: [0.25, 0.75, 1.0]  # s from t, strictly increasing
          positions_deg: [20, -20, 0]         # or positions [rad]
          velocities_deg: [0, 0, 0]           # optional (cubic pieces), or velocities [rad/s]
          accelerations_deg: [0, 0, 0]        # optional, with velocities (quintic pieces)

A trajectory is linear between its points with positions only, cubic with velocities, quintic
with accelerations too, its first piece from the input's state at t, holding after its last
point (``efw_ros.core.trajectory``); a later command replaces its rest from the command's t.

Angles take radians (``amplitude``, ``offset``, ``phase``, ``angle``) or degrees (the same names
with ``_deg``), never both. Every error names the offending key (``commands[1].hold.angle_deg``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from .errors import NS_PER_S, InputError, load_yaml, require_finite, seconds_to_ns
from .servo import FlapCommand, Servo, require_command, require_servo
from .timeline import Timeline
from .trajectory import Trajectory

__all__ = ["NS_PER_S", "Scenario", "load_scenario", "scenario_from_dict", "seconds_to_ns"]


@dataclass(frozen=True)
class Scenario:
    """Servo, initial angle [rad] (at rest) and the commands ((t [s], FlapCommand or Trajectory),
    increasing t). Each command replaces what an earlier trajectory had scheduled from its t on
    (as servo_node does); a trajectory starts from the input's state at its t."""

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
            if not isinstance(cmd, Trajectory):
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

    def _apply(self, tl, t0_ns: int):
        for i, (t, cmd) in enumerate(self.commands):
            t_ns = t0_ns + seconds_to_ns(f"commands[{i}].t", t)
            if isinstance(cmd, Trajectory):
                cmd.schedule(tl, t_ns)
            else:
                tl.replace(t_ns, cmd)
        return tl

    def timeline(self, model, *, t0_ns: int = 0, max_segments: Optional[int] = None):
        """A Timeline of ``model`` (a ModalModel; ``modal_damping`` applied if set) with every
        command at t0_ns + t (a trajectory: its pieces, ``Trajectory.schedule``; any command
        replacing what was scheduled from its time): from rest at ``initial_angle``."""
        if self.modal_damping is not None:
            model = model.with_damping(self.modal_damping)
        tl = Timeline.from_model(model, self.servo, t0_ns=t0_ns, gamma0=self.initial_angle,
                                 max_segments=max_segments)
        return self._apply(tl, t0_ns)

    def pieces(self) -> Tuple[Tuple[int, FlapCommand], ...]:
        """Every segment's (start [ns from t = 0], FlapCommand) the scenario makes, trajectories
        expanded into their pieces (what ``timeline`` chains); the initial hold first unless a
        command at t = 0 replaced it."""
        e = np.zeros(0)
        tl = self._apply(Timeline(self.servo, e, e, e, gamma0=self.initial_angle), 0)
        return tuple((s.t0_ns, s.command) for s in tl.segments)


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


def _angles(d: dict, key: str, where: str) -> Optional[list]:
    """A list of angles (or of their rates) from ``key`` [rad...] or ``key_deg`` [deg...], or None."""
    rad, deg = key in d, f"{key}_deg" in d
    if rad and deg:
        raise InputError(f"{where}.{key}", f"give {key} or {key}_deg, not both")
    if not (rad or deg):
        return None
    name = key if rad else f"{key}_deg"
    values = d[name]
    if not isinstance(values, list):
        raise InputError(f"{where}.{name}", f"expected a list of numbers, got {values!r}")
    v = [require_finite(f"{where}.{name}[{k}]", x) for k, x in enumerate(values)]
    return [math.radians(x) for x in v] if deg else v


TRAJECTORY_KEYS = {"time_from_start", "positions", "positions_deg", "velocities", "velocities_deg",
                   "accelerations", "accelerations_deg"}


def _trajectory(body, where: str) -> Trajectory:
    _check_keys(body, TRAJECTORY_KEYS, where)
    if "time_from_start" not in body:
        raise InputError(f"{where}.time_from_start", "missing")
    times = body["time_from_start"]
    if not isinstance(times, list):
        raise InputError(f"{where}.time_from_start", f"expected a list of seconds, got {times!r}")
    pos = _angles(body, "positions", where)
    if pos is None:
        raise InputError(f"{where}.positions_deg", "missing (or positions [rad])")
    vel, acc = _angles(body, "velocities", where), _angles(body, "accelerations", where)
    try:
        return Trajectory(tuple(times), tuple(pos), None if vel is None else tuple(vel),
                          None if acc is None else tuple(acc))
    except InputError as exc:
        raise InputError(f"{where}.{exc.field}", str(exc).split(": ", 1)[-1]) from None


def _command(item, i: int) -> Tuple[float, FlapCommand]:
    where = f"commands[{i}]"
    _check_keys(item, {"t", "sine", "hold", "trajectory"}, where)
    if "t" not in item:
        raise InputError(f"{where}.t", "missing")
    t = require_finite(f"{where}.t", item["t"])
    kinds = [k for k in ("sine", "hold", "trajectory") if k in item]
    if len(kinds) != 1:
        raise InputError(where, "needs exactly one of 'sine', 'hold' or 'trajectory'")
    kind = kinds[0]
    if kind == "trajectory":
        return t, _trajectory(item[kind], f"{where}.trajectory")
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
