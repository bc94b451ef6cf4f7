"""Joint trajectories (the points of a ``trajectory_msgs/JointTrajectory`` for one joint) as
polynomial command pieces for the servo, with the interpolation of ros2_control's
joint_trajectory_controller (JTC, ``spline`` method):

- between two points γ_in is **linear** when the points carry positions only, **cubic**
  (Hermite: position and velocity at both ends) with velocities, **quintic** (position,
  velocity, acceleration at both ends) with velocities and accelerations;
- before the first point (if its time_from_start is > 0) a piece runs from the input's current
  state at the trajectory's start to the first point, of the degree both ends support (JTC
  interpolates from its current state the same way): linear from the current value (the rate is
  not used, as in JTC), cubic from the current value and rate, quintic when the current
  acceleration is also given; a first point at time_from_start 0 takes effect at once (a step if
  the value differs);
- after the last point the input holds its position.

Every piece is a ``FlapCommand.polynomial`` in its own τ (seconds from the piece's start), starting
at an integer-nanosecond offset from the trajectory's start; the servo and the modes follow each
piece exactly (``response``), chained from the exact state. Times are rounded to integer ns
first and every piece's duration is taken from those, so a piece ends exactly at the next point.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

from .errors import InputError, require_finite, require_ns, seconds_to_ns
from .servo import FlapCommand
from .timeline import NS

#: the default bound on the number of points of one trajectory
MAX_POINTS = 1000
#: the largest |coefficient| [rad/s^k] of an accepted piece: far beyond any real trajectory (a
#: 1 ns quintic piece over 3 rad has ~1e46), and low enough that the exact segment of every piece
#: is finite for any servo (test_schedule), so a trajectory accepted whole can be built piece by
#: piece later (``PieceQueue``)
MAX_COEFFICIENT = 1e100


def _values(field: str, values, n: Optional[int]) -> List[float]:
    try:
        v = list(values)
    except TypeError:
        raise InputError(field, f"expected a sequence of numbers, got {values!r}") from None
    if n is not None and len(v) != n:
        raise InputError(field, f"expected {n} values (one per point), got {len(v)}")
    return [require_finite(f"{field}[{i}]", x) for i, x in enumerate(v)]


def linear_piece(p0: float, p1: float, T: float) -> List[float]:
    """Coefficients (in τ ∈ [0, T]) of the line from p0 to p1."""
    return [p0, (p1 - p0) / T]


def cubic_piece(p0: float, v0: float, p1: float, v1: float, T: float) -> List[float]:
    """The cubic Hermite piece with value and rate (p0, v0) at τ = 0 and (p1, v1) at τ = T."""
    d = p1 - p0
    return [p0, v0, (3.0 * d - (2.0 * v0 + v1) * T) / T ** 2, (-2.0 * d + (v0 + v1) * T) / T ** 3]


def quintic_piece(p0: float, v0: float, a0: float, p1: float, v1: float, a1: float, T: float) -> List[float]:
    """The quintic with value, rate and acceleration (p0, v0, a0) at τ = 0 and (p1, v1, a1) at τ = T."""
    d = p1 - p0
    return [p0, v0, 0.5 * a0,
            (20.0 * d - (8.0 * v1 + 12.0 * v0) * T - (3.0 * a0 - a1) * T ** 2) / (2.0 * T ** 3),
            (-30.0 * d + (14.0 * v1 + 16.0 * v0) * T + (3.0 * a0 - 2.0 * a1) * T ** 2) / (2.0 * T ** 4),
            (12.0 * d - 6.0 * (v1 + v0) * T + (a1 - a0) * T ** 2) / (2.0 * T ** 5)]


def trajectory_pieces(time_from_start: Sequence[float], positions: Sequence[float],
                      velocities: Optional[Sequence[float]] = None, accelerations: Optional[Sequence[float]] = None,
                      *, current_angle: float, current_rate: float, current_acceleration: Optional[float] = None,
                      max_angle: Optional[float] = None, max_points: int = MAX_POINTS) -> List[Tuple[int, FlapCommand]]:
    """The pieces [(offset_ns, FlapCommand), ...] of a trajectory (module docstring): offsets from
    the trajectory's start, strictly increasing, the last piece a hold at the last position.

    ``time_from_start`` [s] strictly increasing, ≥ 0; ``positions`` [rad] (|·| ≤ ``max_angle`` if
    given); ``velocities`` [rad/s] and ``accelerations`` [rad/s²] for every point or None
    (accelerations only with velocities); at most ``max_points`` points. The current state
    (angle, rate, optionally acceleration of the input) is the input's at the trajectory's start.
    Bad input raises InputError naming the field."""
    if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 1:
        raise InputError("max_points", f"must be an integer >= 1, got {max_points!r}")
    times = _values("time_from_start", time_from_start, None)
    n = len(times)
    if n == 0:
        raise InputError("positions", "a trajectory needs at least one point")
    if n > max_points:
        raise InputError("positions", f"{n} points, more than the limit of {max_points}")
    pos = _values("positions", positions, n)
    vel = None if velocities is None else _values("velocities", velocities, n)
    acc = None if accelerations is None else _values("accelerations", accelerations, n)
    if acc is not None and vel is None:
        raise InputError("accelerations", "need velocities too (quintic pieces take both)")
    g0 = require_finite("current_angle", current_angle)
    gd0 = require_finite("current_rate", current_rate)
    gdd0 = None if current_acceleration is None else require_finite("current_acceleration", current_acceleration)
    if max_angle is not None:
        lim = require_finite("max_angle", max_angle, positive=True)
        for i, p in enumerate(pos):
            if abs(p) > lim:
                raise InputError(f"positions[{i}]", f"|{p}| rad is beyond max_angle {lim} rad")
    t_ns = []
    for i, t in enumerate(times):
        if t < 0:
            raise InputError(f"time_from_start[{i}]", f"must be >= 0, got {t}")
        t_ns.append(seconds_to_ns(f"time_from_start[{i}]", t))
        if i and not t_ns[i] > t_ns[i - 1]:
            raise InputError(f"time_from_start[{i}]", f"times must increase strictly ({t} s after {times[i - 1]} s)")

    def piece(a_state, b_index, T):
        p1 = pos[b_index]
        if vel is None:
            return linear_piece(a_state[0], p1, T)
        v1 = vel[b_index]
        if acc is None or a_state[2] is None:
            return cubic_piece(a_state[0], a_state[1], p1, v1, T)
        return quintic_piece(a_state[0], a_state[1], a_state[2], p1, v1, acc[b_index], T)

    def bounded(i, coefficients):
        big = max(abs(c) for c in coefficients)
        if not big <= MAX_COEFFICIENT:
            raise InputError(f"points[{i}]", f"the piece to this point has a coefficient of {big:.3g} rad/s^k, beyond "
                                             f"{MAX_COEFFICIENT:g}: its velocities or accelerations are out of range")
        return FlapCommand.polynomial(coefficients)

    out: List[Tuple[int, FlapCommand]] = []
    if t_ns[0] > 0:
        out.append((0, bounded(0, piece((g0, gd0, gdd0), 0, t_ns[0] * 1e-9))))
    for i in range(n - 1):
        state = (pos[i], None if vel is None else vel[i], None if acc is None else acc[i])
        out.append((t_ns[i], bounded(i + 1, piece(state, i + 1, (t_ns[i + 1] - t_ns[i]) * 1e-9))))
    out.append((t_ns[-1], FlapCommand.hold(pos[-1])))
    return out



def trajectory_start(stamp_ns: int, arrival_ns: int) -> Tuple[int, bool]:
    """When a trajectory with ``header.stamp`` = ``stamp_ns`` received at ``arrival_ns`` starts,
    and whether its stamp was in the past: stamp 0 → at arrival; a stamp at or after the arrival →
    then (its pieces are scheduled ahead); a past stamp → at arrival, (arrival, True) for the
    caller to warn (the JTC convention)."""
    stamp, arrival = require_ns("stamp_ns", stamp_ns), require_ns("arrival_ns", arrival_ns)
    if stamp == 0:
        return arrival, False
    if stamp >= arrival:
        return stamp, False
    return arrival, True


def schedule_trajectory(timeline, t_ns: int, time_from_start: Sequence[float], positions: Sequence[float],
                        velocities: Optional[Sequence[float]] = None, accelerations: Optional[Sequence[float]] = None,
                        *, max_angle: Optional[float] = None, max_points: int = MAX_POINTS,
                        max_scheduled: Optional[int] = None, after_ns: Optional[int] = None) -> list:
    """Start a trajectory at ``t_ns`` on a ``Timeline``: its pieces (``trajectory_pieces``) from the
    input's value, rate and acceleration at ``t_ns`` (of the command in force there: the rest of a
    running trajectory, a hold, a sine), replacing everything scheduled from ``t_ns`` on
    (``Timeline.schedule``); the new segments are returned. ``max_scheduled`` bounds the segments
    that would then start after ``after_ns`` (default ``t_ns``: the caller's now; also the
    present for the timeline's history bound, which does not count the segments scheduled after
    it). Every check comes first: on InputError the timeline is unchanged."""
    t_ns = require_ns("t_ns", t_ns)
    running = timeline.segment_at(t_ns)
    pieces = _pieces_from(running.t0_ns, running.command, t_ns, time_from_start, positions, velocities, accelerations,
                          max_angle, max_points)
    if max_scheduled is not None:
        after = t_ns if after_ns is None else require_ns("after_ns", after_ns)
        kept = timeline.scheduled_after(after) - timeline.scheduled_after(t_ns - 1)   # start in (after, t_ns)
        _check_ahead(kept, pieces, t_ns, after, max_scheduled)
    return timeline.schedule(t_ns, pieces, now_ns=after_ns)


def _pieces_from(t0_ns: int, command: FlapCommand, t_ns: int, time_from_start, positions, velocities, accelerations,
                 max_angle, max_points) -> List[Tuple[int, FlapCommand]]:
    """``trajectory_pieces`` from the input's state at ``t_ns`` under ``command`` (started at ``t0_ns``)."""
    tau = (t_ns - t0_ns) * NS
    return trajectory_pieces(time_from_start, positions, velocities, accelerations,
                             current_angle=float(command.angle(tau)), current_rate=float(command.rate(tau)),
                             current_acceleration=float(command.acceleration(tau)), max_angle=max_angle,
                             max_points=max_points)


def _check_ahead(kept: int, pieces, t_ns: int, after_ns: int, max_scheduled: int) -> None:
    """InputError if ``kept`` segments scheduled in (after_ns, t_ns) and the pieces starting after
    ``after_ns`` are more than ``max_scheduled``."""
    ahead = kept + sum(1 for off, _ in pieces if t_ns + off > after_ns)
    if ahead > max_scheduled:
        raise InputError("points", f"{ahead} segments would be scheduled ahead, more than {max_scheduled}")


class PieceQueue:
    """servo_node's commands on its servo ``Timeline``, each trajectory piece built only shortly
    before it starts instead of all at the trajectory's arrival.

    A controller streaming a short horizon (a message every 5 ms, each a few 5 ms pieces) replaces
    most pieces before they begin: built at arrival, they cost the servo, and every wing that
    follows its segments, an exact segment each for nothing. Here ``trajectory`` checks the whole
    trajectory first (any bad value or too many pieces ahead: InputError, nothing changed) and
    keeps its pieces pending, replacing the pending ones from its start on; ``release(until_ns)``
    builds every pending piece that starts before ``until_ns``, in order, by ``Timeline.schedule``
    from the exact state the previous one reached: the same operations, bit for bit, as
    ``schedule_trajectory`` building them all at once. Every other command at t (``replace``,
    ``sine``, ``change_servo``) first releases the pieces starting before t, then applies to the
    timeline; a hold or a sine drops the pending pieces (it replaces everything from t on), a new
    servo keeps them (they are built with it). ``clock_jumped_back`` drops them, as the
    timeline's segments scheduled after the new time are dropped.

    Every accepted piece can be built: ``trajectory_pieces`` bounds the coefficients
    (``MAX_COEFFICIENT``), so no exact segment of one overflows."""

    def __init__(self, timeline):
        self.timeline = timeline
        self._t0: List[int] = []
        self._commands: List[FlapCommand] = []

    @property
    def pending(self) -> List[Tuple[int, FlapCommand]]:
        """The pieces accepted and not yet built: [(t0_ns, FlapCommand)], by start time."""
        return list(zip(self._t0, self._commands))

    def command_at(self, t_ns: int) -> Tuple[int, FlapCommand]:
        """(start, command) of the input in force at ``t_ns``, the pending pieces included."""
        k = bisect.bisect_right(self._t0, t_ns) - 1
        if k >= 0:
            return self._t0[k], self._commands[k]
        seg = self.timeline.segment_at(t_ns)
        return seg.t0_ns, seg.command

    def release(self, until_ns: int, now_ns: Optional[int] = None) -> list:
        """Build the pending pieces that start before ``until_ns`` (``now_ns``: the owner's present,
        for the history bound); the new segments are returned."""
        built = []
        while self._t0 and self._t0[0] < until_ns:
            built.append(self.timeline.schedule(self._t0[0], [(0, self._commands[0])], now_ns=now_ns)[0])
            del self._t0[0], self._commands[0]
        return built

    def trajectory(self, t_ns: int, time_from_start: Sequence[float], positions: Sequence[float],
                   velocities: Optional[Sequence[float]] = None, accelerations: Optional[Sequence[float]] = None, *,
                   now_ns: int, max_angle: Optional[float] = None, max_points: int = MAX_POINTS,
                   max_scheduled: Optional[int] = None) -> list:
        """A trajectory starting at ``t_ns`` ≥ ``now_ns`` (``trajectory_start``): the pieces starting
        before ``now_ns`` are released first (returned); then its pieces (``trajectory_pieces``,
        from the input's state at ``t_ns``, pending pieces included) replace the pending ones from
        ``t_ns`` on. ``max_scheduled`` bounds the segments and pending pieces that would then
        start after ``now_ns`` (``schedule_trajectory``'s rule). On InputError nothing changed but
        that release. The caller releases the new pieces (``release``)."""
        t_ns, now_ns = require_ns("t_ns", t_ns), require_ns("now_ns", now_ns)
        if t_ns < now_ns:
            raise InputError("t_ns", f"{t_ns} is before the present {now_ns} ns")
        built = self.release(now_ns, now_ns)
        t0, command = self.command_at(t_ns)
        pieces = _pieces_from(t0, command, t_ns, time_from_start, positions, velocities, accelerations, max_angle,
                              max_points)
        k = bisect.bisect_left(self._t0, t_ns)
        if max_scheduled is not None:
            tl = self.timeline
            kept = tl.scheduled_after(now_ns) - tl.scheduled_after(t_ns - 1) + sum(1 for t in self._t0[:k] if t > now_ns)
            _check_ahead(kept, pieces, t_ns, now_ns, max_scheduled)
        self._drop(k)
        # pieces released earlier that start from t_ns on stay in the timeline until the first new
        # piece, released before the present reaches t_ns, replaces them (Timeline.schedule)
        for off, cmd in pieces:
            self._t0.append(t_ns + off)
            self._commands.append(cmd)
        return built

    def replace(self, t_ns: int, cmd: FlapCommand) -> list:
        """``Timeline.replace`` at ``t_ns``, after the pieces starting before it; the pending ones
        dropped. The new segments are returned (the released pieces, then the command's)."""
        built = self.release(t_ns, t_ns)
        seg = self.timeline.replace(t_ns, cmd)
        self._drop(0)
        return built + [seg]

    def sine(self, t_ns: int, amplitude: float, frequency_hz: float, offset: float = 0.0) -> list:
        """``Timeline.sine`` at ``t_ns`` (no segment for a sine equal to the running one), after the
        pieces starting before it; the pending ones dropped."""
        built = self.release(t_ns, t_ns)
        seg = self.timeline.sine(t_ns, amplitude, frequency_hz, offset)
        self._drop(0)
        return built if seg is None else built + [seg]

    def change_servo(self, t_ns: int, servo) -> list:
        """``Timeline.change_servo`` at ``t_ns``, after the pieces starting before it; the pending
        ones are built later with the new servo."""
        built = self.release(t_ns, t_ns)
        return built + self.timeline.change_servo(t_ns, servo)

    def clock_jumped_back(self, t_ns: int, last_ns: int) -> str:
        """``Timeline.clock_jumped_back``; the pending pieces are dropped."""
        self._drop(0)
        return self.timeline.clock_jumped_back(t_ns, last_ns)

    def _drop(self, k: int) -> None:
        del self._t0[k:], self._commands[k:]


@dataclass(frozen=True)
class Trajectory:
    """The points of one joint's trajectory (a scenario's ``trajectory`` step, what servo_node's
    ``joint_trajectory`` carries for the flap joint): ``time_from_start`` [s], ``positions``
    [rad], optional ``velocities`` [rad/s] and ``accelerations`` [rad/s²]. Validated as
    ``trajectory_pieces`` does (InputError naming the field); stored as tuples of floats."""

    time_from_start: tuple
    positions: tuple
    velocities: Optional[tuple] = None
    accelerations: Optional[tuple] = None

    def __post_init__(self):
        trajectory_pieces(self.time_from_start, self.positions, self.velocities, self.accelerations,
                          current_angle=0.0, current_rate=0.0)
        for name in ("time_from_start", "positions", "velocities", "accelerations"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, tuple(float(x) for x in v))

    def schedule(self, timeline, t_ns: int, **kwargs) -> list:
        """``schedule_trajectory`` of these points on ``timeline`` at ``t_ns``."""
        return schedule_trajectory(timeline, t_ns, self.time_from_start, self.positions, self.velocities,
                                   self.accelerations, **kwargs)
