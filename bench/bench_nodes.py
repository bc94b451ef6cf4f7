"""wing_node's CPU against the rclpy floor, old and new side by side, RSS, and latency.

1. CPU (from /proc/<pid>/stat) of wing_node with every output it publishes by default
   (wing/points, wing/modal_state, wing/hinge_wrench, wing/mesh at 20 Hz, /diagnostics at 1 Hz)
   for the 416-node wing (config/rrs_wing.yaml) at 1 kHz and 100 Hz, against a minimal rclpy
   node (``--floor``, in this file) that publishes pre-serialised messages of the same types,
   sizes and QoS at the same rate on the same stamp grid (catching up missed samples as
   wing_node does), with one timer and rclpy's SingleThreadedExecutor like the nodes, and rclpy's
   default publishers (``--quiet-floor``: without their QoS-event handlers, as the nodes make
   theirs, ``qos.create_output_publisher``). The new
   wing_node (this tree), the old one (``--old-rev``, extracted with ``git archive``, default
   the branch point) and the floor run at the same time, each in its own namespace, each wing fed
   by a servo_node of its own tree (the segment encoding changed), each publishing joint_states at
   the same rate, a new sine commanded every second; this process reads every output of every node
   (raw, no executor) and checks the rates from the stamps. CPU per window, the ratio to the
   floor per window; medians printed.
2. RSS of servo_node and both wing_nodes over the same run (start, end, max).
3. Latency (``--latency``): from publishing a step command to the servo's segment and the
   first wing message that reflects it (as before).

    .venv/bin/python bench/bench_nodes.py [--windows 6] [--seconds 10] [--old-rev REV] [--latency] [--quiet-floor]
"""
from __future__ import annotations

import argparse
import io
import os
import statistics
import struct
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

from _rosenv import ROOT  # noqa: E402  (sys.path, ROS environment: before rclpy)

#: the code the "old" column runs: main before the perf lane
OLD_REV = "b2d4576"
MESH_RATE_HZ = 20.0
OUTPUTS = ("wing/points", "wing/modal_state", "wing/hinge_wrench", "wing/mesh")
MiB = 1024 * 1024


# -- the floor: a minimal rclpy node publishing pre-serialised messages ---------------------------
def floor_main(rate: float, quiet: bool = False) -> int:
    """Publish pre-built, pre-serialised messages of wing_node's types, sizes and QoS on the
    stamp grid of ``rate`` (one timer; missed grid stamps caught up, at most 0.25 s). The
    publishers are rclpy's defaults (two QoS-event handlers each), or with ``quiet`` made as
    the nodes make theirs (``qos.create_output_publisher``: none)."""
    import numpy as np
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import ExternalShutdownException
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState, PointCloud2
    from visualization_msgs.msg import Marker

    from efw_ros.core.model_sources import wing_modal_model
    from efw_ros.core.surface import SurfaceMesh, quad_elements
    from efw_ros.ros import messages as m
    from efw_ros.ros.qos import create_output_publisher, diagnostics_qos, mesh_qos, output_qos

    model = wing_modal_model(cache_dir=os.environ.get("EFW_BENCH_CACHE", ""))
    n, k = model.n_nodes, model.n_modes
    n_vertices = SurfaceMesh(quad_elements(model), "right", 0.05).n_vertices
    rng = np.random.default_rng(0)
    cloud = serialize_message(m.point_cloud(1, "wing_hinge", rng.normal(size=(n, 3)), rng.normal(size=n)))
    modal = serialize_message(m.joint_state(1, [f"mode_{r + 1}" for r in range(k)], rng.normal(size=k),
                                            rng.normal(size=k), frame_id="wing_hinge"))
    wrench = serialize_message(m.wrench_stamped(1, "wing_hinge", rng.normal(size=6)))
    mesh = serialize_message(m.triangle_marker(1, "wing_hinge", rng.normal(size=(n_vertices, 3)),
                                               rng.uniform(size=(n_vertices, 4))))
    diag = serialize_message(m.diagnostic_array(1, "/floor/floor_node: wing", "flap_joint", 0, "OK",
                                                [(f"key number {i}", "0.1234") for i in range(15)]))
    rclpy.init()
    node = rclpy.create_node("floor_node")
    rel = output_qos("reliable")

    def publisher(msg_type, topic, qos):
        return create_output_publisher(node, msg_type, topic, qos) if quiet else node.create_publisher(msg_type, topic, qos)
    pubs = [publisher(PointCloud2, "wing/points", rel), publisher(JointState, "wing/modal_state", rel),
            publisher(WrenchStamped, "wing/hinge_wrench", rel)]
    mesh_pub = publisher(Marker, "wing/mesh", mesh_qos("reliable"))
    diag_pub = publisher(DiagnosticArray, "/diagnostics", diagnostics_qos())
    per_sample = list(zip(pubs, (cloud, modal, wrench)))
    period = max(1, round(1e9 / rate))
    mesh_every = max(1, round(rate / MESH_RATE_HZ))
    diag_every = max(1, round(rate))
    burst = max(1, int(0.25 * rate + 0.999))
    clock = node.get_clock()
    last = [None]

    def tick():
        now = clock.now().nanoseconds
        newest = now // period * period
        first = newest if last[0] is None else max(last[0] + period, newest - (burst - 1) * period)
        last[0] = max(newest, last[0] or 0)
        for t in range(first, newest + 1, period):
            for pub, data in per_sample:
                pub.publish(data)
            j = t // period
            if j % mesh_every == 0:
                mesh_pub.publish(mesh)
            if j % diag_every == 0:
                diag_pub.publish(diag)

    node.create_timer(1.0 / rate, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# -- the run ---------------------------------------------------------------------------------------
def old_tree(rev: str) -> Path:
    d = Path(tempfile.mkdtemp(prefix="efw_old_"))
    data = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "efw_ros"], capture_output=True,
                          check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tf:
        tf.extractall(d)
    return d


class Reader:
    """Raw subscriptions to every output of one namespace, drained without an executor: message
    counts and the stamps of wing/modal_state."""

    def __init__(self, node, ns: str):
        from geometry_msgs.msg import WrenchStamped
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState, PointCloud2
        from visualization_msgs.msg import Marker
        types = dict(zip(OUTPUTS, (PointCloud2, JointState, WrenchStamped, Marker)))
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.subs = {t: node.create_subscription(types[t], f"{ns}/{t}", lambda _m: None, qos,
                                                 raw=True) for t in OUTPUTS}
        self.counts = dict.fromkeys(OUTPUTS, 0)
        self.stamps = []

    def drain(self):
        for topic, sub in self.subs.items():
            while True:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    break
                self.counts[topic] += 1
                if topic == "wing/modal_state":
                    sec, nsec = struct.unpack_from("<iI", taken[0], 4)
                    self.stamps.append(sec * 1_000_000_000 + nsec)


def sample_rss(procs, rss):
    for name, p in procs.items():
        rss.setdefault(name, []).append(p.rss_bytes())


def run_rate(rate: float, windows: int, seconds: float, old: Path, cache: str, quiet_floor: bool = False) -> dict:
    import rclpy
    from nodetools import start_node
    from std_msgs.msg import Float64MultiArray
    env = {"EFW_BENCH_CACHE": cache, "OPENBLAS_NUM_THREADS": "1"}
    wing_params = {"publish_rate_hz": float(rate), "cache_dir": cache, "segment_topic": "/servo/segment"}
    procs = {"servo": start_node("efw_ros.ros.servo_node", {"publish_rate_hz": float(rate)}, env=env)}
    procs["new"] = start_node("efw_ros.ros.wing_node", wing_params, extra_args=["-r", "__ns:=/new"], env=env)
    # the old wing follows an old servo (its segment encoding), in its own namespace
    old_env = dict(env, PYTHONPATH=str(old))
    procs["old_servo"] = start_node("efw_ros.ros.servo_node", {"publish_rate_hz": float(rate)},
                                    extra_args=["-r", "__ns:=/old_servo"], cwd=old, env=old_env)
    procs["old"] = start_node("efw_ros.ros.wing_node", dict(wing_params, segment_topic="/old_servo/servo/segment"),
                              extra_args=["-r", "__ns:=/old"], cwd=old, env=old_env)
    procs["floor"] = start_node("bench_nodes", cwd=ROOT / "bench", env=env,
                                args=["--floor", str(rate)] + (["--quiet"] if quiet_floor else [])
                                + ["--ros-args", "-r", "__ns:=/floor"])
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("bench_nodes_reader", context=ctx)
    try:
        readers = {ns: Reader(node, f"/{ns}") for ns in ("new", "old", "floor")}
        sines = [node.create_publisher(Float64MultiArray, t, 10) for t in ("/flap_sine_cmd", "/old_servo/flap_sine_cmd")]
        end = time.monotonic() + 180
        while not all(r.counts["wing/modal_state"] >= 5 for r in readers.values()):
            for name, p in procs.items():
                if not p.alive():
                    raise RuntimeError(f"{name} exited:\n{p.output()}")
            if time.monotonic() > end:
                raise RuntimeError("nodes did not start: " + ", ".join(
                    f"{ns} {r.counts['wing/modal_state']}" for ns, r in readers.items()))
            for sine in sines:
                sine.publish(Float64MultiArray(data=[0.3, 2.0]))
            time.sleep(0.1)
            for r in readers.values():
                r.drain()
        rows, rss = [], {}
        sample_rss(procs, rss)
        load0 = os.getloadavg()[0]
        freq = 2.0
        next_cmd = time.monotonic()
        for _ in range(windows):
            for r in readers.values():
                r.drain()
                r.stamps.clear()
                r.counts = dict.fromkeys(OUTPUTS, 0)
            c0 = {k: p.cpu_seconds() for k, p in procs.items()}
            t0 = time.monotonic()
            next_rss = t0 + 1.0
            while time.monotonic() - t0 < seconds:
                now = time.monotonic()
                if now >= next_cmd:                  # a new sine every second: segments keep coming
                    freq = 2.0 + (freq - 1.5) % 1.0
                    for sine in sines:
                        sine.publish(Float64MultiArray(data=[0.3, freq]))
                    next_cmd += 1.0
                if now >= next_rss:
                    sample_rss(procs, rss)
                    next_rss += 1.0
                for r in readers.values():
                    r.drain()
                time.sleep(0.02)
            dt = time.monotonic() - t0
            row = {k: 100.0 * (p.cpu_seconds() - c0[k]) / dt for k, p in procs.items()}
            for ns, r in readers.items():
                # distinct stamps per second (the floor's are all one: its count)
                row[f"{ns}_rate"] = (len(set(r.stamps)) if ns != "floor" else r.counts["wing/modal_state"]) / dt
                row[f"{ns}_counts"] = dict(r.counts)
                row[f"{ns}_dt"] = dt
            rows.append(row)
        sample_rss(procs, rss)
        for name, p in procs.items():
            if not p.alive():
                raise RuntimeError(f"{name} exited during the run:\n{p.output()}")
        return dict(rate=rate, rows=rows, rss=rss, load=(load0, os.getloadavg()[0]))
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        for p in procs.values():
            p.close()


def kept_up(row, rate) -> bool:
    return all(row[f"{ns}_rate"] >= 0.98 * rate for ns in ("floor", "new", "old"))


def med(v):
    return statistics.median(v) if v else float("nan")


def print_cpu(res: dict, old_rev: str) -> None:
    rows = res["rows"]
    rate = res["rate"]
    print(f"\nwing_node at {rate:g} Hz, 416 nodes, every default output; {len(rows)} windows; load average "
          f"{res['load'][0]:.1f} -> {res['load'][1]:.1f} on {os.cpu_count()} CPUs")
    print(f"  {'window':>6} {'floor %':>8} {'new %':>7} {'old %':>7} {'new/floor':>10} {'old/floor':>10} "
          f"{'servo %':>8}   samples/s floor new old")
    for i, r in enumerate(rows):
        mark = " " if kept_up(r, rate) else "*"
        print(f"  {i + 1:>5}{mark} {r['floor']:8.1f} {r['new']:7.1f} {r['old']:7.1f} {r['new'] / r['floor']:10.2f} "
              f"{r['old'] / r['floor']:10.2f} {r['servo']:8.1f}   {r['floor_rate']:.0f} {r['new_rate']:.0f} "
              f"{r['old_rate']:.0f}")
    nf = [r["new"] / r["floor"] for r in rows]
    of = [r["old"] / r["floor"] for r in rows]
    print(f"  median {med([r['floor'] for r in rows]):8.1f} {med([r['new'] for r in rows]):7.1f} "
          f"{med([r['old'] for r in rows]):7.1f} {med(nf):10.2f} {med(of):10.2f} {med([r['servo'] for r in rows]):8.1f}")
    ok = [r for r in rows if kept_up(r, rate)]
    if len(ok) < len(rows):
        print(f"  * a node published under 98 % of the rate in that window (the machine starved it: its CPU is what it "
              f"was given); median ratios over the {len(ok)} other windows: new/floor "
              f"{med([r['new'] / r['floor'] for r in ok]):.2f}, old/floor {med([r['old'] / r['floor'] for r in ok]):.2f}")
    last = rows[-1]
    for ns in ("floor", "new", "old"):
        c = last[f"{ns}_counts"]
        print(f"  {ns:>5} messages/s in the last window: " + ", ".join(
            f"{t.split('/')[-1]} {c[t] / last[f'{ns}_dt']:.0f}" for t in OUTPUTS))
    print(f"  (old: {old_rev})")


def print_rss(res: dict) -> None:
    rss = res["rss"]
    span = len(res["rows"])
    print(f"  RSS over the run at {res['rate']:g} Hz ({len(rss['servo']) - 1} s of samples, {span} windows) [MiB]: "
          "start, end, max, end - start")
    for name in ("servo", "new", "old", "floor"):
        v = rss[name]
        print(f"    {name:>6}: {v[0] / MiB:7.1f} {v[-1] / MiB:7.1f} {max(v) / MiB:7.1f} {(v[-1] - v[0]) / MiB:+6.1f}")


# -- latency (section 3) -----------------------------------------------------------------------------
def run_latency(rate, n_commands, cache_dir):
    import numpy as np
    from nodetools import RosHarness, reference_timeline, start_node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState, PointCloud2
    from std_msgs.msg import Float64, Float64MultiArray

    from efw_ros.core.model_sources import wing_modal_model
    from efw_ros.interfaces.wire import decode_segment, stamp_ns
    seg_qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    model = wing_modal_model(cache_dir=cache_dir)
    servo = start_node("efw_ros.ros.servo_node", {"publish_rate_hz": 200.0})
    wing = start_node("efw_ros.ros.wing_node", {"publish_rate_hz": float(rate), "cache_dir": cache_dir})
    ros = RosHarness("bench_nodes")
    try:
        segs = ros.subscribe("servo/segment", Float64MultiArray, seg_qos)
        modal = ros.subscribe("wing/modal_state", JointState, 1000)
        _points = ros.subscribe("wing/points", PointCloud2, 100, raw=True)   # a reader, as in use
        angle = ros.publisher("flap_angle_cmd", Float64, QoSProfile(depth=10))
        sine = ros.publisher("flap_sine_cmd", Float64MultiArray, QoSProfile(depth=10))
        if not ros.wait_for(lambda: len(modal) >= 5 and angle.get_subscription_count() >= 1, 120):
            raise RuntimeError(f"nodes did not start:\n{wing.output()}")
        sine.publish(Float64MultiArray(data=[0.3, 2.0]))
        time.sleep(1.0)
        latencies, seg_latencies = [], []
        for k in range(n_commands):
            n_seg = len(segs)
            modal.clear()
            t_sent = time.monotonic_ns()
            angle.publish(Float64(data=0.05 * ((-1) ** k)))
            time.sleep(0.3)  # collect first, analyse after: the receipt times stay undisturbed
            if len(segs) <= n_seg:
                raise RuntimeError("no segment")
            seg_latencies.append((segs.items[n_seg][0] - t_sent) * 1e-6)
            seg_list = [decode_segment(m) for m in segs.messages]
            tl_new = reference_timeline(seg_list, model)
            tl_old = reference_timeline(seg_list[:-1], model)
            new = seg_list[-1]
            for t_recv, m in modal.items:
                t = stamp_ns(m.header.stamp)
                if t <= new.t0_ns + 1:
                    continue
                eta = np.array(m.position)
                d_new = np.abs(eta - tl_new.state(t).eta).max()
                d_old = np.abs(eta - tl_old.state(t).eta).max()
                if d_new < 1e-9 * (1e-6 + np.abs(eta).max()) and d_new < d_old:
                    latencies.append((t_recv - t_sent) * 1e-6)
                    break
            time.sleep(0.05)
        return latencies, seg_latencies
    finally:
        ros.close()
        servo.close()
        wing.close()


def span(v):
    if not v:
        return "n/a"
    return f"{statistics.median(v):.2f} [{min(v):.2f}, {max(v):.2f}]"


def main(argv=None):
    if argv is None and len(sys.argv) > 2 and sys.argv[1] == "--floor":
        return floor_main(float(sys.argv[2]), quiet=sys.argv[3:4] == ["--quiet"])
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--windows", type=int, default=6, help="CPU windows per rate")
    ap.add_argument("--seconds", type=float, default=10.0, help="length of a CPU window [s]")
    ap.add_argument("--rates", type=float, nargs="+", default=[1000.0, 100.0])
    ap.add_argument("--old-rev", default=OLD_REV, help="git revision of the old column (default %(default)s)")
    ap.add_argument("--latency", action="store_true", help="also the command-to-wing latency (section 3)")
    ap.add_argument("--commands", type=int, default=10, help="step commands per rate for the latency")
    ap.add_argument("--quiet-floor", action="store_true",
                    help="the floor's publishers without QoS-event handlers, as the nodes' (default: rclpy's)")
    args = ap.parse_args(argv)
    cache = os.environ.get("EFW_CACHE_DIR") or str(Path(tempfile.gettempdir()) / "efw_bench_cache")
    from efw_ros.core.model_sources import wing_modal_model
    wing_modal_model(cache_dir=cache)       # solve once before the nodes start (they share the cache)
    old = old_tree(args.old_rev)
    results = []
    for rate in args.rates:
        res = run_rate(rate, args.windows, args.seconds, old, cache, args.quiet_floor)
        print_cpu(res, args.old_rev)
        print_rss(res)
        results.append(res)
    if args.latency:
        print("\nlatency: from publishing a step command to receiving (here) the servo's segment, and the first")
        print("wing message that reflects it; median [min, max] in ms")
        for rate in args.rates:
            lat, seg = run_latency(rate, args.commands, cache)
            print(f"  {rate:g} Hz: cmd->segment {span(seg)}, cmd->wing message {span(lat)} ({len(lat)} of "
                  f"{args.commands})")
    print("\nsummary: median CPU [% of a core] and ratio to the floor (same run; the windows in which every node "
          "kept its rate); the floor's publishers: " + ("without QoS-event handlers, as the nodes'" if args.quiet_floor
                                                         else "rclpy's defaults (two QoS-event handlers each)"))
    print(f"  {'rate':>7} {'floor':>6} {'old':>6} {'new':>6} {'old/floor':>10} {'new/floor':>10}")
    for res in results:
        rows = [r for r in res["rows"] if kept_up(r, res["rate"])] or res["rows"]
        print(f"  {res['rate']:>5g}Hz {med([r['floor'] for r in rows]):6.1f} {med([r['old'] for r in rows]):6.1f} "
              f"{med([r['new'] for r in rows]):6.1f} {med([r['old'] / r['floor'] for r in rows]):10.2f} "
              f"{med([r['new'] / r['floor'] for r in rows]):10.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
