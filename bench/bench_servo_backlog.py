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

Run: .venv/bin/python bench/bench_servo_backlog.py [--seconds 10] [--rate 1000] [--depth 10]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(int.from_bytes(os.urandom(1), "little") % 100 + 1))
os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="efw_bench_log_"))

F0_HZ, DF_HZ, AMPLITUDE = 1.0, 0.0005, 0.3
MiB = 1024 * 1024


def drain(sub, out):
    while True:
        with sub.handle:
            taken = sub.handle.take_message(sub.msg_type, sub.raw)
        if taken is None:
            return
        out.append(taken)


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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=1000.0, help="commands per second")
    ap.add_argument("--depth", type=int, default=10, help="keep-last depth of the command publisher")
    ap.add_argument("--wing-rate", type=float, default=100.0, help="wing_node publish_rate_hz")
    ap.add_argument("--rev", default="", help="run the nodes of this git revision (git archive), e.g. b2d4576 "
                    "(whose servo counts no lost commands: compare 'of the commands')")
    args = ap.parse_args(argv)
    cache = os.environ.get("EFW_CACHE_DIR") or str(Path(tempfile.gettempdir()) / "efw_bench_cache")
    tree = ROOT
    if args.rev:
        sys.path.insert(0, str(ROOT / "bench"))
        from bench_nodes import old_tree
        tree = old_tree(args.rev)
    r = run(args.seconds, args.rate, args.depth, args.wing_rate, cache, tree)
    lat = r["lat"]
    print(f"[{args.rev or 'this tree'}] servo_node + wing_node ({args.wing_rate:g} Hz) under {r['n']} flap_sine_cmd "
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
