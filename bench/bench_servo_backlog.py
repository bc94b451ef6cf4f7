"""servo_node and wing_node under a 1 kHz command stream: every command a sine at a new frequency.

This process publishes ``--seconds`` (10) × ``--rate`` (1000) ``flap_sine_cmd`` commands, each
[0.3 rad, f_k] with f_k = 1 Hz + k·0.5 mHz (unique, so each segment names its command), from a
reliable keep-last ``--depth`` (10) publisher, as a new user's script would. It reads (raw, no
executor) ``servo/segment``, ``wing/modal_state`` and ``/diagnostics``. Printed:

- commands sent, accepted (servo diagnostics), lost (the servo's count from the publication
  sequence numbers, ``ros.intake``), segments received, whether every accepted command became a
  segment, in order;
- command-to-segment latency: from just before each publish (system clock) to the DDS receipt
  of its segment here (the message info's ``received_timestamp``, system clock): p50, p99, max;
- the wing: segments chained / lost / re-synchronised (its diagnostics), and its last
  wing/modal_state against the exact chain through every segment received (the core Timeline,
  ``nodetools.reference_timeline``): max |Δη| / max |η|;
- RSS of both nodes before and after (the 10,000 segments overflow the kept history of 512).

The nodes of ``--old-rev`` (default: main before the perf lane) run the same way afterwards, and a
table puts both side by side.

Run: .venv/bin/python bench/bench_servo_backlog.py [--seconds 10] [--rate 1000] [--depth 10] [--no-old]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _rosenv import ROOT  # noqa: E402  (sys.path, ROS environment: before rclpy)

sys.path.insert(0, str(ROOT / "bench"))
from bench_nodes import OLD_REV, old_tree  # noqa: E402

F0_HZ, DF_HZ, AMPLITUDE = 1.0, 0.0005, 0.3
MiB = 1024 * 1024


def drain(sub, out):
    """Append every (message, info) waiting in ``sub``'s queue to ``out``."""
    from efw_ros.ros.intake import take_pending
    out.extend(take_pending(sub, with_info=True))


def diag_values(diags, name_part):
    for m, _ in reversed(diags):
        for st in m.status:
            if name_part in st.name:
                return {kv.key: kv.value for kv in st.values}
    return {}


def run(seconds: float, rate: float, depth: int, wing_rate: float, cache: str, tree: Path = ROOT) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from nodetools import reference_timeline, start_node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from efw_ros.core.model_sources import wing_modal_model
    from efw_ros.interfaces.wire import decode_segment
    model = wing_modal_model(cache_dir=cache)
    kw = dict(cwd=tree, env={"PYTHONPATH": str(tree)})
    servo = start_node("efw_ros.ros.servo_node", {}, **kw)
    wing = start_node("efw_ros.ros.wing_node", {"cache_dir": cache, "publish_rate_hz": float(wing_rate)}, **kw)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("bench_servo_backlog", context=ctx)
    n = int(round(seconds * rate))
    try:
        seg_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=n + 2000, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        seg_sub = node.create_subscription(Float64MultiArray, "servo/segment", lambda _m: None, seg_qos)
        modal_sub = node.create_subscription(JointState, "wing/modal_state", lambda _m: None,
                                             QoSProfile(depth=1000), raw=True)
        diag_sub = node.create_subscription(DiagnosticArray, "/diagnostics", lambda _m: None, QoSProfile(depth=100))
        pub = node.create_publisher(Float64MultiArray, "flap_sine_cmd",
                                    QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                                               reliability=ReliabilityPolicy.RELIABLE))
        segs, modal, diags = [], [], []
        end = time.monotonic() + 180
        while not (modal and pub.get_subscription_count() >= 1):
            if time.monotonic() > end or not (servo.alive() and wing.alive()):
                raise RuntimeError(f"nodes did not start:\n{servo.output()}\n{wing.output()}")
            time.sleep(0.05)
            drain(modal_sub, modal)
        time.sleep(1.0)
        drain(seg_sub, segs)
        rss0 = {"servo": servo.rss_bytes(), "wing": wing.rss_bytes()}
        c0 = {"servo": servo.cpu_seconds(), "wing": wing.cpu_seconds()}
        sent = np.zeros(n, dtype=np.int64)
        msg = Float64MultiArray(data=[AMPLITUDE, F0_HZ])
        period = 1.0 / rate
        t0 = time.monotonic()
        next_drain = t0
        for k in range(n):
            target = t0 + k * period
            now = time.monotonic()
            if now < target:                     # sleep, not spin: this process shares the 2 CPUs
                time.sleep(target - now)
                now = time.monotonic()
            msg.data[1] = F0_HZ + k * DF_HZ
            sent[k] = time.time_ns()
            pub.publish(msg)
            if now >= next_drain:
                drain(seg_sub, segs)
                next_drain = now + 0.02
        send_s = time.monotonic() - t0
        time.sleep(2.0)
        c1 = {"servo": servo.cpu_seconds(), "wing": wing.cpu_seconds()}
        drain(seg_sub, segs)
        time.sleep(1.5)                                  # a diagnostics period after the last segment
        drain(seg_sub, segs)
        drain(modal_sub, modal)
        drain(diag_sub, diags)
        rss1 = {"servo": servo.rss_bytes(), "wing": wing.rss_bytes()}
        sv, wv = diag_values(diags, "servo"), diag_values(diags, "wing")
        decoded = [(decode_segment(m), info["received_timestamp"]) for m, info in segs]
        published = [info["source_timestamp"] for _, info in segs]
        index = {}
        for j, (s, _) in enumerate(decoded):
            c = s.command
            if not c.is_constant and abs(c.amplitude - AMPLITUDE) < 1e-12:
                k = int(round((c.frequency_hz - F0_HZ) / DF_HZ))
                if 0 <= k < n and abs(c.frequency_hz - (F0_HZ + k * DF_HZ)) < 1e-9:
                    index[k] = j
        ks = sorted(index)
        in_order = all(index[a] < index[b] for a, b in zip(ks, ks[1:]))
        lat = np.array([(decoded[index[k]][1] - sent[k]) * 1e-6 for k in ks])
        lat_pub = np.array([(published[index[k]] - sent[k]) * 1e-6 for k in ks])
        # the wing's last modal state against the exact chain through every segment received
        tl = reference_timeline([s for s, _ in decoded], model, max_segments=None)
        raw, _ = modal[-1]
        m = deserialize_message(raw, JointState)
        t_last = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        ref = tl.state(int(t_last)).eta
        err = float(np.abs(np.array(m.position) - ref).max() / max(np.abs(ref).max(), 1e-300))
        after_last = t_last >= decoded[-1][0].t0_ns
        return dict(n=n, send_s=send_s, accepted=int(sv.get("commands accepted", -1)),
                    lost=int(sv.get("command-queue overflows", -1)), matched=len(ks), segments=len(decoded),
                    in_order=in_order, lat=lat, lat_pub=lat_pub, wing=wv, err=err, after_last=after_last, rss0=rss0, rss1=rss1,
                    cpu={k: 100.0 * (c1[k] - c0[k]) / (send_s + 2.0) for k in c0}, load=os.getloadavg()[0])
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        servo.close()
        wing.close()


def report(r, label: str, args) -> None:
    lat = r["lat"]
    print(f"[{label}] servo_node + wing_node ({args.wing_rate:g} Hz) under {r['n']} flap_sine_cmd "
          f"at {args.rate:g} Hz, a new frequency each (publisher keep-last {args.depth}; sent in {r['send_s']:.2f} s; "
          f"load {r['load']:.1f} on {os.cpu_count()} CPUs)")
    print(f"  commands sent {r['n']}, accepted {r['accepted']}, lost (servo's count) {r['lost']}, "
          f"accepted + lost = {r['accepted'] + r['lost']}")
    print(f"  segments received {r['segments']} (the initial hold included), of the commands {r['matched']}, in "
          f"order: {r['in_order']}; every accepted command a segment: {r['matched'] == r['accepted']}")
    if lat.size:
        print(f"  command -> segment latency [ms]: p50 {np.percentile(lat, 50):.2f}, p99 {np.percentile(lat, 99):.2f}, "
              f"max {lat.max():.2f}; p99 of each second: " + " ".join(
                  f"{np.percentile(c, 99):.1f}" for c in np.array_split(lat, max(1, int(round(args.seconds))))))
        lp = r["lat_pub"]
        print(f"    of which command -> the servo's publication of the segment (its source timestamp): p50 "
              f"{np.percentile(lp, 50):.2f}, p99 {np.percentile(lp, 99):.2f}")
    w = r["wing"]
    print(f"  wing: segments chained {w.get('segments chained')}, lost {w.get('segments lost')}, re-synchronised "
          f"{w.get('segments re-synchronised')}; last modal state vs the exact chain: max|dη|/max|η| = {r['err']:.2e}"
          f" (stamped after the last segment: {r['after_last']})")
    print(f"  CPU while sending (+2 s) [% of a core]: servo {r['cpu']['servo']:.1f}, wing {r['cpu']['wing']:.1f}")
    print("  RSS [MiB] before -> after: " + ", ".join(
        f"{k} {r['rss0'][k] / MiB:.1f} -> {r['rss1'][k] / MiB:.1f} ({(r['rss1'][k] - r['rss0'][k]) / MiB:+.1f})"
        for k in ("servo", "wing")))


def table(rows) -> None:
    """Old and new side by side."""
    def pct(r, q):
        return f"{np.percentile(r['lat'], q):.1f}" if r["lat"].size else "-"
    lines = [("commands sent", lambda r: r["n"]), ("segments of the commands", lambda r: r["matched"]),
             ("commands lost, not counted", lambda r: r["n"] - r["matched"] - max(r["lost"], 0)),
             ("commands lost, counted (diagnostics)", lambda r: r["lost"]),
             ("command -> segment p50 [ms]", lambda r: pct(r, 50)), ("command -> segment p99 [ms]", lambda r: pct(r, 99)),
             ("wing last state vs exact chain", lambda r: f"{r['err']:.1e}"),
             ("servo CPU [%]", lambda r: f"{r['cpu']['servo']:.1f}"), ("wing CPU [%]", lambda r: f"{r['cpu']['wing']:.1f}")]
    print(f"\n  {'':38s}" + "".join(f"{label:>14s}" for label, _ in rows))
    for name, f in lines:
        print(f"  {name:38s}" + "".join(f"{str(f(r)):>14s}" for _, r in rows))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=1000.0, help="commands per second")
    ap.add_argument("--depth", type=int, default=10, help="keep-last depth of the command publisher")
    ap.add_argument("--wing-rate", type=float, default=100.0, help="wing_node publish_rate_hz")
    ap.add_argument("--old-rev", default=OLD_REV, help="also run the nodes of this git revision (git archive; "
                    "default %(default)s, whose servo counts no lost commands) and print both side by side")
    ap.add_argument("--no-old", action="store_true", help="this tree only")
    args = ap.parse_args(argv)
    cache = os.environ.get("EFW_CACHE_DIR") or str(Path(tempfile.gettempdir()) / "efw_bench_cache")
    rows = [("new", run(args.seconds, args.rate, args.depth, args.wing_rate, cache, ROOT))]
    report(rows[0][1], "this tree", args)
    if not args.no_old:
        rows.append((f"old {args.old_rev}", run(args.seconds, args.rate, args.depth, args.wing_rate, cache,
                                                old_tree(args.old_rev))))
        report(rows[1][1], args.old_rev, args)
        table(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
