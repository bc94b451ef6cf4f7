"""What the nodes report on ``/diagnostics`` (docs/nodes.md "Diagnostics"), as plain values: the
counts over each one-second period and in total (``WingHealth``, ``ServoHealth``) and the pure
rules that turn them into a level and a message (``wing_level``, ``servo_level``). The nodes
only feed the counts and publish the ``Report`` (``efw_ros.ros.messages.diagnostic_array``).

Levels are DiagnosticStatus's: OK 0, WARN 1, ERROR 2.

The linear model's validity, over the last period (thresholds ``ValidityLimits``):
- γ̇²/ω₁²: the modal equation (Eq. 15) drops the centrifugal term −γ̇² w of the bending
  acceleration (docs/dynamics.md §12.2). Projected on mode r it is −γ̇² η_r, a stiffness
  ω_r² − γ̇² instead of ω_r², so the relative error of the quasi-static response is γ̇²/ω_r²,
  largest for mode 1. WARN at 5 %: the paper's scenario (30°, 1 Hz) peaks at 3.8 % and passes;
  a flapping 15 % faster in γ̇ warns.
- |w|/span: the model is linear in the deflection. What it leaves out grows as (w/L)²: the tip's
  in-plane foreshortening ½∫w'² dy ≈ (2/3)(w/L)² L for a bending-like shape, and the
  quadratic hinge-moment terms γ̈∫w² dm + 2γ̇∫wẇ dm (0.7 % of the peak M_h at the paper
  scenario's 12.5 %). WARN at 25 % of the span: there the foreshortening is ≈ 4 % of the span and
  the quadratic moment terms ≈ 3 %, the same few percent as the centrifugal limit; the paper's
  scenario (12.5 %) passes.
Operation:
- wing: WARN while no segment (input joint_states: no sample) has arrived (nothing is
  published), when a segment was missed (re-synchronised) or lost before the node took it
  (counted from the publication sequence numbers, ``ros.intake``), joint_states samples were
  rejected or the modes restarted at rest (a gap in the samples, a clock jump back) in the
  period, or when more than 10 % of the period's samples were published at least one period
  after they were due (their stamp plus ``due_after_ns``: wing_node's ``publish_delay_ms``, or
  the sample interval with joint states) (the node does not keep its rate: the grid catches up);
  ERROR when samples could not be published at all (older than the kept history).
- servo: WARN when a command was rejected in the period; ERROR when commands were lost
  (command-queue overflow or transport, counted from the publication sequence numbers by the
  command intake, ``ros.intake``) or samples could not be published.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import List, Tuple

OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}


@dataclass(frozen=True)
class ValidityLimits:
    """WARN thresholds of the wing's diagnostics (module docstring)."""

    centrifugal: float = 0.05      # peak γ̇²/ω₁²
    deflection: float = 0.25       # peak |w| / span
    late_fraction: float = 0.10    # samples published ≥ one period after their stamp


LIMITS = ValidityLimits()


@dataclass(frozen=True)
class Report:
    """One DiagnosticStatus: level, message and key values (strings)."""

    level: int
    message: str
    values: Tuple[Tuple[str, str], ...]


def _worst(problems: List[Tuple[int, str]]) -> Tuple[int, str]:
    if not problems:
        return OK, "OK"
    level = max(lv for lv, _ in problems)
    return level, "; ".join(m for lv, m in sorted(problems, key=lambda p: -p[0]))


def wing_level(*, started: bool, samples: int, late: int, unpublished: int, resynchronised: int,
               centrifugal: float, deflection: float, limits: ValidityLimits = LIMITS, rejected: int = 0,
               restarts: int = 0, waiting: str = "the servo's segments", lost: int = 0) -> Tuple[int, str]:
    """(level, message) of a wing over one period: ``samples`` published, ``late`` of them at
    least a period after they were due, ``unpublished`` not published, ``resynchronised`` segments
    missed, ``lost`` segments lost before the node took them, ``rejected`` joint-state samples
    rejected, ``restarts`` of the modes at rest (a gap in the joint states, a clock jump back);
    ``centrifugal`` = peak γ̇²/ω₁², ``deflection`` = peak |w|/span; ``waiting`` names the input in
    the not-started message."""
    if not started:
        return WARN, f"waiting for {waiting}: nothing published"
    problems = []
    if rejected:
        problems.append((WARN, f"{rejected} joint_states sample(s) rejected"))
    if restarts:
        problems.append((WARN, f"modes restarted at rest {restarts} time(s) (a gap in the samples or a clock jump "
                               "back)"))
    if unpublished:
        problems.append((ERROR, f"{unpublished} sample(s) not published (older than the kept history)"))
    if centrifugal > limits.centrifugal:
        problems.append((WARN, f"gamma_dot^2/omega_1^2 = {centrifugal:.3g} > {limits.centrifugal:g}: the neglected "
                               "centrifugal stiffness change is no longer small"))
    if deflection > limits.deflection:
        problems.append((WARN, f"|w|/span = {deflection:.3g} > {limits.deflection:g}: beyond small deflections"))
    if samples and late > limits.late_fraction * samples:
        problems.append((WARN, f"{late} of {samples} samples published a period or more late"))
    if resynchronised:
        problems.append((WARN, f"{resynchronised} segment(s) missed (re-synchronised)"))
    if lost:
        problems.append((WARN, f"{lost} segment(s) lost before the node took them"))
    return _worst(problems)


def servo_level(*, rejected: int, overflows: int, unpublished: int) -> Tuple[int, str]:
    """(level, message) of a servo over one period."""
    problems = []
    if overflows:
        problems.append((ERROR, f"{overflows} command(s) lost (command-queue overflow)"))
    if unpublished:
        problems.append((ERROR, f"{unpublished} sample(s) not published (older than the kept history)"))
    if rejected:
        problems.append((WARN, f"{rejected} command(s) rejected"))
    return _worst(problems)


def command_text(command) -> str:
    """A FlapCommand in words, SI units: 'hold 0.1 rad' or 'sine 0.3 rad at 2 Hz, offset 0 rad,
    phase 0 rad'."""
    if command.coefficients:
        return f"polynomial of degree {command.degree} from {command.offset:.6g} rad"
    if command.is_constant:
        return f"hold {command.constant_value:.6g} rad"
    return (f"sine {command.amplitude:.6g} rad at {command.frequency_hz:.6g} Hz, offset {command.offset:.6g} rad, "
            f"phase {command.phase:.6g} rad")


def _ms(ns: float) -> str:
    return f"{ns * 1e-6:.3f}"


class WingHealth:
    """wing_node's counts: ``sample`` per published sample (its lag from the stamp), ``unpublished``
    per sample that could not be, ``segment`` per chained segment, ``lost(n)`` per batch of
    segments lost before the node took them, ``new_servo`` per servo restart followed,
    ``rejected_segment`` per segment not chained; ``report()`` closes the period.
    A sample is late when published at least a period after it was due, ``due_after_ns`` after its
    stamp. ``input`` 'joint_states': ``sample_taken`` per accepted measured sample,
    ``rejected_sample`` per rejected one, ``restarted`` per restart of the modes at rest, all
    reported."""

    def __init__(self, period_ns: int, omega_1: float, span: float, limits: ValidityLimits = LIMITS,
                 due_after_ns: int = 0, input: str = "segments"):
        self.period_ns = int(period_ns)
        self.due_after_ns = int(due_after_ns)
        self.joint_states = input == "joint_states"
        self.total_taken = self.total_rejected = self.total_restarts = 0
        self.omega_1_sq = float(omega_1) ** 2
        self.span = float(span)
        self.limits = limits
        self.started = False
        self.total_segments = self.total_resynchronised = self.total_samples = self.total_unpublished = 0
        self.total_new_servos = self.total_rejected_segments = 0
        self.total_lost = 0
        self._reset()

    def _reset(self):
        self.samples = self.late = self.unpublished_samples = self.resynchronised = self.lost_segments = 0
        self.rejected = self.restarts = 0
        self.lag_sum_ns = self.max_lag_ns = 0
        self.peak_gamma_dot_sq = self.peak_abs_w = 0.0

    def sample(self, lag_ns: int, gamma_dot: float, peak_abs_w: float) -> None:
        self.samples += 1
        self.lag_sum_ns += lag_ns
        if lag_ns > self.max_lag_ns:
            self.max_lag_ns = lag_ns
        if lag_ns >= self.period_ns + self.due_after_ns:
            self.late += 1
        g2 = gamma_dot * gamma_dot
        if g2 > self.peak_gamma_dot_sq:
            self.peak_gamma_dot_sq = g2
        if peak_abs_w > self.peak_abs_w:
            self.peak_abs_w = peak_abs_w

    def unpublished(self) -> None:
        self.unpublished_samples += 1

    def lost(self, n: int = 1) -> None:
        self.lost_segments += n
        self.total_lost += n

    def sample_taken(self) -> None:
        self.started = True
        self.total_taken += 1

    def rejected_sample(self) -> None:
        self.rejected += 1
        self.total_rejected += 1

    def restarted(self) -> None:
        self.restarts += 1
        self.total_restarts += 1

    def segment(self, resynchronised: bool) -> None:
        self.started = True
        self.total_segments += 1
        if resynchronised:
            self.resynchronised += 1
            self.total_resynchronised += 1

    def new_servo(self) -> None:
        """A segment from a new servo (restarted): the timeline restarted from it."""
        self.total_new_servos += 1

    def rejected_segment(self) -> None:
        """A segment that could not be chained (malformed, or no finite response)."""
        self.total_rejected_segments += 1

    def report(self) -> Report:
        centrifugal = self.peak_gamma_dot_sq / self.omega_1_sq
        deflection = self.peak_abs_w / self.span
        level, message = wing_level(started=self.started, samples=self.samples, late=self.late,
                                    unpublished=self.unpublished_samples, resynchronised=self.resynchronised,
                                    centrifugal=centrifugal, deflection=deflection, limits=self.limits,
                                    rejected=self.rejected, restarts=self.restarts,
                                    waiting="joint_states samples" if self.joint_states else "the servo's segments",
                                    lost=self.lost_segments)
        self.total_samples += self.samples
        self.total_unpublished += self.unpublished_samples
        mean = self.lag_sum_ns / self.samples if self.samples else 0.0
        lim = self.limits
        if self.joint_states:
            inputs = (("joint_states samples taken", str(self.total_taken)),
                      ("joint_states samples rejected", str(self.total_rejected)),
                      ("joint_states samples rejected (last period)", str(self.rejected)),
                      ("modes restarted at rest", str(self.total_restarts)))
        else:
            inputs = (("segments chained", str(self.total_segments)),
                      ("segments re-synchronised", str(self.total_resynchronised)),
                      ("servo restarts followed", str(self.total_new_servos)),
                      ("segments rejected", str(self.total_rejected_segments)),
                      ("segments lost", str(self.total_lost)))
        values = (
            *inputs,
            ("samples published (last period)", str(self.samples)),
            ("samples late (last period)", str(self.late)),
            ("samples not published (last period)", str(self.unpublished_samples)),
            ("samples published", str(self.total_samples)),
            ("samples not published", str(self.total_unpublished)),
            ("publication lag max [ms]", _ms(self.max_lag_ns)),
            ("publication lag mean [ms]", _ms(mean)),
            ("peak gamma_dot^2/omega_1^2", f"{centrifugal:.4g}"),
            ("peak |w|/span", f"{deflection:.4g}"),
            ("peak |w| [m]", f"{self.peak_abs_w:.4g}"),
            ("warn above gamma_dot^2/omega_1^2", f"{lim.centrifugal:g}"),
            ("warn above |w|/span", f"{lim.deflection:g}"),
            ("warn above late fraction", f"{lim.late_fraction:g}"),
        )
        self._reset()
        return Report(level, message, values)


class ServoHealth:
    """servo_node's counts: commands ``accepted``/``rejected``, ``segments`` published, samples
    ``unpublished``, the current command (a FlapCommand, put in words by ``command_text`` when
    reported: formatting every one of 1000 commands a second would cost more than the report; or
    a text), and ``overflows``, the commands lost before
    the node took them (the command queue overflowed, or the transport dropped them), counted by
    the command intake (``ros.intake.Intake``) from the publication sequence numbers."""

    def __init__(self):
        self.accepted = self.rejected_total = self.segments = self.overflows_total = self.unpublished_total = 0
        self.command = ""
        self._reset()

    def _reset(self):
        self.rejected = self.overflows = self.unpublished_samples = 0

    def accept(self, command) -> None:
        self.accepted += 1
        self.command = command

    def reject(self) -> None:
        self.rejected += 1
        self.rejected_total += 1

    def overflow(self, n: int = 1) -> None:
        self.overflows += n
        self.overflows_total += n

    def unpublished(self) -> None:
        self.unpublished_samples += 1
        self.unpublished_total += 1

    def report(self) -> Report:
        level, message = servo_level(rejected=self.rejected, overflows=self.overflows,
                                     unpublished=self.unpublished_samples)
        values = (
            ("commands accepted", str(self.accepted)),
            ("commands rejected", str(self.rejected_total)),
            ("commands rejected (last period)", str(self.rejected)),
            ("segments published", str(self.segments)),
            ("current command", self.command if isinstance(self.command, str) else command_text(self.command)),
            ("command-queue overflows", str(self.overflows_total)),
            ("samples not published", str(self.unpublished_total)),
        )
        self._reset()
        return Report(level, message, values)
