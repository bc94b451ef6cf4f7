"""Scheduled segments (``Timeline.schedule`` / ``replace`` / ``change_servo``) and the follower's
truncation when a command replaces them (``SegmentFollower``: REPLACED, exact): the follower fed
the servo's published segments, replacement included, equals a timeline chained directly from
the surviving commands (to rounding); bad pieces change nothing."""
import math

import numpy as np
import pytest

from efw_ros.core.errors import InputError
from efw_ros.core.servo import FlapCommand, Servo
from efw_ros.core.timeline import REPLACED, TRUNCATED, SegmentFollower, Timeline
from efw_ros.core.trajectory import trajectory_pieces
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
