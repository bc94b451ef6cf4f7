"""What drives wing_node's modes (parameter ``input``): the servo's segments (``SegmentSource``)
or a measured flap angle (``JointStateSource``). Both own their subscription and core follower
and offer the small interface the node's tick uses, so wing_node does the same per tick whatever
the input (docs/nodes.md "The two inputs"):

- ``take()``: take what is still waiting in the subscription's queue (the executor may run the
  timer before the subscription); True if it took anything;
- ``ready(now)``: something to publish from (segments: the first ones and the start-up quiet
  period of a late joiner's history);
- ``horizon(now)``: the newest stamp that may be evaluated now;
- ``rows(t)``: the rows γ, γ̇, γ̈, η, η̇ at stamp t (``Timeline.rows_at``), None where the input
  does not cover t (the sample is skipped), InputError where it cannot be evaluated (older than
  the kept history);
- segments only, ``rows_many(ts)``: the rows at the stamps ts at once (wing_node's blocks of
  upcoming samples, ``core.samples``);
- ``clock_jumped_back(now, last)``: the node clock went back from ``last`` to ``now``;
- ``take_grid_restart()``: a stamp to re-anchor the publication grid at (the input's clock went
  back), else None.
"""
from __future__ import annotations

import math
from collections import deque
from typing import Optional

from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ..core.errors import InputError
from ..core.measured import GAP_RESTARTED, JointStateFollower
from ..core.timeline import NEW_SERVO, NOT_AT_REST, RESTARTED, RESYNCHRONISED, TRUNCATED, SegmentFollower
from ..interfaces.wire import decode_segment, stamp_ns
from .intake import Intake, take_pending
from .publication import HISTORY
from .qos import sample_subscription_qos, segment_subscription_qos

SEGMENTS, JOINT_STATES = "segments", "joint_states"
INPUTS = (SEGMENTS, JOINT_STATES)
SEGMENT_QUEUE = 10_000  # keep-last depth of the segment subscription: 10 s of 1 kHz commands can wait, none is lost
#: before its first publication the node waits until no segment has arrived for this long: a late
#: joiner receives the servo's transient-local history (up to SEGMENT_HISTORY segments) as a burst,
#: and a cloud published in the middle of it would show a command that the history already replaced
STARTUP_QUIET_NS = 50_000_000
#: keep-last depth of the joint_states subscription (reliable): 1 s of 1 kHz samples can wait
JOINT_STATE_QUEUE = 1000
#: a joint_states stamp this far from the node clock is warned about (another time base)
CLOCK_MISMATCH_NS = 1_000_000_000


def require_input(name: str) -> str:
    if name not in INPUTS:
        raise InputError("input", f"must be one of {', '.join(INPUTS)}, got {name!r}")
    return name


class SegmentSource:
    """``servo/segment`` chained into one Timeline (``timeline.SegmentFollower``); a sample
    stamped t may be evaluated once the node clock reaches t + ``delay_ns``."""

    def __init__(self, node, model, topic: str, delay_ns: int, health):
        self._node, self._health, self._delay = node, health, int(delay_ns)
        self._log = node.get_logger()
        self.follower = SegmentFollower.from_model(model, max_segments=HISTORY)
        self._pending = deque()  # (decoded segment, its publication sequence number) not yet chained (next tick)
        self._servo_id, self._last_seq = 0, None  # a restarted servo's publication sequence numbers start afresh
        self._first = True        # before the first publication
        self._quiet_from_ns = 0   # before it: no segment arrived since (node clock)
        # every segment waiting taken at once, the lost ones counted (publication sequence numbers)
        self._intake = Intake(node, Float64MultiArray, topic, segment_subscription_qos(SEGMENT_QUEUE),
                              self._on_segments)

    def _now(self) -> int:
        return int(self._node.get_clock().now().nanoseconds)

    def _on_segments(self, msgs, infos, lost):
        """Decode the segment delivered and every one waiting behind it (``ros.intake.Intake``): a
        burst is chained by one tick, never split by it. Segments lost before them (publication
        sequence numbers) are counted and warned about."""
        self._lost(lost)
        self._decode(msgs, infos)

    def _lost(self, lost: int) -> None:
        if lost:
            self._health.lost(lost)
            self._log.warning(f"{lost} segment(s) lost before this node could take them ({self._intake.lost} so "
                              "far): the modes miss them; the next one re-synchronises the servo state",
                              throttle_duration_sec=1.0)

    def _decode(self, msgs, infos):
        n = len(self._pending)
        for m, info in zip(msgs, infos):
            try:
                self._pending.append((decode_segment(m), (info or {}).get("publication_sequence_number")))
            except InputError as exc:
                self._health.rejected_segment()
                self._log.warning(f"ignored a malformed segment: {exc}", throttle_duration_sec=1.0)
        if self._first and len(self._pending) > n:
            self._quiet_from_ns = self._now() + STARTUP_QUIET_NS

    def take(self) -> bool:
        """Chain every segment received since the last tick, in order, exactly, including those
        still waiting in the subscription's queue; True if there was any."""
        msgs, infos, lost = self._intake.take()
        if lost:
            self._lost(lost)
        if msgs:
            self._decode(msgs, infos)
        pending = self._pending
        if not pending:
            return False
        while pending:
            self._apply(*pending.popleft())
        return True

    def _apply(self, seg, seq=None):
        """Chain ``seg`` into the one Timeline and log what that took. One servo's writer numbers
        its samples 1, 2, ...: a publication sequence number ``seq`` not above the last chained
        one's is a new writer, a restarted servo (rclpy gives no publisher GID)."""
        log = self._log
        tl = self.follower.timeline
        servo_id = self._servo_id + (bool(seq) and self._last_seq is not None and seq <= self._last_seq)
        try:
            events = self.follower.follow(seg, servo_id)
        except InputError as exc:    # finite fields without a finite response: the timeline is unchanged
            self._health.rejected_segment()
            log.warning(f"ignored segment t0={seg.t0_ns} ns: {exc}", throttle_duration_sec=1.0)
            return
        self._servo_id, self._last_seq = servo_id, (seq if seq else self._last_seq)
        self._health.segment(RESYNCHRONISED in events)
        if NEW_SERVO in events:
            self._health.new_servo()
            log.warning(f"segment t0={seg.t0_ns} ns is from a new servo (restarted: its publication sequence "
                        f"restarted): following it from its first segment with the modes at rest "
                        f"({self.follower.new_servos} so far)")
        if NOT_AT_REST in events:
            log.warning(f"first segment (t0={seg.t0_ns} ns) does not start at rest: the modal state before it "
                        "is unknown, starting the modes at rest")
        if RESTARTED in events:
            log.warning(f"segment t0={seg.t0_ns} ns is older than the kept history (from {tl.start_ns} ns; clock "
                        "jumped back?): restarting from it with the modes at rest")
        if TRUNCATED in events:
            log.warning(f"segment t0={seg.t0_ns} ns is older than the current one (clock jumped back?): "
                        "continuing from the history's state there", throttle_duration_sec=1.0)
        if RESYNCHRONISED in events:
            log.warning(f"segment t0={seg.t0_ns} ns starts at γ={seg.gamma0!r}, γ̇={seg.gamma_dot0!r}, not where this "
                        "node's servo state was (a segment was missed?): taking the servo state from the segment "
                        f"({self.follower.resynchronised} so far)", throttle_duration_sec=1.0)

    def ready(self, now: int) -> bool:
        if self.follower.timeline is None:
            return False
        if self._first and 0 < self._quiet_from_ns - now <= STARTUP_QUIET_NS:
            return False  # the first segments may still be arriving (a late joiner's history)
        self._first = False
        return True

    def horizon(self, now: int) -> int:
        return now - self._delay

    def rows(self, t: int):
        return self.follower.timeline.rows_at(t)

    def rows_many(self, t_ns):
        """The rows at the stamps ``t_ns`` (K,) int64, (3+2n, K): a block (``core.samples``)."""
        return self.follower.timeline.evaluate(t_ns)[0]

    def clock_jumped_back(self, now: int, last: int) -> None:
        """``Timeline.clock_jumped_back`` decides (the history's state there until the servo's
        next segment, or a restart at rest before the kept history, as the servo does and
        publishes)."""
        tl = self.follower.timeline
        start = tl.start_ns
        if tl.clock_jumped_back(now, last) == TRUNCATED:
            self._log.warning(f"clock jumped back from {last} ns to {now} ns: continuing from the history's state "
                              "there")
        else:
            self._log.warning(f"clock jumped back from {last} ns to {now} ns, before the kept history (from {start} "
                              f"ns): restarting at rest holding γ={tl.last.gamma0:.6g} rad")

    def take_grid_restart(self) -> Optional[int]:
        return None


class JointStateSource:
    """``joint_states`` (sensor_msgs/JointState), the entry ``joint_name``: stamp t_k, position
    γ_k, velocity γ̇_k (optional), into a ``core.measured.JointStateFollower`` (cubic Hermite γ
    between samples, every mode exact for its linear γ̈). A stamp t is evaluated once the samples
    cover it and the node clock has reached t + ``delay_ns``: never extrapolated.

    Rejected with a throttled warning, the state unchanged (counted ``rejected_sample``): no
    ``joint_name`` entry, positions (or non-empty velocities) not one per name, non-finite
    values, a stamp equal to or older than the newest sample within the kept history. A sample
    more than ``max_gap_ns`` after the previous one, or older than the kept history, restarts the
    modes at rest there with a warning (counted ``restarted``). ``on_samples()`` is called after
    each batch of samples (wing_node's tick), ``check_clock()`` before it."""

    def __init__(self, node, model, topic: str, joint_name: str, max_gap_ns: int, delay_ns: int, health,
                 on_samples=None, check_clock=None):
        self._node, self._model, self._health, self._on_samples = node, model, health, on_samples
        self._check_clock = check_clock
        self._log = node.get_logger()
        self._joint, self._max_gap, self._delay = joint_name, int(max_gap_ns), int(delay_ns)
        self.follower = self._new_follower()
        self._grid_restart: Optional[int] = None
        self._sub = node.create_subscription(JointState, topic, self._on_joint_states,
                                             sample_subscription_qos(JOINT_STATE_QUEUE))

    def _new_follower(self) -> JointStateFollower:
        return JointStateFollower.from_model(self._model, max_sample_gap_ns=self._max_gap)

    def _on_joint_states(self, msg):
        """Add ``msg`` and every sample waiting behind it, then ``on_samples()`` (the node's tick:
        the stamps they cover are published now, not at the next timer tick). ``check_clock()``
        first: after a clock jump back the new samples start a new run, not rejected as old."""
        if self._check_clock is not None:
            self._check_clock()
        for m in (msg, *take_pending(self._sub)):
            self._add(m)
        if self._on_samples is not None:
            self._on_samples()

    def take(self) -> bool:
        took = False
        for m in take_pending(self._sub):
            self._add(m)
            took = True
        return took

    def _reject(self, reason: str) -> None:
        self._health.rejected_sample()
        self._log.warning(f"joint_states sample rejected: {reason}; state unchanged", throttle_duration_sec=1.0)

    def _add(self, msg) -> None:
        names = list(msg.name)
        if self._joint not in names:
            return self._reject(f"no joint named {self._joint!r} (names {names})")
        n, npos, nvel = len(names), len(msg.position), len(msg.velocity)
        if npos != n or nvel not in (0, n):
            return self._reject(f"{n} names, {npos} positions, {nvel} velocities (positions and velocities must "
                                "have one per name; velocities may be empty)")
        i = names.index(self._joint)
        t = stamp_ns(msg.header.stamp)
        gamma = float(msg.position[i])
        gamma_dot = float(msg.velocity[i]) if nvel else None
        f = self.follower
        last = f.latest_sample_ns
        try:
            events = f.add(t, gamma, gamma_dot)
        except InputError as exc:
            return self._reject(str(exc))
        self._health.sample_taken()
        now = int(self._node.get_clock().now().nanoseconds)
        if abs(now - t) > CLOCK_MISMATCH_NS:
            self._log.warning(f"joint_states stamp {t} ns is {(t - now) * 1e-9:+.3g} s from the node clock: stamps are "
                              "published on the node clock's grid once covered, so the samples must be stamped on "
                              "its time base (one host, synchronised clocks, or use_sim_time with /clock)",
                              throttle_duration_sec=5.0)
        if last is not None:
            per = 1 if gamma_dot is not None else 2        # without velocities an interval completes a sample later
            self._health.due_after_ns = max(self._delay, per * max(0, t - last))
        if GAP_RESTARTED in events:
            self._health.restarted()
            self._log.warning(f"joint_states: {(t - last) * 1e-9:.4g} s since the previous sample (more than "
                              f"max_sample_gap_s): restarting the modes at rest at {t} ns (the state across the "
                              "gap is unknown)")
        if RESTARTED in events:
            self._health.restarted()
            self._grid_restart = t
            self._log.warning(f"joint_states: stamp {t} ns is older than the kept samples (clock jumped back?): "
                              "restarting the modes at rest there")

    def ready(self, now: int) -> bool:
        return self.follower.end_ns is not None

    def horizon(self, now: int) -> int:
        return min(self.follower.end_ns, now - self._delay)

    def rows(self, t: int):
        return self.follower.rows_at(t)

    def clock_jumped_back(self, now: int, last: int) -> None:
        """The node clock went back: the samples before are another run; the modes restart at
        rest from the next sample (as a stamp older than the kept samples does)."""
        self.follower = self._new_follower()
        self._health.restarted()
        self._log.warning(f"clock jumped back from {last} ns to {now} ns: restarting the modes at rest from the next "
                          "joint_states sample")

    def take_grid_restart(self) -> Optional[int]:
        t, self._grid_restart = self._grid_restart, None
        return t


def max_gap_ns(seconds: float) -> int:
    """``max_sample_gap_s`` in integer ns (> 0)."""
    if not (math.isfinite(seconds) and seconds > 0):
        raise InputError("max_sample_gap_s", f"must be > 0, got {seconds!r}")
    return int(round(seconds * 1e9))
