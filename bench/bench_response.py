"""Speed of the exact closed form (efw_ros.core.timeline / response / kinematics).

1. The paper's scenario (Table 1–3, 10 modes) at 10,000 instants over 0–10 s: closed form
   (building the two segments + evaluating) against scipy's DOP853 at rtol 1e-12 of the same ODE,
   in one run, with the accuracy both reach against each other.
2. One instant for 10 modes x 416 nodes including the kinematics (Timeline.state, Eq. 61 z_E,
   Eq. 62 positions in the REP 103 frame): the per-message path of wing_node.
3. Chaining a segment (Timeline.command), 10 modes: streams of commands 1 ms apart like a
   streaming controller (holds at random angles; 2 Hz sines of random amplitude, phase, offset:
   the cached plan is reused) and sines of a new random frequency each (a new plan each), for the
   paper servo and a critically damped one (ζ_c = 1: every mode in cluster blocks).

Run: .venv/bin/python bench/bench_response.py
"""
import math
import sys
import time
import timeit
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from efw_ros.core import response  # noqa: E402
from efw_ros.core.kinematics import deformed_positions, elastic_displacement  # noqa: E402
from efw_ros.core.servo import FlapCommand, Servo  # noqa: E402
from efw_ros.core.timeline import Timeline  # noqa: E402

F_HZ = np.array([2.56, 6.81, 16.57, 27.11, 44.33, 57.50, 59.24, 68.65, 71.97, 102.52])
GIM = np.array([0.1837, -0.0334, -0.0178, 0.0092, 0.0064, 0.0000, 0.0007, 0.0027, -0.0011, -0.0032])
OMEGA = 2 * math.pi * F_HZ
ZC, WC, ZR = 0.5, 6.0, 0.07
SINE = FlapCommand.sine(math.radians(30), 1.0)
HOLD = FlapCommand.hold(math.radians(5))
N = OMEGA.size


def closed_form(t_ns):
    tl = Timeline(Servo(ZC, WC), OMEGA, ZR, GIM, initial_command=SINE)
    tl.command(4_200_000_000, HOLD)
    return tl.evaluate(t_ns)[0]


def integrated(t, scaled=False):
    """DOP853 rtol 1e-12 of the same ODE, chained at 4.2 s. ``scaled``: each state component
    divided by its magnitude (from a coarse rtol 1e-7 pass, not timed) so that the error control
    resolves the small high modes too: the form the tests use, reaching ~1e-11."""
    def rhs(tt, x, gin):
        gdd = WC * WC * (gin(tt) - x[0]) - 2 * ZC * WC * x[1]
        return np.concatenate([[x[1], gdd], x[2 + N:], -OMEGA ** 2 * x[2:2 + N] - 2 * ZR * OMEGA * x[2 + N:] + GIM * gdd])
    scale = np.ones(2 + 2 * N)
    if scaled:
        c1 = solve_ivp(rhs, (0.0, 4.2), np.zeros(2 + 2 * N), method="DOP853", rtol=1e-7, atol=1e-14,
                       args=(lambda tt: SINE.angle(tt),))
        c2 = solve_ivp(rhs, (4.2, t[-1]), c1.y[:, -1], method="DOP853", rtol=1e-7, atol=1e-14,
                       args=(lambda tt: HOLD.offset,))
        scale = np.maximum(np.abs(np.hstack([c1.y, c2.y])).max(axis=1), 1e-300)
    f = lambda tt, z, gin: rhs(tt, z * scale, gin) / scale  # noqa: E731
    a, b = t[t < 4.2], t[t >= 4.2]
    kw = dict(method="DOP853", rtol=1e-12, atol=1e-15 if not scaled else 1e-14)
    t0 = time.perf_counter()
    s1 = solve_ivp(f, (0.0, 4.2), np.zeros(2 + 2 * N), t_eval=np.append(a, 4.2), args=(lambda tt: SINE.angle(tt),), **kw)
    s2 = solve_ivp(f, (4.2, t[-1]), s1.y[:, -1], t_eval=b, args=(lambda tt: HOLD.offset,), **kw)
    elapsed = time.perf_counter() - t0
    return np.hstack([s1.y[:, :-1], s2.y]) * scale[:, None], s1.nfev + s2.nfev, elapsed


def rel_diff(y, yi):
    mine = np.vstack([y[:2], y[3:]])
    scale = np.abs(yi).max(axis=1)
    ok = scale > 0
    return (np.abs(mine - yi).max(axis=1)[ok] / scale[ok]).max()


def main():
    t_ns = np.linspace(0, 10_000_000_000, 10_000).round().astype(np.int64)
    t = t_ns * 1e-9
    rows = []
    for _ in range(3):      # interleaved rounds: the machine may be shared
        t_cf = min(timeit.repeat(lambda: closed_form(t_ns), number=1, repeat=7))
        yi, nfev, t_iv = integrated(t)
        ys, nfev_s, t_ivs = integrated(t, scaled=True)
        rows.append((t_cf, t_iv, t_ivs))
    y = closed_form(t_ns)
    t_cf, t_iv, t_ivs = (float(np.median(c)) for c in zip(*rows))
    r1 = np.median([b / a for a, b, _ in rows])
    r2 = np.median([c / a for a, _, c in rows])
    print("1. paper scenario, 10 modes x 10,000 instants (0-10 s, glide at 4.2 s); medians of 3 rounds")
    print(f"   closed form (2 segments built + evaluated):    {t_cf * 1e3:8.2f} ms")
    print(f"   solve_ivp DOP853 rtol 1e-12:                  {t_iv * 1e3:8.1f} ms ({nfev} rhs calls), "
          f"closed form / it: {rel_diff(y, yi):.1e}")
    print(f"   solve_ivp DOP853 rtol 1e-12, scaled state:    {t_ivs * 1e3:8.1f} ms ({nfev_s} rhs calls), "
          f"closed form / it: {rel_diff(y, ys):.1e}")
    print(f"   speed-up: {r1:.0f}x (plain), {r2:.0f}x (scaled: equal accuracy)")
    print("      (accuracy: max over γ, γ̇, η_r, η̇_r of max|difference| / max|value|)")

    # 2. one instant, 10 modes x 416 nodes (26 x 16 grid like the 25 x 15-element wing)
    rng = np.random.default_rng(0)
    xs, ys = np.meshgrid(np.linspace(0, 0.3, 16), np.linspace(0, 0.5, 26))
    nodes = np.column_stack([xs.ravel(), ys.ravel()])
    shapes = rng.normal(size=(N, nodes.shape[0]))
    tl = Timeline(Servo(ZC, WC), OMEGA, ZR, GIM, initial_command=SINE)
    tl.command(4_200_000_000, HOLD)
    t_query = 5_123_456_789

    def one_instant():
        s = tl.state(t_query)
        w = elastic_displacement(shapes, s.eta)
        return deformed_positions(nodes, w, s.gamma)

    assert one_instant().shape == (416, 3)
    n = 20000
    best = min(timeit.repeat(one_instant, number=n, repeat=5)) / n
    st = min(timeit.repeat(lambda: tl.state(t_query), number=n, repeat=5)) / n
    print("2. one instant, 10 modes x 416 nodes, state + z_E (Eq. 61) + positions (Eq. 62, REP 103)")
    print(f"   {best * 1e6:.1f} µs per instant (of which Timeline.state {st * 1e6:.1f} µs)")
    segment_building()


def segment_stream(servo, kind, n):
    """Seconds per Timeline.command for ``n`` commands 1 ms apart (after one warm-up command), from
    an empty plan cache."""
    response._PLANS.clear()
    rng = np.random.default_rng(1)
    tl = Timeline(servo, OMEGA, ZR, GIM, initial_command=FlapCommand.sine(0.3, 2.0), max_segments=64)
    if kind == "hold":
        cmds = [FlapCommand.hold(float(rng.uniform(-0.5, 0.5))) for _ in range(n + 1)]
    elif kind == "sine":
        cmds = [FlapCommand.sine(float(rng.uniform(0, 0.4)), 2.0, offset=float(rng.uniform(-0.3, 0.3)),
                                 phase=float(rng.uniform(-3, 3))) for _ in range(n + 1)]
    else:
        cmds = [FlapCommand.sine(float(rng.uniform(0, 0.4)), float(rng.uniform(0.1, 10.0))) for _ in range(n + 1)]
    tl.command(1_000_000, cmds[0])
    t0 = time.perf_counter()
    for k, c in enumerate(cmds[1:], 2):
        tl.command(k * 1_000_000, c)
    return (time.perf_counter() - t0) / n


def segment_building():
    print("3. chaining a segment (Timeline.command), 10 modes, commands 1 ms apart; medians of 3 rounds")
    print(f"   (plan cache: {response.PLAN_CACHE_SIZE} entries, least recently used dropped)")
    for name, servo in (("paper servo ζ_c=0.5", Servo(ZC, WC)), ("ζ_c=1 (cluster blocks)", Servo(1.0, WC))):
        for kind, label, n in (("hold", "holds, random angles", 400), ("sine", "2 Hz sines, random a/φ/offset", 400),
                               ("newfreq", "sines, new frequency each", 60)):
            t = float(np.median([segment_stream(servo, kind, n) for _ in range(3)]))
            print(f"   {name:24s} {label:32s} {t * 1e6:8.1f} µs")


if __name__ == "__main__":
    main()
