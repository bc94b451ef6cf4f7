"""wing_node cost and latency: CPU load (from /proc/<pid>/stat) at 100 Hz and 1 kHz for the
416-node wing (config/rrs_wing.yaml, 25×15 elements) and a 100×60 mesh, and the latency from a
command to the first wing message that reflects it. Prints a table.

    .venv/bin/python bench/bench_nodes.py [--seconds 5] [--commands 10]

The nodes run as separate processes next to this one (servo_node at 200 Hz runs a 2 Hz sine
during the CPU window). Latency: a step command is published; the first wing/modal_state
(published right after the cloud of the same tick) whose η equals the closed form with that
command's segment, rather than without it, marks its arrival (both in this process's monotonic
clock). It is bounded below by the transport and above by one publication period.
"""
from __future__ import annotations

import argparse
import os
import statistics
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

from nodetools import RosHarness, reference_timeline, start_node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState, PointCloud2  # noqa: E402
from std_msgs.msg import Float64, Float64MultiArray  # noqa: E402

from efw_ros.core.model_sources import wing_modal_model  # noqa: E402
from efw_ros.interfaces.wire import decode_segment, stamp_ns  # noqa: E402

SEGMENT_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def cpu_percent(proc, seconds):
    c0, t0 = proc.cpu_seconds(), time.monotonic()
    time.sleep(seconds)
    return 100.0 * (proc.cpu_seconds() - c0) / (time.monotonic() - t0)


def run_case(wing_config, rate, seconds, n_commands, cache_dir):
    model = wing_modal_model(wing_config=wing_config, cache_dir=cache_dir)
    params = {"publish_rate_hz": float(rate), "cache_dir": cache_dir}
    if wing_config:
        params["wing_config"] = wing_config
    servo = start_node("efw_ros.ros.servo_node", {"publish_rate_hz": 200.0})
    wing = start_node("efw_ros.ros.wing_node", params)
    ros = RosHarness("bench_nodes")
    try:
        segs = ros.subscribe("servo/segment", Float64MultiArray, SEGMENT_QOS)
        modal = ros.subscribe("wing/modal_state", JointState, 1000)
        _points = ros.subscribe("wing/points", PointCloud2, 100, raw=True)   # a reader, as in use
        angle = ros.publisher("flap_angle_cmd", Float64, QoSProfile(depth=10))
        sine = ros.publisher("flap_sine_cmd", Float64MultiArray, QoSProfile(depth=10))
        if not ros.wait_for(lambda: len(modal) >= 5 and angle.get_subscription_count() >= 1, 120):
            raise RuntimeError(f"nodes did not start:\n{wing.output()}")
        sine.publish(Float64MultiArray(data=[0.3, 2.0]))
        time.sleep(1.0)
        cpu_wing = cpu_percent(wing, seconds)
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
            # the wing's own history (its first segment is the servo's initial hold, as here)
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
        return dict(nodes=model.n_nodes, rate=rate, cpu=cpu_wing, lat=latencies, seg_lat=seg_latencies,
                    cloud_kb=model.n_nodes * 16 / 1024)
    finally:
        ros.close()
        servo.close()
        wing.close()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="CPU measurement window per case [s]")
    ap.add_argument("--commands", type=int, default=10, help="step commands per case for the latency")
    args = ap.parse_args(argv)
    cache = os.environ.get("EFW_CACHE_DIR") or str(Path(tempfile.gettempdir()) / "efw_bench_cache")
    big = Path(tempfile.mkdtemp(prefix="efw_bench_")) / "wing_100x60.yaml"
    big.write_text((ROOT / "config" / "rrs_wing.yaml").read_text().replace("span_elements: 25", "span_elements: 100")
                   .replace("chord_elements: 15", "chord_elements: 60"))
    rows = []
    for label, cfg in (("rrs_wing 25×15", ""), ("100×60 mesh", str(big))):
        for rate in (100, 1000):
            r = run_case(cfg, rate, args.seconds, args.commands, cache)
            r["label"] = label
            rows.append(r)
            print(f"  {label} at {rate} Hz done", file=sys.stderr)
    print(f"\nwing_node (10 modes, servo_node at 200 Hz running a 2 Hz sine; {os.cpu_count()} CPUs)")
    print("latency: from publishing a step command to receiving (here) the servo's segment, and the")
    print("first wing message that reflects it; median [min, max] in ms over n commands")
    print(f"{'mesh':<16} {'nodes':>6} {'cloud KiB':>9} {'rate Hz':>8} {'CPU %':>6} "
          f"{'cmd->segment':>22} {'cmd->wing message':>22} {'n':>3}")

    def span(v):
        if not v:
            return "n/a"
        return f"{statistics.median(v):.2f} [{min(v):.2f}, {max(v):.2f}]"

    for r in rows:
        print(f"{r['label']:<16} {r['nodes']:>6} {r['cloud_kb']:>9.1f} {r['rate']:>8} {r['cpu']:>6.1f} "
              f"{span(r['seg_lat']):>22} {span(r['lat']):>22} {len(r['lat']):>3}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
