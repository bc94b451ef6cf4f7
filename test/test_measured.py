"""JointStateFollower: the modes driven by measured flap-angle samples. The closed form per
interval against DOP853 (rtol 1e-12) of the modes driven by the same Hermite interpolant (built
here with scipy's CubicHermiteSpline), degenerate modes (ζ = 0, ζ = 1, ζ > 1), the rate rule
without velocities, coverage, bad samples, gaps, clock jumps, bounded history; and the
convergence study against the segment-driven closed form of the paper's scenario."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline

from efw_ros.core.errors import InputError
from efw_ros.core.measured import GAP_RESTARTED, JointStateFollower
from efw_ros.core.servo import FlapCommand, Servo
from efw_ros.core.timeline import RESTARTED, STARTED, Timeline

OMEGA = np.array([16.1, 30.0, 50.0, 120.0, 640.0])
ZETA = np.array([0.07, 0.0, 1.0, 2.0, 0.07])
GIM = np.array([0.18, -0.03, 0.02, 0.01, -0.003])


def samples(n=60, jitter=0.3, seed=4):
    """Irregular stamps about 1 ms apart, a flapping angle and its rate."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(np.round(1e6 * (1 + jitter * rng.uniform(-1, 1, n)))).astype(np.int64) + 2_000_000_000
    s = (t - t[0]) * 1e-9
    g = 0.4 * np.sin(2 * np.pi * 9.0 * s) + 0.1 * s
    gd = 0.4 * 2 * np.pi * 9.0 * np.cos(2 * np.pi * 9.0 * s) + 0.1
    return t, g, gd


def integrate_modes(t_ns, g, gd, t_eval_ns):
    """η, η̇ by DOP853 of η'' + 2ζωη' + ω²η = Γγ̈, γ̈ from scipy's Hermite spline, interval by
    interval (γ̈ has kinks at the samples), state rescaled per component."""
    spl = CubicHermiteSpline((t_ns - t_ns[0]) * 1e-9, g, gd)              # seconds from the first sample
    acc = spl.derivative(2)
    n = OMEGA.size
    scale = np.concatenate([np.abs(GIM) * 50 / OMEGA ** 2, np.abs(GIM) * 50 / OMEGA]) + 1e-12

    def rhs(t, z):
        x = z * scale
        return np.concatenate([x[n:], -OMEGA ** 2 * x[:n] - 2 * ZETA * OMEGA * x[n:] + GIM * float(acc(t))]) / scale
    x = np.zeros(2 * n)
    out = np.zeros((2 * n, t_eval_ns.size))
    for k in range(t_ns.size - 1):
        a, b = t_ns[k], t_ns[k + 1]
        sel = (t_eval_ns >= a) & (t_eval_ns < b)
        tt = np.union1d((t_eval_ns[sel] - a) * 1e-9, [(b - a) * 1e-9])
        sol = solve_ivp(lambda s, z, a=a: rhs((a - t_ns[0]) * 1e-9 + s, z), (0.0, (b - a) * 1e-9), x / scale, method="DOP853",
                        rtol=1e-12, atol=1e-14, t_eval=tt)
        y = sol.y * scale[:, None]
        out[:, sel] = y[:, :-1] if tt.size > sel.sum() else y
        x = y[:, -1]
    last = t_eval_ns == t_ns[-1]
    out[:, last] = x[:, None]
    return out, spl


def test_hermite_driven_modes_vs_integrator():
    t, g, gd = samples()
    f = JointStateFollower(OMEGA, ZETA, GIM)
    events = [f.add(int(a), float(b), float(c)) for a, b, c in zip(t, g, gd)]
    assert events[0] == (STARTED,) and all(e == () for e in events[1:])
    assert (f.start_ns, f.end_ns) == (int(t[0]), int(t[-1]))
    te = np.linspace(t[0], t[-1], 700).round().astype(np.int64)
    ref, spl = integrate_modes(t, g, gd, te)
    st = f.state(te)
    n = OMEGA.size
    for row, mine in enumerate(np.vstack([st.eta, st.eta_dot])):
        assert np.abs(mine - ref[row]).max() <= 1e-9 * np.abs(ref[row]).max(), row
    s = (te - t[0]) * 1e-9
    assert np.abs(st.gamma - spl(s)).max() < 1e-14 and np.abs(st.gamma_dot - spl(s, 1)).max() < 1e-11
    assert np.abs(st.gamma_ddot - spl(s, 2)).max() < 1e-7 * np.abs(spl(s, 2)).max()
    one = f.state(int(te[123]))
    assert one.gamma == pytest.approx(st.gamma[123], abs=1e-15)
    assert np.allclose(one.eta, st.eta[:, 123], rtol=1e-13, atol=1e-18) and one.eta.shape == (n,)


def test_without_velocities_the_three_point_rule():
    """γ̇_k = the slope at t_k of the quadratic through samples k−1, k, k+1 (first and last of a
    run: through their three neighbours), one sample of lag; then the same Hermite closed form."""
    t, g, _ = samples(n=30, seed=9)
    f = JointStateFollower(OMEGA, ZETA, GIM)
    ends = []
    for a, b in zip(t, g):
        f.add(int(a), float(b))
        ends.append(f.end_ns)
    # interval k ends at t[k+1] once sample k+2 is in
    assert ends[:2] == [None, None] and ends[2:] == [int(x) for x in t[1:-1]]
    s = t * 1e-9
    rates = np.empty(t.size)
    for k in range(t.size):
        i = min(max(k - 1, 0), t.size - 3)
        c = np.polyfit(s[i:i + 3] - s[k], g[i:i + 3], 2)
        rates[k] = c[1]
    te = np.linspace(t[0], t[-2], 300).round().astype(np.int64)
    ref, spl = integrate_modes(t[:-1], g[:-1], rates[:-1], te)
    st = f.state(te)
    assert np.abs(st.gamma_dot - spl((te - t[0]) * 1e-9, 1)).max() < 1e-9
    for row, mine in enumerate(np.vstack([st.eta, st.eta_dot])):
        assert np.abs(mine - ref[row]).max() <= 1e-9 * np.abs(ref[row]).max(), row


def test_coverage_never_extrapolates():
    t, g, gd = samples(n=5)
    f = JointStateFollower(OMEGA, ZETA, GIM)
    assert f.state(int(t[0])) is None and f.start_ns is None
    for a, b, c in zip(t, g, gd):
        f.add(int(a), float(b), float(c))
    assert f.state(int(t[0]) - 1) is None and f.state(int(t[-1]) + 1) is None
    assert f.state(int(t[-1])) is not None and f.covers(int(t[2])) and not f.covers(int(t[-1]) + 1)
    with pytest.raises(InputError) as exc:
        f.state(np.array([t[1], t[-1] + 1]))
    assert exc.value.field == "t_ns"


@pytest.mark.parametrize("sample, field", [((math.nan, 0.0), "gamma"), ((0.1, math.inf), "gamma_dot"),
                                           (("x", 0.0), "gamma")])
def test_bad_samples_change_nothing(sample, field):
    t, g, gd = samples(n=6)
    f = JointStateFollower(OMEGA, ZETA, GIM)
    for a, b, c in zip(t, g, gd):
        f.add(int(a), float(b), float(c))
    te = np.linspace(t[0], t[-1], 20).round().astype(np.int64)
    before = f.state(te)
    bad = [(int(t[-1]) + 1_000_000,) + sample, (int(t[-1]), 0.1, 0.0), (int(t[-3]), 0.1, 0.0)]
    for args, fld in zip(bad, (field, "t_ns", "t_ns")):                 # bad value, duplicate, older stamp
        with pytest.raises(InputError) as exc:
            f.add(*args)
        assert exc.value.field == fld
    with pytest.raises(InputError):
        f.add(1.5e9, 0.1)
    after = f.state(te)
    assert f.end_ns == int(t[-1]) and np.array_equal(before.eta, after.eta) and np.array_equal(before.gamma, after.gamma)
    assert f.add(int(t[-1]) + 1_000_000, 0.0, 0.0) == ()                # and it goes on


def test_gap_restarts_the_modes_at_rest():
    t, g, gd = samples(n=8)
    f = JointStateFollower(OMEGA, ZETA, GIM, max_sample_gap_ns=50_000_000)
    for a, b, c in zip(t, g, gd):
        f.add(int(a), float(b), float(c))
    end1 = f.end_ns
    t2 = int(t[-1]) + 50_000_001
    assert f.add(t2, 0.2, 0.0) == (GAP_RESTARTED,) and f.restarts == 1
    assert f.add(t2 + 1_000_000, 0.25, 1.0) == ()
    assert f.state(end1 + 1) is None                                   # the gap is not covered
    s = f.state(t2)
    assert s.gamma == 0.2 and np.all(s.eta == 0.0) and np.all(s.eta_dot == 0.0)
    assert f.state(end1) is not None                                   # the old run is kept


def test_gap_completes_a_run_without_velocities():
    """The last interval before a gap gets its end rate from the last three samples."""
    t, g, _ = samples(n=6)
    f = JointStateFollower(OMEGA, ZETA, GIM)
    for a, b in zip(t, g):
        f.add(int(a), float(b))
    assert f.end_ns == int(t[-2])
    f.add(int(t[-1]) + 200_000_000, 0.0)
    assert f.end_ns == int(t[-1])
    s = t[-3:] * 1e-9
    slope = np.polyfit(s - s[-1], g[-3:], 2)[1]
    assert f.state(int(t[-1])).gamma_dot == pytest.approx(slope, rel=1e-9)


def test_clock_jump_back_and_bounded_history():
    t, g, gd = samples(n=12)
    f = JointStateFollower(OMEGA, ZETA, GIM, max_intervals=4)
    for a, b, c in zip(t, g, gd):
        f.add(int(a), float(b), float(c))
    assert f.start_ns == int(t[-5]) and f.state(int(t[-6])) is None
    with pytest.raises(InputError):
        f.add(int(t[-4]), 0.0, 0.0)                                      # within the kept history: rejected
    assert f.add(int(t[0]), 0.1, 0.0) == (RESTARTED,)                   # older than it: a fresh start
    assert f.start_ns is None and f.add(int(t[0]) + 1_000_000, 0.1, 0.0) == ()
    assert np.all(f.state(int(t[0])).eta == 0.0)


@pytest.mark.parametrize("kwargs, field", [(dict(max_sample_gap_ns=0), "max_sample_gap_ns"),
                                           (dict(max_sample_gap_ns=0.1), "max_sample_gap_ns"),
                                           (dict(max_intervals=0), "max_intervals"), (dict(gim=[0.1]), "gim")])
def test_bad_construction(kwargs, field):
    args = dict(omega=OMEGA, zeta=ZETA, gim=GIM)
    args.update(kwargs)
    with pytest.raises(InputError) as exc:
        JointStateFollower(**args)
    assert exc.value.field == field


@pytest.fixture(scope="module")
def paper_wing():
    """The paper's wing (config/rrs_wing.yaml, FE, 10 modes) with ζ_r = 0.07, and the exact
    segment-driven response of the paper's scenario (Table 3)."""
    from efw_ros.core.fem import solve_modes
    from efw_ros.core.resources import installed_config
    from efw_ros.core.wing_config import load_wing_config
    model = solve_modes(load_wing_config(installed_config("rrs_wing.yaml")), n_modes=10).with_damping(0.07)
    tl = Timeline.from_model(model, Servo(0.5, 6.0), initial_command=FlapCommand.sine(math.radians(30), 1.0))
    tl.command(4_200_000_000, FlapCommand.hold(math.radians(5)))
    return model, tl


@pytest.mark.parametrize("with_rates", [True, False], ids=["gamma and rate", "gamma only"])
def test_convergence_against_the_segment_driven_closed_form(paper_wing, with_rates):
    """Samples of the exact servo response (0–10 s) at 100, 200, 400, 1000 Hz: the elastic
    displacement w = Σ η_r φ_r at every node of the FE model, at the 100 Hz cloud stamps, against
    the segment-driven closed form. Error / peak |w| falls at least like h² (observed: h⁴ with
    rates, h² without) and is within 2e-3 at 200 Hz (observed 1.2e-8 and 5.2e-4)."""
    model, tl = paper_wing
    stamps = np.arange(0, 10_000_000_000, 10_000_000)
    exact = model.shapes.T @ tl.state(stamps).eta
    peak = np.abs(exact).max()
    rates = np.array([100, 200, 400, 1000])
    errors = []
    for rate in rates:
        h = 1_000_000_000 // int(rate)
        ts = np.arange(0, 10_000_000_000 + 3 * h, h)
        s = tl.state(ts)
        f = JointStateFollower.from_model(model, max_intervals=20_000)
        for k in range(ts.size):
            f.add(int(ts[k]), float(s.gamma[k]), float(s.gamma_dot[k]) if with_rates else None)
        errors.append(np.abs(model.shapes.T @ f.state(stamps).eta - exact).max() / peak)
    orders = np.diff(np.log(errors)) / np.diff(np.log(1.0 / rates))
    assert np.all(orders >= 1.9), (errors, orders)
    assert errors[1] <= 2e-3, errors
