"""Speed of the exact closed form (efw_ros.core.timeline / response / measured / kinematics).

1. The paper's scenario (Table 1–3, 10 modes) at 10,000 instants over 0–10 s: closed form
   (building the two segments + evaluating) against scipy's DOP853 at rtol 1e-12 of the same ODE,
   in one run, with the accuracy both reach against each other.
2. One instant for 10 modes x 416 nodes including the kinematics (Timeline.state, Eq. 61 z_E,
   Eq. 62 positions in the REP 103 frame): the per-message path of wing_node.
3. Chaining, 10 modes, median and p99 per command (Timeline.command; commands 1 ms apart, like a
   streaming controller; the calling thread's CPU time, and the wall-clock median), this code
   against the code before the engine rewrite (``--old-rev``, default the branch point, extracted
   with ``git archive`` and run in a separate process, rounds interleaved): holds, same-frequency
   sines, a new frequency every command, with the paper servo, ζ_c = 1 (repeated servo poles) and
   ω_c = ω_1, ζ_c = ζ_r (a mode pole on a servo pole); the polynomial pieces (linear/cubic/
   quintic, 5 ms); the joint-state interval step at 1 kHz samples (JointStateFollower.add); one
   instant (Timeline.state) for the per-tick cost; 10,000 instants (Timeline.evaluate).

Run: .venv/bin/python bench/bench_response.py [--old-rev REV | --no-old] [--rounds 3]
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tarfile
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
#: the main branch's commit before the closed-form engine rewrite (the "old" column)
OLD_REV = "2c0f5ff"

F_HZ = np.array([2.56, 6.81, 16.57, 27.11, 44.33, 57.50, 59.24, 68.65, 71.97, 102.52])
GIM = np.array([0.1837, -0.0334, -0.0178, 0.0092, 0.0064, 0.0000, 0.0007, 0.0027, -0.0011, -0.0032])
OMEGA = 2 * math.pi * F_HZ
ZC, WC, ZR = 0.5, 6.0, 0.07
N = OMEGA.size

#: (label, servo (ζ_c, ω_c), kind, commands)
SERVOS = {"paper servo": (ZC, WC), "ζ_c = 1": (1.0, WC), "ω_c = ω_1, ζ_c = ζ_r": (ZR, float(OMEGA[0]))}
CASES = [(s, kind) for s in SERVOS for kind in ("hold", "sine", "new frequency")] + \
        [("paper servo", k) for k in ("linear pieces", "cubic pieces", "quintic pieces")] + \
        [("ζ_c = 1", "quintic pieces")] + \
        [("paper servo", "joint-state step, rates"), ("paper servo", "joint-state step, no rates"),
         ("paper servo", "one instant (state)"), ("ζ_c = 1", "one instant (state)"),
         ("paper servo", "paper scenario, 10,000 instants (evaluate)"),
         ("ζ_c = 1", "paper scenario, 10,000 instants (evaluate)")]


def _core(module: str, *names):
    """``names`` from efw_ros.core.<module> (this tree) or efw_ros.<module> (the flat layout of the
    old revision the benchmark compares with)."""
    import importlib
    try:
        mod = importlib.import_module(f"efw_ros.core.{module}")
    except ModuleNotFoundError:
        mod = importlib.import_module(f"efw_ros.{module}")
    return tuple(getattr(mod, n) for n in names)


# -- the worker: runs in a subprocess against whichever efw_ros is on sys.path -------------------------
def _commands(kind, rng, n):
    FlapCommand, = _core("servo", "FlapCommand")
    if kind == "hold":
        return [FlapCommand.hold(float(rng.uniform(-0.5, 0.5))) for _ in range(n)]
    if kind == "sine":
        return [FlapCommand.sine(float(rng.uniform(0, 0.4)), 2.0, offset=float(rng.uniform(-0.3, 0.3)),
                                 phase=float(rng.uniform(-3, 3))) for _ in range(n)]
    if kind == "new frequency":
        return [FlapCommand.sine(float(rng.uniform(0, 0.4)), float(rng.uniform(0.1, 10.0))) for _ in range(n)]
    if not hasattr(FlapCommand, "polynomial"):
        return None
    trajectory_pieces, = _core("trajectory", "trajectory_pieces")
    t = np.arange(1, n + 1) * 5e-3
    w = 2 * np.pi * 8.0
    pos, vel, acc = 0.4 * np.sin(w * t), 0.4 * w * np.cos(w * t), -0.4 * w * w * np.sin(w * t)
    v = None if kind.startswith("linear") else vel
    a = acc if kind.startswith("quintic") else None
    pieces = trajectory_pieces(t, pos, v, a, current_angle=0.0, current_rate=0.0, current_acceleration=0.0,
                               max_points=n + 1)
    return [c for _, c in pieces[1:-1]]


def _worker(rounds_out):
    Servo, = _core("servo", "Servo")
    Timeline, = _core("timeline", "Timeline")
    rng = np.random.default_rng(1)
    out = {}
    for label, kind in CASES:
        zc, wc = SERVOS[label]
        key = f"{label} | {kind}"
        if kind.startswith("joint-state"):
            try:
                JointStateFollower, = _core("measured", "JointStateFollower")
            except ImportError:
                continue
            f = JointStateFollower(OMEGA, ZR, GIM, max_intervals=64)
            ts = np.arange(1, 1002) * 1_000_000
            g = 0.5 * np.sin(2 * np.pi * 3.0 * ts * 1e-9)
            gd = 0.5 * 2 * np.pi * 3.0 * np.cos(2 * np.pi * 3.0 * ts * 1e-9)
            rates = kind.endswith(", rates")
            times = []
            for k in range(ts.size):
                c0, t0 = time.thread_time(), time.perf_counter()
                f.add(int(ts[k]), float(g[k]), float(gd[k]) if rates else None)
                times.append((time.perf_counter() - t0, time.thread_time() - c0))
            out[key] = times[5:]
            continue
        servo = Servo(zc, wc)
        FlapCommand, = _core("servo", "FlapCommand")
        tl = Timeline(servo, OMEGA, ZR, GIM, initial_command=FlapCommand.sine(0.3, 2.0), max_segments=64)
        if kind.startswith("paper scenario"):
            tl = Timeline(servo, OMEGA, ZR, GIM, initial_command=FlapCommand.sine(math.radians(30), 1.0))
            tl.command(4_200_000_000, FlapCommand.hold(math.radians(5)))
            t_all = np.linspace(0, 10_000_000_000, 10_000).round().astype(np.int64)
            times = []
            for _ in range(9):
                c0, t0 = time.thread_time(), time.perf_counter()
                tl.evaluate(t_all)
                times.append((time.perf_counter() - t0, time.thread_time() - c0))
            out[key] = times
            continue
        if kind.startswith("one instant"):
            tl.command(1_000_000, FlapCommand.hold(0.1))
            n = 4000
            q = [int(x) for x in rng.integers(1_000_001, 900_000_000, n)]
            times = []
            for t in q:
                c0, t0 = time.thread_time(), time.perf_counter()
                tl.state(t)
                times.append((time.perf_counter() - t0, time.thread_time() - c0))
            out[key] = times
            continue
        n = 400
        cmds = _commands(kind, rng, n + 1)
        if cmds is None:
            continue
        tl.command(1_000_000, cmds[0])
        times = []
        step = 5_000_000 if kind.endswith("pieces") else 1_000_000
        for k, c in enumerate(cmds[1:], 1):
            c0, t0 = time.thread_time(), time.perf_counter()
            tl.command(1_000_000 + k * step, c)
            times.append((time.perf_counter() - t0, time.thread_time() - c0))
        out[key] = times
    json.dump(out, rounds_out)


def _best_worker(out):
    """Best-case figures (minimum over repeats, timeit style) of the per-instant and chaining paths."""
    FlapCommand, Servo = _core("servo", "FlapCommand", "Servo")
    Timeline, = _core("timeline", "Timeline")
    res = {}
    t_all = np.linspace(0, 10_000_000_000, 10_000).round().astype(np.int64)
    for label in ("paper servo", "ζ_c = 1"):
        zc, wc = SERVOS[label]
        tl = Timeline(Servo(zc, wc), OMEGA, ZR, GIM, initial_command=FlapCommand.sine(math.radians(30), 1.0))
        tl.command(4_200_000_000, FlapCommand.hold(math.radians(5)))
        res[f"{label} | one instant (Timeline.state)"] = min(
            timeit.repeat(lambda tl=tl: tl.state(5_123_456_789), number=5000, repeat=5)) / 5000
        res[f"{label} | 10,000 instants (Timeline.evaluate)"] = min(
            timeit.repeat(lambda tl=tl: tl.evaluate(t_all), number=2, repeat=5)) / 2
        rng = np.random.default_rng(2)
        for kind in ("hold", "sine", "new frequency"):
            cmds = _commands(kind, rng, 201)
            best = math.inf
            for _ in range(5):
                tl2 = Timeline(Servo(zc, wc), OMEGA, ZR, GIM, initial_command=cmds[0], max_segments=64)
                t0 = time.perf_counter()
                for k, c in enumerate(cmds[1:], 1):
                    tl2.command(k * 1_000_000, c)
                best = min(best, (time.perf_counter() - t0) / 200)
            res[f"{label} | chaining: {kind}"] = best
    json.dump(res, out)


def _run_worker(tree: Path, mode: str = "--worker") -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), OPENBLAS_NUM_THREADS="1")
    r = subprocess.run([sys.executable, __file__, mode], env=env, cwd=str(tree), capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"worker on {tree} failed:\n{r.stderr}")
    return json.loads(r.stdout)


def _old_tree(rev: str) -> Path:
    d = Path(tempfile.mkdtemp(prefix="efw_old_"))
    data = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "efw_ros"], capture_output=True, check=True).stdout
    with tarfile.open(fileobj=__import__("io").BytesIO(data)) as tf:
        tf.extractall(d)
    return d


def chaining_table(old_rev, rounds: int):
    load0 = os.getloadavg()
    old_tree = None
    if old_rev:
        try:
            old_tree = _old_tree(old_rev)
        except (subprocess.CalledProcessError, FileNotFoundError) as exc:
            print(f"   (no old column: {exc})")
    new, old = {}, {}
    for _ in range(rounds):                                  # interleaved: the machine is shared
        for key, v in _run_worker(ROOT).items():
            new.setdefault(key, []).extend(v)
        if old_tree is not None:
            for key, v in _run_worker(old_tree).items():
                old.setdefault(key, []).extend(v)
    load1 = os.getloadavg()
    print(f"3. chaining, 10 modes, per command [µs] over {rounds} interleaved rounds (old: {old_rev or '-'}; "
          f"load average {load0[0]:.2f} -> {load1[0]:.2f} on {os.cpu_count()} CPUs)")
    print("   CPU time of the calling thread (median, p99: the work, without the time other processes")
    print("   held the CPU) and wall-clock median; the last two rows per call of Timeline.evaluate at")
    print("   10,000 instants, 9 calls a round")
    print(f"   {'case':58s} {'new CPU median':>14s} {'p99':>7s} {'wall':>7s} "
          f"{'old CPU median':>15s} {'p99':>8s} {'wall':>8s}")
    for label, kind in CASES:
        key = f"{label} | {kind}"

        def fmt(d, key=key):
            if key not in d:
                return f"{'-':>14s} {'-':>7s} {'-':>7s}"
            v = np.array(d[key]) * 1e6
            return f"{np.median(v[:, 1]):14.1f} {np.percentile(v[:, 1], 99):7.1f} {np.median(v[:, 0]):7.1f}"
        print(f"   {key:58s} {fmt(new)}  {fmt(old)}")
    if old_tree is None:
        return
    best_new, best_old = {}, {}
    for _ in range(5):                                       # alternating processes, minimum of each
        for tree, best in ((ROOT, best_new), (old_tree, best_old)):
            for key, v in _run_worker(tree, "--best").items():
                best[key] = min(best.get(key, math.inf), v)
    print("4. best case (minimum over 5 alternating new/old processes, timeit style), [µs]")
    print(f"   {'case':58s} {'new':>10s} {'old':>10s} {'new/old':>8s}")
    for key in best_new:
        a, b = best_new[key] * 1e6, best_old.get(key, math.nan) * 1e6
        print(f"   {key:58s} {a:10.1f} {b:10.1f} {a / b:8.2f}")


# -- sections 1 and 2 --------------------------------------------------------------------------------
def closed_form(t_ns):
    FlapCommand, Servo = _core("servo", "FlapCommand", "Servo")
    Timeline, = _core("timeline", "Timeline")
    tl = Timeline(Servo(ZC, WC), OMEGA, ZR, GIM, initial_command=FlapCommand.sine(math.radians(30), 1.0))
    tl.command(4_200_000_000, FlapCommand.hold(math.radians(5)))
    return tl.evaluate(t_ns)[0]


def integrated(t, scaled=False):
    """DOP853 rtol 1e-12 of the same ODE, chained at 4.2 s. ``scaled``: each state component
    divided by its magnitude (from a coarse rtol 1e-7 pass, not timed) so that the error control
    resolves the small high modes too: the form the tests use, reaching ~1e-11."""
    FlapCommand, = _core("servo", "FlapCommand")
    sine, hold = FlapCommand.sine(math.radians(30), 1.0), FlapCommand.hold(math.radians(5))

    def rhs(tt, x, gin):
        gdd = WC * WC * (gin(tt) - x[0]) - 2 * ZC * WC * x[1]
        return np.concatenate([[x[1], gdd], x[2 + N:], -OMEGA ** 2 * x[2:2 + N] - 2 * ZR * OMEGA * x[2 + N:] + GIM * gdd])
    scale = np.ones(2 + 2 * N)
    if scaled:
        c1 = solve_ivp(rhs, (0.0, 4.2), np.zeros(2 + 2 * N), method="DOP853", rtol=1e-7, atol=1e-14,
                       args=(lambda tt: sine.angle(tt),))
        c2 = solve_ivp(rhs, (4.2, t[-1]), c1.y[:, -1], method="DOP853", rtol=1e-7, atol=1e-14,
                       args=(lambda tt: hold.offset,))
        scale = np.maximum(np.abs(np.hstack([c1.y, c2.y])).max(axis=1), 1e-300)
    f = lambda tt, z, gin: rhs(tt, z * scale, gin) / scale  # noqa: E731
    a, b = t[t < 4.2], t[t >= 4.2]
    kw = dict(method="DOP853", rtol=1e-12, atol=1e-15 if not scaled else 1e-14)
    t0 = time.perf_counter()
    s1 = solve_ivp(f, (0.0, 4.2), np.zeros(2 + 2 * N), t_eval=np.append(a, 4.2), args=(lambda tt: sine.angle(tt),), **kw)
    s2 = solve_ivp(f, (4.2, t[-1]), s1.y[:, -1], t_eval=b, args=(lambda tt: hold.offset,), **kw)
    elapsed = time.perf_counter() - t0
    return np.hstack([s1.y[:, :-1], s2.y]) * scale[:, None], s1.nfev + s2.nfev, elapsed


def rel_diff(y, yi):
    mine = np.vstack([y[:2], y[3:]])
    scale = np.abs(yi).max(axis=1)
    ok = scale > 0
    return (np.abs(mine - yi).max(axis=1)[ok] / scale[ok]).max()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--best", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--old-rev", default=OLD_REV, help="git revision for the old column (default %(default)s)")
    ap.add_argument("--no-old", action="store_true", help="skip the old column")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    if args.worker:
        _worker(sys.stdout)
        return
    if args.best:
        _best_worker(sys.stdout)
        return
    sys.path.insert(0, str(ROOT))
    deformed_positions, elastic_displacement = _core("kinematics", "deformed_positions", "elastic_displacement")
    FlapCommand, Servo = _core("servo", "FlapCommand", "Servo")
    Timeline, = _core("timeline", "Timeline")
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
    tl = Timeline(Servo(ZC, WC), OMEGA, ZR, GIM, initial_command=FlapCommand.sine(math.radians(30), 1.0))
    tl.command(4_200_000_000, FlapCommand.hold(math.radians(5)))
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
    chaining_table(None if args.no_old else args.old_rev, args.rounds)


if __name__ == "__main__":
    main()
