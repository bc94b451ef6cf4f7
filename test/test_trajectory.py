"""Trajectories as polynomial pieces (ros2_control joint_trajectory_controller's interpolation):
the pieces against independent splines (numpy interp, scipy CubicHermiteSpline, BPoly), the
first piece from the current state, validation, and the servo + modes chained through every
piece against a DOP853 integration driven by the same spline."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import BPoly, CubicHermiteSpline

from efw_ros.core.errors import InputError
from efw_ros.core.servo import FlapCommand, Servo
from efw_ros.core.timeline import Timeline
from efw_ros.core.trajectory import trajectory_pieces

T = np.array([0.02, 0.045, 0.06, 0.1, 0.13])
P = np.array([0.1, 0.3, 0.25, -0.2, 0.0])
V = np.array([2.0, 1.0, -3.0, -1.0, 0.5])
A = np.array([0.0, -40.0, -20.0, 60.0, 0.0])
CUR = dict(current_angle=-0.05, current_rate=1.5, current_acceleration=10.0)


def sample(pieces, t):
    """γ_in, its rate and acceleration at trajectory times t [s] from the pieces."""
    starts = np.array([o for o, _ in pieces]) * 1e-9
    out = np.zeros((3, t.size))
    for i, tt in enumerate(t):
        k = np.searchsorted(starts, tt, side="right") - 1
        c = pieces[k][1]
        tau = tt - starts[k]
        out[:, i] = c.angle(tau), c.rate(tau), c.acceleration(tau)
    return out


@pytest.mark.parametrize("kind", ["linear", "cubic", "quintic"])
def test_pieces_are_the_jtc_splines(kind):
    vel = None if kind == "linear" else V
    acc = A if kind == "quintic" else None
    pieces = trajectory_pieces(T, P, vel, acc, **CUR)
    assert [o for o, _ in pieces] == [0, 20_000_000, 45_000_000, 60_000_000, 100_000_000, 130_000_000]
    assert pieces[-1][1] == FlapCommand.hold(0.0)
    degree = {"linear": 1, "cubic": 3, "quintic": 5}[kind]
    assert all(c.degree <= degree for _, c in pieces)
    knots = np.concatenate([[0.0], T])
    t = np.linspace(0, 0.13 - 1e-9, 400)
    got = sample(pieces, t)
    if kind == "linear":
        ref = np.interp(t, knots, np.concatenate([[CUR["current_angle"]], P]))
        assert np.abs(got[0] - ref).max() < 1e-15
    elif kind == "cubic":
        spl = CubicHermiteSpline(knots, np.concatenate([[CUR["current_angle"]], P]),
                                 np.concatenate([[CUR["current_rate"]], V]))
        assert np.abs(got[0] - spl(t)).max() < 1e-14 and np.abs(got[1] - spl(t, 1)).max() < 1e-11
    else:
        y = np.column_stack([np.concatenate([[CUR[k]], d]) for k, d in
                             (("current_angle", P), ("current_rate", V), ("current_acceleration", A))])
        spl = BPoly.from_derivatives(knots, y)
        for order in range(3):
            assert np.abs(got[order] - spl(t, order)).max() < 1e-12 * max(1.0, np.abs(spl(t, order)).max())
    # after the last point: the last position held
    assert sample(pieces, np.array([0.13, 5.0]))[0].tolist() == [0.0, 0.0]


def test_first_piece_rules():
    # a first point at time_from_start 0: no piece from the current state (a step)
    p = trajectory_pieces([0.0, 0.01], [0.2, 0.3], **CUR)
    assert [o for o, _ in p] == [0, 10_000_000] and p[0][1].angle(0.0) == 0.2
    # quintic points but no current acceleration: the first piece is the cubic from (value, rate)
    p = trajectory_pieces([0.01, 0.02], [0.2, 0.3], [1.0, 0.0], [0.0, 0.0], current_angle=0.0, current_rate=2.0)
    assert p[0][1].degree == 3 and p[0][1].rate(0.0) == 2.0 and p[1][1].degree <= 5
    # positions only: the first piece is the line from the current value (the rate is not used)
    p = trajectory_pieces([0.01], [0.2], current_angle=0.1, current_rate=5.0)
    assert p[0][1] == FlapCommand.polynomial([0.1, 10.0]) and p[1] == (10_000_000, FlapCommand.hold(0.2))
    # a single point at 0: hold it
    assert trajectory_pieces([0.0], [0.4], current_angle=0.0, current_rate=0.0) == [(0, FlapCommand.hold(0.4))]


@pytest.mark.parametrize("kwargs, field", [
    (dict(time_from_start=[0.01, 0.01]), "time_from_start[1]"),
    (dict(time_from_start=[0.02, 0.01]), "time_from_start[1]"),
    (dict(time_from_start=[-0.01, 0.01]), "time_from_start[0]"),
    (dict(time_from_start=[0.01, math.nan]), "time_from_start[1]"),
    (dict(time_from_start=[0.01, 0.010000000_1]), "time_from_start[1]"),          # equal after rounding to ns
    (dict(positions=[0.1]), "positions"),
    (dict(positions=[0.1, math.inf]), "positions[1]"),
    (dict(positions=[0.1, 2.0]), "positions[1]"),                                 # beyond max_angle
    (dict(velocities=[1.0]), "velocities"),
    (dict(velocities=[1.0, math.nan]), "velocities[1]"),
    (dict(accelerations=[0.0, 0.0]), "accelerations"),                            # without velocities
    (dict(current_angle=math.nan), "current_angle"),
    (dict(current_rate="fast"), "current_rate"),
    (dict(max_points=1), "positions"),
    (dict(time_from_start=[], positions=[]), "positions"),
    (dict(positions=3.0), "positions"),
])
def test_bad_trajectories_name_the_field(kwargs, field):
    args = dict(time_from_start=[0.01, 0.02], positions=[0.1, 0.2], current_angle=0.0, current_rate=0.0,
                max_angle=1.5)
    args.update(kwargs)
    with pytest.raises(InputError) as exc:
        trajectory_pieces(**args)
    assert exc.value.field == field


F_HZ = np.array([2.56, 6.81, 16.57, 27.11, 44.33, 57.50, 59.24, 68.65, 71.97, 102.52])
GIM = np.array([0.1837, -0.0334, -0.0178, 0.0092, 0.0064, 0.0000, 0.0007, 0.0027, -0.0011, -0.0032])
OMEGA = 2 * math.pi * F_HZ


@pytest.mark.parametrize("kind", ["linear", "cubic", "quintic"])
@pytest.mark.parametrize("servo", [Servo(0.5, 6.0), Servo(1.0, 6.0)], ids=["paper servo", "critical servo"])
def test_servo_and_modes_follow_the_spline_exactly(kind, servo):
    """A 5 ms flapping trajectory (8 Hz, 0.4 rad, 40 points) started from a running hold: γ within
    1e-9 rad and every η within 1e-8 of its peak of DOP853 (rtol 1e-12) driven by the same spline
    (numpy / scipy, not the pieces), integrated knot to knot."""
    t = np.arange(1, 41) * 5e-3
    w = 2 * np.pi * 8.0
    pos, vel, acc = 0.4 * np.sin(w * t), 0.4 * w * np.cos(w * t), -0.4 * w * w * np.sin(w * t)
    vel_k = None if kind == "linear" else vel
    acc_k = acc if kind == "quintic" else None
    n = OMEGA.size
    t0 = 1_000_000_000
    tl = Timeline(servo, OMEGA, 0.07, GIM, initial_command=FlapCommand.hold(0.05), gamma0=-0.02)
    s0 = tl.state(t0)
    pieces = trajectory_pieces(t, pos, vel_k, acc_k, current_angle=0.05, current_rate=0.0,
                               current_acceleration=0.0 if kind == "quintic" else None, max_angle=1.0)
    for off, cmd in pieces:
        tl.command(t0 + off, cmd)
    knots = np.concatenate([[0.0], t])
    if kind == "linear":
        def gin(tt):
            return np.interp(tt, knots, np.concatenate([[0.05], pos]))
    elif kind == "cubic":
        gin = CubicHermiteSpline(knots, np.concatenate([[0.05], pos]), np.concatenate([[0.0], vel]))
    else:
        gin = BPoly.from_derivatives(knots, np.column_stack([np.concatenate([[0.05], pos]),
                                                            np.concatenate([[0.0], vel]),
                                                            np.concatenate([[0.0], acc])]))
    zc, wc = servo.zeta_c, servo.omega_c

    def rhs(tt, x):
        g_in = float(gin(min(tt, t[-1]))) if tt <= t[-1] else pos[-1]
        gdd = wc * wc * (g_in - x[0]) - 2 * zc * wc * x[1]
        return np.concatenate([[x[1], gdd], x[2 + n:], -OMEGA ** 2 * x[2:2 + n] - 0.14 * OMEGA * x[2 + n:] + GIM * gdd])
    x = np.concatenate([[s0.gamma, s0.gamma_dot], s0.eta, s0.eta_dot])
    scale = np.concatenate([[0.5, 5.0], np.full(n, 1e-3), np.full(n, 1e-1)]) * np.concatenate(
        [[1, 1], 1.0 / (1 + OMEGA / 20.0) ** 2, 1.0 / (1 + OMEGA / 20.0)])
    edges = np.concatenate([knots, [0.3]])
    mine, refs = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        tt = np.linspace(a, b, 6)
        sol = solve_ivp(lambda s, z: rhs(s, z * scale) / scale, (a, b), x / scale, method="DOP853", rtol=1e-12,
                        atol=1e-14, t_eval=tt)
        y = sol.y * scale[:, None]
        x = y[:, -1]
        refs.append(y[:, :-1])
        st = tl.state(t0 + np.round(tt[:-1] * 1e9).astype(np.int64))
        mine.append(np.vstack([st.gamma, st.gamma_dot, st.eta, st.eta_dot]))
    mine, refs = np.hstack(mine), np.hstack(refs)
    assert np.abs(mine[0] - refs[0]).max() <= 1e-9                                  # γ [rad]
    eta_err = np.abs(mine[2:2 + n] - refs[2:2 + n]).max(axis=1)
    peak = np.abs(refs[2:2 + n]).max(axis=1)
    ok = peak > 0
    assert np.all(eta_err[ok] <= 1e-8 * peak[ok]), eta_err / np.maximum(peak, 1e-300)
    assert np.all(mine[2 + 5] == 0.0)                                               # Γ_6 = 0
