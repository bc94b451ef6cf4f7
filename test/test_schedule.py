"""Scheduled segments (``Timeline.schedule`` / ``replace`` / ``change_servo``) and the follower's
truncation when a command replaces them (``SegmentFollower``: REPLACED, exact): the follower fed
the servo's published segments, replacement included, equals a timeline chained directly from
the surviving commands (to rounding); bad pieces change nothing."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import BPoly

from efw_ros.core.errors import InputError
from efw_ros.core.servo import FlapCommand, Servo
from efw_ros.core.timeline import REPLACED, TRUNCATED, SegmentFollower, Timeline
from efw_ros.core.trajectory import PieceQueue, schedule_trajectory, trajectory_pieces, trajectory_start
from efw_ros.interfaces.wire import ServoSegment

F_HZ = np.array([2.56, 6.81, 16.57, 27.11, 44.33])
GIM = np.array([0.1837, -0.0334, -0.0178, 0.0092, 0.0064])
OMEGA = 2 * math.pi * F_HZ
SERVO = Servo(0.5, 6.0)
E = np.zeros(0)
MS = 1_000_000


def pieces():
    t = np.arange(1, 11) * 0.05
    return trajectory_pieces(t, 0.3 * np.sin(2 * np.pi * 2 * t), 0.3 * 4 * np.pi * np.cos(2 * np.pi * 2 * t),
                             current_angle=0.0, current_rate=0.0)


def published(segs, issued_ns):
    return [ServoSegment(s.t0_ns, s.command, s.servo, s.gamma0, s.gamma_dot0, issued_ns=issued_ns) for s in segs]


@pytest.mark.parametrize("t_b", [137 * MS, 150 * MS, 1000 * MS], ids=["mid-piece", "at a piece start", "after the end"])
def test_a_command_replacing_scheduled_pieces_is_followed_exactly(t_b):
    servo = Timeline(SERVO, E, E, E)
    first = servo.segments
    a = servo.schedule(100 * MS, pieces())
    assert [s.t0_ns for s in a][:3] == [100 * MS, 150 * MS, 200 * MS] and len(a) == 11
    assert servo.scheduled_after(120 * MS) == 10
    b = servo.replace(t_b, FlapCommand.hold(0.1))
    survivors = [s for s in a if s.t0_ns < t_b]
    assert servo.segments == first + survivors + [b]
    fol = SegmentFollower(OMEGA, 0.07, GIM)
    events = [fol.follow(s) for s in published(first, 0) + published(a, 100 * MS) + published([b], t_b)]
    assert events[-1] == ((REPLACED,) if t_b < a[-1].t0_ns else ())
    assert fol.resynchronised == 0
    ref = Timeline(SERVO, OMEGA, 0.07, GIM)
    for s in survivors + [b]:
        ref.command(s.t0_ns, s.command)
    t = np.arange(0, 1500 * MS, MS, dtype=np.int64)
    got, want = fol.timeline.state(t), ref.state(t)
    # to rounding (the follower takes γ0, γ̇0 from the servo's own servo-only segments)
    np.testing.assert_allclose(got.gamma, want.gamma, rtol=0, atol=1e-15)
    peak = np.abs(want.eta).max(axis=1, keepdims=True)
    assert np.all(np.abs(got.eta - want.eta) <= 1e-12 * peak)


def test_a_segment_issued_earlier_is_a_clock_jump_not_a_replacement():
    servo = Timeline(SERVO, E, E, E)
    a = servo.schedule(100 * MS, pieces())
    fol = SegmentFollower(OMEGA, 0.07, GIM)
    for s in published(servo.segments[:1], 0) + published(a, 100 * MS):
        fol.follow(s)
    assert fol.follow(published([a[2]], 50 * MS)[0]) == (TRUNCATED,)
    assert [s.t0_ns for s in fol.timeline.segments][-1] == a[2].t0_ns


def test_bad_pieces_leave_the_timeline_unchanged():
    tl = Timeline(SERVO, OMEGA, 0.07, GIM)
    tl.schedule(100 * MS, pieces())
    before = tl.segments
    for bad in ([], [(5, FlapCommand.hold(0.0))], [(0, FlapCommand.hold(0.0)), (0, FlapCommand.hold(0.1))],
                [(0, FlapCommand.hold(0.0)), (10, "hold")], [(0, FlapCommand.hold(0.0)), (1.5, FlapCommand.hold(0.1))]):
        with pytest.raises(InputError):
            tl.schedule(120 * MS, bad)
        assert tl.segments == before
    with pytest.raises(InputError):
        tl.schedule(-1, [(0, FlapCommand.hold(0.0))])
    assert tl.segments == before


def test_change_servo_resolves_the_scheduled_pieces_with_the_new_servo():
    tl = Timeline(SERVO, OMEGA, 0.07, GIM)
    a = tl.schedule(100 * MS, pieces())
    new = Servo(0.9, 9.0)
    segs = tl.change_servo(233 * MS, new)
    assert [s.t0_ns for s in segs] == [233 * MS] + [s.t0_ns for s in a if s.t0_ns > 233 * MS]
    assert all(s.servo == new for s in segs)
    ref = Timeline(SERVO, OMEGA, 0.07, GIM)
    for s in a:
        if s.t0_ns <= 233 * MS:
            ref.command(s.t0_ns, s.command)
    ref.command(233 * MS, a[2].command.continued(233 * MS - a[2].t0_ns), new)
    for s in a[3:]:
        ref.command(s.t0_ns, s.command)
    t = np.arange(0, 1000 * MS, MS, dtype=np.int64)
    np.testing.assert_allclose(tl.state(t).gamma, ref.state(t).gamma, rtol=0, atol=1e-15)
    np.testing.assert_allclose(tl.state(t).eta, ref.state(t).eta, rtol=0, atol=1e-15)


def test_trajectory_start_rules():
    assert trajectory_start(0, 5 * MS) == (5 * MS, False)          # stamp zero: at arrival
    assert trajectory_start(9 * MS, 5 * MS) == (9 * MS, False)     # future: then
    assert trajectory_start(5 * MS, 5 * MS) == (5 * MS, False)
    assert trajectory_start(2 * MS, 5 * MS) == (5 * MS, True)      # past: at arrival, warn
    assert trajectory_start(-1, 5 * MS) == (5 * MS, True)         # a negative stamp is a past one


@pytest.mark.parametrize("servo,zeta", [(Servo(1.0, 6.0), 0.07), (Servo(0.5, float(OMEGA[0])), 0.07),
                                        (Servo(1.0, float(OMEGA[1])), np.array([0.07, 1.0, 0.07, 0.07, 0.07]))],
                         ids=["ζ_c = 1", "ω_c = ω_1", "ζ_c = 1, ω_c = ω_2, ζ_2 = 1 (fourfold pole)"])
def test_degenerate_servos_follow_a_replaced_quintic_trajectory_exactly(servo, zeta):
    """schedule_trajectory (what servo_node calls) on the modes: a quintic trajectory from a
    running sine, replaced at 0.23 s by a second one; γ within 1e-9 rad and every η within 1e-8
    of its peak of DOP853 (rtol 1e-12) driven by the same splines (scipy BPoly) knot to knot."""
    tl = Timeline(servo, OMEGA, zeta, GIM, initial_command=FlapCommand.sine(0.1, 2.0))
    w = 2 * np.pi * 3.0
    t1 = np.arange(1, 9) * 0.05
    p1, v1, a1 = 0.3 * np.sin(w * t1), 0.3 * w * np.cos(w * t1), -0.3 * w * w * np.sin(w * t1)
    t2 = np.array([0.04, 0.1, 0.2])
    p2, v2, a2 = np.array([0.1, -0.1, 0.05]), np.array([1.0, -0.5, 0.0]), np.array([0.0, 5.0, 0.0])
    s1, s2 = 100 * MS, 230 * MS
    schedule_trajectory(tl, s1, t1, p1, v1, a1, max_angle=1.0, max_scheduled=20)
    schedule_trajectory(tl, s2, t2, p2, v2, a2, max_angle=1.0)
    # the references: the sine's value, rate and acceleration at s1; spline 1's at s2
    g1 = [0.1 * math.sin(2 * np.pi * 2.0 * 0.1), 0.1 * 4 * np.pi * math.cos(2 * np.pi * 2.0 * 0.1),
          -0.1 * (4 * np.pi) ** 2 * math.sin(2 * np.pi * 2.0 * 0.1)]
    k1 = np.concatenate([[0.0], t1])
    b1 = BPoly.from_derivatives(k1, np.column_stack([np.concatenate([[g1[0]], p1]), np.concatenate([[g1[1]], v1]),
                                                     np.concatenate([[g1[2]], a1])]))
    d = 0.13
    g2 = [float(b1(d)), float(b1.derivative()(d)), float(b1.derivative(2)(d))]
    k2 = np.concatenate([[0.0], t2])
    b2 = BPoly.from_derivatives(k2, np.column_stack([np.concatenate([[g2[0]], p2]), np.concatenate([[g2[1]], v2]),
                                                     np.concatenate([[g2[2]], a2])]))

    def gin(t):
        if t < 0.1:
            return 0.1 * math.sin(2 * np.pi * 2.0 * t)
        if t < 0.23:
            return float(b1(t - 0.1))
        return float(b2(min(t - 0.23, k2[-1])))
    n, zc, wc = OMEGA.size, servo.zeta_c, servo.omega_c
    z = np.broadcast_to(np.asarray(zeta, float), (n,))

    def rhs(t, x):
        gdd = wc * wc * (gin(t) - x[0]) - 2 * zc * wc * x[1]
        return np.concatenate([[x[1], gdd], x[2 + n:], -OMEGA ** 2 * x[2:2 + n] - 2 * z * OMEGA * x[2 + n:] + GIM * gdd])
    scale = np.concatenate([[0.5, 5.0], 1e-3 / (1 + OMEGA / 20.0) ** 2, 1e-1 / (1 + OMEGA / 20.0)])
    edges = np.unique(np.concatenate([[0.0], 0.1 + k1[0.1 + k1 < 0.23], 0.23 + k2, [0.6]]))
    x = np.zeros(2 + 2 * n)
    mine, refs = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        tt = np.linspace(a, b, 6)
        sol = solve_ivp(lambda s_, y: rhs(s_, y * scale) / scale, (a, b), x / scale, method="DOP853", rtol=1e-12,
                        atol=1e-14, t_eval=tt)
        y = sol.y * scale[:, None]
        x = y[:, -1]
        refs.append(y[:, :-1])
        st = tl.state(np.round(tt[:-1] * 1e9).astype(np.int64))
        mine.append(np.vstack([st.gamma, st.gamma_dot, st.eta, st.eta_dot]))
    mine, refs = np.hstack(mine), np.hstack(refs)
    assert np.abs(mine[0] - refs[0]).max() <= 1e-9
    peak = np.abs(refs[2:2 + n]).max(axis=1)
    err = np.abs(mine[2:2 + n] - refs[2:2 + n]).max(axis=1)
    assert np.all(err <= 1e-8 * peak), err / peak


def test_schedule_trajectory_rejects_and_leaves_the_timeline_unchanged():
    tl = Timeline(SERVO, OMEGA, 0.07, GIM)
    schedule_trajectory(tl, 100 * MS, [0.1, 0.2], [0.1, 0.2])
    before = tl.segments
    for kw in (dict(time_from_start=[0.1, 0.1], positions=[0.1, 0.2]),
               dict(time_from_start=[0.1, 0.2], positions=[0.1, 2.0]),
               dict(time_from_start=[0.1, 0.2], positions=[0.1, math.nan]),
               dict(time_from_start=[0.1, 0.2, 0.3], positions=[0.1, 0.2, 0.3], max_points=2),
               dict(time_from_start=np.arange(1, 30) * 0.01, positions=np.zeros(29), max_scheduled=10)):
        kw.setdefault("max_angle", 1.0)
        with pytest.raises(InputError):
            schedule_trajectory(tl, 120 * MS, **kw)
        assert tl.segments == before


def test_the_history_bound_never_drops_a_segment_still_to_come():
    """max_segments bounds the segments started by the owner's present; a trajectory's pieces
    scheduled after it are kept besides, on the servo's timeline and on a follower told the
    present by the issue times; as they start, the oldest are dropped again."""
    servo = Timeline(SERVO, E, E, E, max_segments=5)
    for k in range(1, 11):
        servo.command(k * MS, FlapCommand.hold(0.01 * k))
    t = np.arange(1, 41) * 0.01
    pieces_ = trajectory_pieces(t, 0.2 * np.sin(2 * np.pi * t), current_angle=0.1, current_rate=0.0)
    new = servo.schedule(20 * MS, pieces_, now_ns=20 * MS)
    assert len(new) == 41 and servo.segments[-41:] == new
    assert len(servo.segments) == 5 + 40                  # 5 started by now (the new first piece too)
    bounded, free = SegmentFollower(OMEGA, 0.07, GIM, max_segments=5), SegmentFollower(OMEGA, 0.07, GIM)
    for s in published(servo.segments[:5], 10 * MS) + published(new[1:], 20 * MS):
        bounded.follow(s)
        free.follow(s)
    assert len(bounded.timeline.segments) == 45
    tt = np.arange(20 * MS, 500 * MS, MS, dtype=np.int64)
    assert np.array_equal(bounded.timeline.state(tt).eta, free.timeline.state(tt).eta)
    # a later hold, issued once the pieces have started, trims the history back to 5 started
    bounded.follow(ServoSegment(450 * MS, FlapCommand.hold(0.0), SERVO, 0.0, 0.0, issued_ns=450 * MS))
    assert len(bounded.timeline.segments) == 5
    servo.replace(450 * MS, FlapCommand.hold(0.0))
    assert len(servo.segments) == 5


# -- PieceQueue: servo_node's pieces built only shortly before they start ----------------------------
def stream_message(k):
    """A 25 ms horizon of a 3 Hz, 0.3 rad flapping motion (5 quintic points), as bench_trajectory sends."""
    t = np.arange(1, 6) * 0.005
    w, ts = 2 * np.pi * 3.0, k * 0.005 + np.arange(1, 6) * 0.005
    return t, 0.3 * np.sin(w * ts), 0.3 * w * np.cos(w * ts), -0.3 * w * w * np.sin(w * ts)


def test_pieces_built_when_due_equal_the_trajectories_built_at_once():
    """A stream of trajectories 3–7 ms apart (each 6 pieces over 25 ms, replacing the previous
    one's rest), a future-stamped one replaced before it begins, a hold, a sine, the same sine
    again, a new servo and a trajectory through it: the queue, released 10 ms ahead, builds
    about half the segments (most pieces are replaced before they are due), and its timeline equals, bit for bit, the one on which every
    command was applied at once (``schedule_trajectory``, ``replace``, ``sine``, ``change_servo``);
    a wing follower fed the released segments equals one fed the at-once segments, bit for bit —
    until the same sine, which at once starts a segment of the sine continued (rounding after)."""
    rng = np.random.default_rng(7)
    at_once, lazy = Timeline(SERVO, E, E, E), Timeline(SERVO, E, E, E)
    queue = PieceQueue(lazy)
    published_at_once, published_lazy = published(at_once.segments, 0), published(lazy.segments, 0)
    t, k = 100 * MS, 0

    def both(now, once, queued):
        published_at_once.extend(published(once(at_once), now))
        published_lazy.extend(published(queue.release(now, now) + queued(queue), now))

    def tick(now):
        published_lazy.extend(published(queue.release(now + 10 * MS, now), now))

    def trajectory(now, start, points):
        both(now, lambda tl: schedule_trajectory(tl, start, *points, max_angle=1.0, max_scheduled=50, after_ns=now),
             lambda q: q.trajectory(start, *points, now_ns=now, max_angle=1.0, max_scheduled=50))

    end = t + 400 * MS
    while t < end:                                   # the stream, with a 5 ms tick in between
        trajectory(t, t, stream_message(k))
        tick(t)
        k += 1
        t += int(rng.integers(3, 8)) * MS
        tick(t - 2 * MS)
    far = (np.array([0.1, 0.2, 0.3]), np.array([0.2, -0.1, 0.0]))
    trajectory(t, t + 200 * MS, far)                 # stamped 200 ms ahead ...
    assert len(queue.pending) >= 4 + 1               # the last message's rest, then its 4 pieces
    t += 50 * MS
    both(t, lambda tl: [tl.replace(t, FlapCommand.hold(0.2))], lambda q: q.replace(t, FlapCommand.hold(0.2)))
    assert queue.pending == []                       # ... dropped by a hold before it began
    t += 80 * MS
    both(t, lambda tl: [tl.sine(t, 0.2, 2.0)], lambda q: q.sine(t, 0.2, 2.0))
    trajectory(t + 40 * MS, t + 100 * MS, far)       # scheduled ahead of the running sine ...
    t += 60 * MS
    tick(t)
    both(t, lambda tl: [tl.sine(t, 0.2, 2.0)], lambda q: q.sine(t, 0.2, 2.0))      # ... the same sine again:
    assert queue.pending == []          # dropped; at once, the scheduled pieces were replaced by the sine continued
    t_same = t
    t += 30 * MS
    trajectory(t, t, far)
    tick(t)
    t += 150 * MS                                    # mid-trajectory, a pending piece ahead
    assert queue.pending
    both(t, lambda tl: tl.change_servo(t, Servo(0.9, 9.0)), lambda q: q.change_servo(t, Servo(0.9, 9.0)))
    published_lazy.extend(published(queue.release(t + 1000 * MS), t))
    assert len(published_lazy) < 0.6 * len(published_at_once), (len(published_lazy), len(published_at_once))
    grid = np.arange(0, t + 500 * MS, 250_000, dtype=np.int64)
    y_lazy, y_once = lazy.evaluate(grid)[0], at_once.evaluate(grid)[0]
    before = grid < t_same              # from then on the same sine in one segment or in two: to rounding
    assert np.array_equal(y_lazy[:, before], y_once[:, before])
    np.testing.assert_allclose(y_lazy, y_once, rtol=0, atol=1e-14)
    wings = []
    for segs in (published_at_once, published_lazy):
        fol = SegmentFollower(OMEGA, 0.07, GIM)
        for s in segs:
            fol.follow(s)
        assert fol.resynchronised == 0
        wings.append(fol.timeline.evaluate(grid)[0])
    assert np.array_equal(wings[0][:, before], wings[1][:, before])
    peak = np.abs(wings[1]).max(axis=1, keepdims=True)
    assert np.all(np.abs(wings[0] - wings[1]) <= 1e-12 * peak)


def test_a_bad_trajectory_leaves_the_queue_and_the_timeline_unchanged():
    """Every check of ``trajectory`` comes before any change: bad values, velocities that make
    a coefficient beyond MAX_COEFFICIENT, more pieces ahead than max_scheduled (the pending ones
    counted), a start before the present."""
    tl = Timeline(SERVO, E, E, E)
    queue = PieceQueue(tl)
    queue.trajectory(100 * MS, np.arange(1, 9) * 0.05, np.linspace(0.1, 0.4, 8), now_ns=100 * MS)
    queue.release(110 * MS, 100 * MS)
    before, pending = tl.segments, queue.pending
    assert len(before) == 2 and len(pending) == 8
    for kw in (dict(time_from_start=[0.1, 0.1], positions=[0.1, 0.2]),
               dict(time_from_start=[0.1, 0.2], positions=[0.1, math.nan]),
               dict(time_from_start=[0.1, 0.2], positions=[0.1, 0.2], velocities=[0.0, 1e305]),
               dict(time_from_start=[0.1, 0.2, 0.3], positions=[0.1, 0.2, 0.3], max_scheduled=6),  # 3 pending + 4
               dict(time_from_start=[0.1], positions=[0.1], now_ns=400 * MS)):
        kw = dict(dict(now_ns=105 * MS, max_angle=1.0), **kw)
        with pytest.raises(InputError):
            queue.trajectory(300 * MS, **kw)
        assert tl.segments == before and queue.pending == pending
    queue.trajectory(300 * MS, [0.1, 0.2, 0.3], [0.1, 0.2, 0.3], now_ns=105 * MS, max_scheduled=10)
    assert [t0 for t0, _ in queue.pending] == [150 * MS, 200 * MS, 250 * MS] + [300 * MS + k * 100 * MS for k in range(4)]


@pytest.mark.parametrize("servo", [Servo(0.0, 0.01), Servo(1.0, 0.01), Servo(10.0, 0.01), Servo(0.0, 1e4),
                                   Servo(1.0, 1e4), Servo(10.0, 1e4)], ids=str)
def test_a_piece_within_the_coefficient_bound_has_a_finite_exact_segment(servo):
    """The claim behind accepting a trajectory whole and building its pieces later: a quintic with
    every coefficient ±MAX_COEFFICIENT, lasting 1e6 s, followed by a hold, has a finite exact
    segment and state for the extreme servos (ω_c 0.01 and 1e4 rad/s, ζ_c 0, 1, 10)."""
    from efw_ros.core.trajectory import MAX_COEFFICIENT
    for sign in (1.0, -1.0):
        tl = Timeline(servo, OMEGA, 0.07, GIM)
        poly = FlapCommand.polynomial([0.0] + [sign * MAX_COEFFICIENT] * 5)
        segs = tl.schedule(0, [(0, poly), (10 ** 15, FlapCommand.hold(0.0))])
        y, _ = tl.evaluate(np.array([10 ** 14, 10 ** 15 - 1, 10 ** 15, 2 * 10 ** 15], dtype=np.int64))
        assert len(segs) == 2 and np.all(np.isfinite(y))
    with pytest.raises(InputError, match="beyond"):
        trajectory_pieces([1e-9, 2e-9], [0.0, 0.1], [0.0, 1e100], current_angle=0.0, current_rate=0.0)


def test_a_trajectory_at_the_timeline_start_replaces_the_initial_hold():
    """Sim time before /clock: the servo starts at 0 and a trajectory arrives at 0 too. The queue
    takes it, and its first piece replaces the initial hold (as schedule_trajectory at once)."""
    lazy, at_once = Timeline(SERVO, E, E, E), Timeline(SERVO, E, E, E)
    queue = PieceQueue(lazy)
    queue.trajectory(0, [0.1, 0.2], [0.1, 0.2], now_ns=0)
    queue.release(1, 0)
    schedule_trajectory(at_once, 0, [0.1, 0.2], [0.1, 0.2])
    assert [s.t0_ns for s in lazy.segments] == [0]
    queue.release(10 ** 9, 0)
    grid = np.arange(0, 400 * MS, MS, dtype=np.int64)
    assert np.array_equal(lazy.evaluate(grid)[0], at_once.evaluate(grid)[0])
