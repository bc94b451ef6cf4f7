"""Segment chaining: a history of commands, each starting from the exact state the previous one
reached (the paper's Eq. 56–57 continuity, for any number of commands).

Time is integer nanoseconds; within a segment τ = (t_ns − t0_ns)·1e-9 s, the difference taken in
integer arithmetic first. A segment lasts until the next one starts; the last one lasts forever.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass
from typing import List, Optional

import numpy as np

from .errors import InputError, require_finite, require_ns
from .response import ROW_GAMMA, ROW_GAMMA_DDOT, ROW_GAMMA_DOT, SegmentResponse, WingModes
from .servo import FlapCommand, Servo, modulated_sine, require_command, require_servo

NS = 1e-9


@dataclass(frozen=True)
class State:
    """Servo and modal state at ``t_ns``. Scalars (and eta/eta_dot of shape (n_modes,)) for a
    scalar time; arrays of shape (n_t,) (eta/eta_dot (n_modes, n_t)) for an array of times."""

    t_ns: object
    gamma: object
    gamma_dot: object
    gamma_ddot: object
    eta: np.ndarray
    eta_dot: np.ndarray


@dataclass(frozen=True, eq=False)
class Segment:
    """One command from ``t0_ns`` on, with the state (γ0, γ̇0, η0, η̇0) it started from."""

    t0_ns: int
    command: FlapCommand
    servo: Optional[Servo]
    gamma0: float
    gamma_dot0: float
    eta0: np.ndarray
    eta_dot0: np.ndarray
    response: SegmentResponse


class Timeline:
    """Exact servo + modal response under a sequence of commands.

    ``Timeline(servo, omega, zeta, gim)`` starts at ``t0_ns`` from (γ0, γ̇0, η0, η̇0) (default: rest)
    under ``initial_command`` (default: hold γ0). ``max_segments`` bounds the kept history of the
    segments started by the owner's present (``_trim``: segments scheduled after it, a
    trajectory's later pieces, are kept besides; oldest
    dropped). The modes are validated once (``response.WingModes``); every segment is built by
    ``WingModes.segment``, which validates the command, the servo and the initial state.
    """

    def __init__(self, servo: Servo, omega, zeta, gim, *, t0_ns: int = 0, gamma0: float = 0.0,
                 gamma_dot0: float = 0.0, eta0=None, eta_dot0=None, initial_command: Optional[FlapCommand] = None,
                 max_segments: Optional[int] = None):
        self.modes = WingModes(omega, zeta, gim)
        self.omega, self.zeta, self.gim = self.modes.omega, self.modes.zeta, self.modes.gim
        n = self.n_modes = self.modes.n_modes
        servo = require_servo("servo", servo)
        if max_segments is not None:
            if isinstance(max_segments, bool) or not isinstance(max_segments, (int, np.integer)) or max_segments < 1:
                raise InputError("max_segments", f"must be an integer >= 1, got {max_segments!r}")
            max_segments = int(max_segments)
        self.max_segments = max_segments
        gamma0 = require_finite("gamma0", gamma0)
        cmd = FlapCommand.hold(gamma0) if initial_command is None else require_command("initial_command", initial_command)
        self._segments: List[Segment] = []
        self._starts: List[int] = []
        self._dropped = False
        self._n = n
        self._push(require_ns("t0_ns", t0_ns), cmd, servo, gamma0, gamma_dot0, eta0, eta_dot0)

    @classmethod
    def from_model(cls, model, servo: Optional[Servo], **kwargs) -> "Timeline":
        """A timeline for a ``ModalModel`` (its omega, zeta, gim)."""
        return cls(servo, model.omega, model.zeta, model.gim, **kwargs)

    # -- segments ----------------------------------------------------------------------------
    def _make(self, t0_ns, cmd, servo, gamma0, gamma_dot0, eta0, eta_dot0) -> Segment:
        resp = self.modes.segment(servo, cmd, gamma0, gamma_dot0, eta0, eta_dot0)
        return Segment(t0_ns, cmd, resp.servo, resp.gamma0, resp.gamma_dot0, resp.eta0, resp.eta_dot0, resp)

    def _push(self, t0_ns, cmd, servo, gamma0, gamma_dot0, eta0, eta_dot0, now_ns=None) -> Segment:
        seg = self._make(t0_ns, cmd, servo, gamma0, gamma_dot0, eta0, eta_dot0)
        self._segments.append(seg)
        self._starts.append(t0_ns)
        self._trim(t0_ns if now_ns is None else now_ns)
        return seg

    def _trim(self, now_ns: int) -> None:
        """Drop the oldest segments so that at most ``max_segments`` of those started by
        ``now_ns`` (the owner's present) remain; the ones scheduled after it are never dropped
        (their number is the owner's to bound: servo_node's ``MAX_SCHEDULED``)."""
        if self.max_segments is None:
            return
        drop = bisect.bisect_right(self._starts, now_ns) - self.max_segments
        if drop > 0:
            del self._segments[:drop]
            del self._starts[:drop]
            self._dropped = True

    @property
    def segments(self) -> List[Segment]:
        """The kept segments, oldest first (a copy of the list)."""
        return list(self._segments)

    @property
    def last(self) -> Segment:
        return self._segments[-1]

    @property
    def start_ns(self) -> int:
        """Start of the kept history (the oldest kept segment's t0)."""
        return self._starts[0]

    def command(self, t_ns: int, cmd: FlapCommand, servo: Optional[Servo] = None, *,
                gamma0: Optional[float] = None, gamma_dot0: Optional[float] = None,
                now_ns: Optional[int] = None, at: Optional[State] = None) -> Segment:
        """Start ``cmd`` at ``t_ns`` from the exact state there (``servo``: a new servo from then on,
        default the current one). ``gamma0``/``gamma_dot0`` re-synchronise the servo state (γ, γ̇)
        at ``t_ns`` with given values (e.g. a servo's published ones, after a missed segment); η, η̇
        carry over exactly either way. A time equal to the last start replaces that segment's
        command (from its initial state); an earlier time raises InputError and leaves the
        timeline unchanged (as does any bad argument: ``WingModes.segment`` validates them
        before anything changes). ``now_ns`` (default ``t_ns``): the owner's present, for the
        history bound (``_trim``; a segment scheduled ahead is not counted). ``at``: ``state(t_ns)``
        when the caller has already evaluated it (``SegmentFollower.follow``): not evaluated again."""
        t_ns = require_ns("t_ns", t_ns)
        last = self._segments[-1]
        if servo is None:
            servo = last.servo
        if t_ns < last.t0_ns:
            raise InputError("t_ns", f"{t_ns} is before the last command at {last.t0_ns} ns")
        if t_ns == last.t0_ns:
            g, gd, eta, eta_dot = last.gamma0, last.gamma_dot0, last.eta0, last.eta_dot0
        elif at is not None and at.t_ns == t_ns:
            g, gd, eta, eta_dot = at.gamma, at.gamma_dot, at.eta.copy(), at.eta_dot.copy()
        else:
            g, gd, eta, eta_dot = last.response.state_at((t_ns - last.t0_ns) * NS)
        if gamma0 is not None:
            g = gamma0
        if gamma_dot0 is not None:
            gd = gamma_dot0
        if t_ns == last.t0_ns:
            seg = self._make(t_ns, cmd, servo, g, gd, eta, eta_dot)
            self._segments[-1] = seg
            return seg
        return self._push(t_ns, cmd, servo, g, gd, eta, eta_dot, None if now_ns is None else require_ns("now_ns", now_ns))

    # -- commands that replace what is scheduled (servo_node) ---------------------------------
    def scheduled_after(self, t_ns: int) -> int:
        """How many segments start after ``t_ns`` (scheduled ahead: a trajectory's later pieces)."""
        return len(self._starts) - bisect.bisect_right(self._starts, require_ns("t_ns", t_ns))

    def schedule(self, t_ns: int, pieces, servo: Optional[Servo] = None, *, now_ns: Optional[int] = None) -> List[Segment]:
        """Start the pieces [(offset_ns, FlapCommand), ...] (offsets integer ns from ``t_ns``,
        the first 0, strictly increasing: ``trajectory.trajectory_pieces``) at ``t_ns`` + offset,
        each from the exact state the previous one reached, **replacing** every segment that
        starts at or after ``t_ns`` (the rest of a running trajectory); the segment in force at
        ``t_ns`` supplies the initial state (``servo``: from then on, default that segment's).
        ``now_ns`` (default ``t_ns``): the owner's present, for the history bound (``_trim``).
        The new segments are returned. Every piece is built (and validated) before anything
        changes: on InputError the timeline is unchanged."""
        t_ns = require_ns("t_ns", t_ns)
        k = self._index(t_ns)
        prev = self._segments[k]
        if servo is None:
            servo = prev.servo
        try:
            pieces = [(require_ns(f"pieces[{i}].offset_ns", off), require_command(f"pieces[{i}].command", cmd))
                      for i, (off, cmd) in enumerate(pieces)]
        except (TypeError, ValueError):
            raise InputError("pieces", "expected a sequence of (offset_ns, FlapCommand)") from None
        if not pieces or pieces[0][0] != 0:
            raise InputError("pieces", "the first piece must start at offset 0")
        built: List[Segment] = []
        last_off = -1
        for i, (off, cmd) in enumerate(pieces):
            if not off > last_off:
                raise InputError(f"pieces[{i}].offset_ns", f"offsets must increase strictly ({off} after {last_off})")
            last_off = off
            t = t_ns + off
            if t == prev.t0_ns:   # only the first piece, at the start of the segment in force: replaces it
                state = (prev.gamma0, prev.gamma_dot0, prev.eta0, prev.eta_dot0)
            else:
                state = prev.response.state_at((t - prev.t0_ns) * NS)
            prev = self._make(t, cmd, servo, *state)
            built.append(prev)
        keep = k if self._starts[k] == t_ns else k + 1
        del self._segments[keep:]
        del self._starts[keep:]
        for seg in built:
            self._segments.append(seg)
            self._starts.append(seg.t0_ns)
        self._trim(t_ns if now_ns is None else require_ns("now_ns", now_ns))
        return built

    def replace(self, t_ns: int, cmd: FlapCommand, servo: Optional[Servo] = None) -> Segment:
        """``cmd`` from ``t_ns`` on, replacing whatever was scheduled from then (``schedule``)."""
        return self.schedule(t_ns, [(0, cmd)], servo)[0]

    def sine(self, t_ns: int, amplitude: float, frequency_hz: float, offset: float = 0.0) -> Optional[Segment]:
        """A sine request at ``t_ns`` (servo_node's ``flap_sine_cmd``) by the rule of
        ``servo.modulated_sine``: from a hold or a trajectory piece it starts at phase 0; while a
        sine runs it keeps the running phase; a request equal to the running sine starts no
        segment (None) — unless segments are scheduled after ``t_ns``, which it then replaces
        with the running sine continued. Replaces what was scheduled from ``t_ns`` (``replace``)."""
        t_ns = require_ns("t_ns", t_ns)
        running = self.segment_at(t_ns)
        cmd = modulated_sine(running.command, t_ns - running.t0_ns, amplitude, frequency_hz, offset)
        if cmd is None:
            if not self.scheduled_after(t_ns):
                return None
            cmd = running.command.continued(t_ns - running.t0_ns)
        return self.replace(t_ns, cmd)

    def change_servo(self, t_ns: int, servo: Servo) -> List[Segment]:
        """A new servo from ``t_ns`` on: the command in force continued (``FlapCommand.continued``)
        and every segment scheduled after ``t_ns`` re-solved with ``servo`` (same commands, same
        start times), chained from the exact state at ``t_ns``. The new segments are returned."""
        t_ns = require_ns("t_ns", t_ns)
        running = self.segment_at(t_ns)
        later = [(s.t0_ns - t_ns, s.command) for s in self._segments if s.t0_ns > t_ns]
        return self.schedule(t_ns, [(0, running.command.continued(t_ns - running.t0_ns))] + later,
                             require_servo("servo", servo))

    def input_angle(self, t_ns: int) -> float:
        """γ_in [rad] of the last command at ``t_ns`` (at its start if ``t_ns`` is earlier): the
        angle a servo restarted at rest there holds."""
        last = self._segments[-1]
        return float(last.command.angle((max(require_ns("t_ns", t_ns), last.t0_ns) - last.t0_ns) * NS))

    def truncate(self, t_ns: int) -> None:
        """Drop the segments that start after ``t_ns`` (e.g. after the clock jumped back); the
        segment in force at ``t_ns`` then lasts until the next command, so ``state(t)`` for
        t ≥ ``t_ns`` is the history's state. Before the kept history (``start_ns``) → InputError
        (start a new Timeline)."""
        t_ns = require_ns("t_ns", t_ns)
        if t_ns < self._starts[0]:
            raise InputError("t_ns", f"{t_ns} is before the kept history (from {self._starts[0]} ns); start a new Timeline")
        k = bisect.bisect_right(self._starts, t_ns)
        del self._segments[k:]
        del self._starts[k:]

    def segment_at(self, t_ns: int) -> Segment:
        """The segment in force at ``t_ns`` (the one with the latest start ≤ t_ns)."""
        return self._segments[self._index(require_ns("t_ns", t_ns))]

    def _index(self, t_ns: int) -> int:
        k = bisect.bisect_right(self._starts, t_ns) - 1
        if k < 0:
            where = "the kept history" if self._dropped else "the timeline's start"
            raise InputError("t_ns", f"{t_ns} is before {where} ({self._starts[0]} ns)")
        return k

    # -- evaluation --------------------------------------------------------------------------
    def state(self, t_ns) -> State:
        """The state at ``t_ns`` (an integer or an integer array, any order, past segments too)."""
        if isinstance(t_ns, (int, np.integer)) and not isinstance(t_ns, (bool, np.bool_)):
            t = int(t_ns)
            y = self.rows_at(t)
            n = self.n_modes
            return State(t, float(y[ROW_GAMMA]), float(y[ROW_GAMMA_DOT]), float(y[ROW_GAMMA_DDOT]),
                         y[3:3 + n], y[3 + n:])
        y, t = self.evaluate(t_ns)
        n = self.n_modes
        return State(t, y[ROW_GAMMA], y[ROW_GAMMA_DOT], y[ROW_GAMMA_DDOT], y[3:3 + n], y[3 + n:])

    def rows_at(self, t_ns: int) -> np.ndarray:
        """Rows γ, γ̇, γ̈, η_1..η_n, η̇_1..η̇_n (3+2n,) at one Python int ``t_ns``: ``state``'s
        one-instant path without the State (a node's per-sample path; a new array each call)."""
        seg = self._segments[self._index(t_ns)]
        return seg.response.evaluate_one((t_ns - seg.t0_ns) * NS)

    def evaluate(self, t_ns):
        """(rows γ, γ̇, γ̈, η_1..η_n, η̇_1..η̇_n of shape (3+2n, n_t), the int64 times)."""
        t = np.asarray(t_ns)
        if t.ndim == 0:
            t = t.reshape(1)
        if t.ndim != 1 or not (np.issubdtype(t.dtype, np.integer) or t.size == 0):
            raise InputError("t_ns", f"expected integer nanoseconds (scalar or 1-D), got {t.dtype} {t.shape}")
        t = t.astype(np.int64)
        starts = np.array(self._starts, dtype=np.int64)
        k = np.searchsorted(starts, t, side="right") - 1
        if t.size and k.min() < 0:
            bad = int(t[k < 0][0])
            self._index(bad)  # raises
        y = np.empty((3 + 2 * self.n_modes, t.size))
        for i in np.unique(k):
            sel = k == i
            seg = self._segments[i]
            y[:, sel] = seg.response.evaluate((t[sel] - np.int64(seg.t0_ns)) * NS)
        return y, t

    # -- a clock that jumped back (servo_node and wing_node share this policy) ----------------
    def clock_jumped_back(self, t_ns: int, last_ns: int) -> str:
        """The clock went back from ``last_ns`` to ``t_ns`` (sim time, a bag replay restarting).
        From the kept history's start on, the state at ``t_ns`` is the history's: the segments
        after it are dropped (``truncate``) and TRUNCATED is returned. Before it, the timeline
        starts afresh at ``t_ns``, at rest, holding the input angle its last command had at
        ``last_ns`` (``input_angle``), modes at rest: RESTARTED. The caller logs the event."""
        t_ns = require_ns("t_ns", t_ns)
        if t_ns >= self.start_ns:
            self.truncate(t_ns)
            return TRUNCATED
        last = self._segments[-1]
        angle = self.input_angle(last_ns)
        self._segments.clear()
        self._starts.clear()
        self._dropped = False
        self._push(t_ns, FlapCommand.hold(angle), last.servo, angle, 0.0, np.zeros(self.n_modes), np.zeros(self.n_modes))
        return RESTARTED


# -- following a servo's published segments ----------------------------------------------------------
#: a published segment's (γ0, γ̇0) and the follower's own state at its t0 agree to these
#: (relative to 1 + |value|): rounding only; beyond them a segment was missed
GAMMA_TOL = 1e-9        # rad
GAMMA_DOT_TOL = 1e-7    # rad/s

STARTED = "started"                  # the first segment: modes at rest from its t0
NOT_AT_REST = "not_at_rest"          # ... and the servo was not at rest there: η before it unknown
TRUNCATED = "truncated"              # older than the newest (clock went back): history cut there
RESTARTED = "restarted"              # older than the kept history: new timeline, modes at rest
RESYNCHRONISED = "resynchronised"    # γ0, γ̇0 differ from the follower's: taken from the segment
NEW_SERVO = "new_servo"              # from another source (a restarted servo): new timeline, modes at rest
REPLACED = "replaced"                # older than the newest but issued later: scheduled segments replaced


def starts_at_rest(seg) -> bool:
    """True if the servo is at rest at the segment's start and holds there (its initial segment)."""
    c = seg.command
    return seg.gamma_dot0 == 0.0 and c.is_constant and c.constant_value == seg.gamma0


class SegmentFollower:
    """One Timeline of a wing's modes fed by a servo's published segments (anything with t0_ns,
    command, servo, gamma0, gamma_dot0): what ``wing_node`` does live and the bag analysis does
    offline, so both chain the same way.

    Each segment continues the timeline at its t0 from the modal state there and the servo state
    the segment carries (equal to the follower's own to rounding, unless a segment was missed:
    then it re-synchronises γ, γ̇). A segment that starts before the newest one truncates the
    history there first (``Timeline.truncate``: the segments starting after its t0 are dropped,
    the one in force at its t0 supplies the state, exactly as the servo's ``Timeline.schedule``
    did): REPLACED when it was issued no earlier than the previous segment (``issued_ns``, version
    2 segments: a command replacing a trajectory's scheduled pieces), else TRUNCATED (the servo's
    clock went back). One older than the kept history starts afresh with the modes at rest.
    ``follow`` returns the events (the constants above) for the caller to log.

    ``source`` (optional, any comparable value) identifies the publisher: a segment from a source
    other than the last one's (a restarted servo, whose history begins afresh with its initial
    hold) starts a new timeline from it with the modes at rest, NEW_SERVO, counted in
    ``new_servos``: the wing then equals a wing started with the new servo. Without a source
    (the bag analysis) segments are only chained. A bad segment raises InputError and leaves the
    follower unchanged."""

    def __init__(self, omega, zeta, gim, max_segments: Optional[int] = None):
        self.omega, self.zeta, self.gim = omega, zeta, gim
        self.max_segments = max_segments
        self.timeline: Optional[Timeline] = None
        self.resynchronised = 0
        self.new_servos = 0
        self.source = None
        self._issued: Optional[int] = None   # issue time of the last followed segment (version 2)

    @classmethod
    def from_model(cls, model, max_segments: Optional[int] = None) -> "SegmentFollower":
        return cls(model.omega, model.zeta, model.gim, max_segments)

    def restart(self, t0_ns: int, servo: Servo, command: FlapCommand, gamma0: float, gamma_dot0: float) -> Timeline:
        """A new timeline from ``t0_ns`` holding ``command``, servo state (γ0, γ̇0), modes at rest."""
        self.timeline = Timeline(servo, self.omega, self.zeta, self.gim, t0_ns=t0_ns, gamma0=gamma0,
                                 gamma_dot0=gamma_dot0, initial_command=command, max_segments=self.max_segments)
        return self.timeline

    def follow(self, seg, source=None) -> tuple:
        t0 = require_ns("t0_ns", seg.t0_ns)
        require_command("command", seg.command)
        require_servo("servo", seg.servo)
        g0, gd0 = require_finite("gamma0", seg.gamma0), require_finite("gamma_dot0", seg.gamma_dot0)
        tl = self.timeline
        issued, last_issued = getattr(seg, "issued_ns", None), self._issued
        new_source = source is not None and self.source is not None and source != self.source
        if tl is None or new_source:
            self.restart(t0, seg.servo, seg.command, g0, gd0)
            self.source, self._issued = source, issued
            if new_source:
                self.new_servos += 1
                return (NEW_SERVO,)
            return (STARTED,) if starts_at_rest(seg) else (STARTED, NOT_AT_REST)
        self.source = source if source is not None else self.source
        if t0 < tl.start_ns:
            self.restart(t0, seg.servo, seg.command, g0, gd0)
            self._issued = issued
            return (RESTARTED,)
        kept = tl._segments[:], tl._starts[:]
        events = ()
        try:
            if t0 < tl.last.t0_ns:
                tl.truncate(t0)
                replaced = issued is not None and last_issued is not None and issued >= last_issued
                events = (REPLACED,) if replaced else (TRUNCATED,)
            st = tl.state(t0)
            resync = not (abs(float(st.gamma) - g0) <= GAMMA_TOL * (1.0 + abs(g0))
                          and abs(float(st.gamma_dot) - gd0) <= GAMMA_DOT_TOL * (1.0 + abs(gd0)))
            # the servo's present is the segment's issue time (version 2): the pieces it scheduled
            # ahead do not count against the history bound
            tl.command(t0, seg.command, seg.servo, gamma0=g0, gamma_dot0=gd0, now_ns=issued, at=st)
        except InputError:
            tl._segments[:], tl._starts[:] = kept        # unchanged (a truncation undone)
            raise
        self._issued = issued
        if resync:
            self.resynchronised += 1
            events += (RESYNCHRONISED,)
        return events
