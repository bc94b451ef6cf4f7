"""wing_node with ``input: joint_states``: CPU load and lag at 1 kHz samples and 100 Hz clouds
(and other rates on request). Prints a table row per case.

    .venv/bin/python bench/bench_joint_state_input.py [--seconds 5] [--sample-hz 1000] [--cloud-hz 100]

The sample source is servo_node (a separate process) publishing its joint_states (γ, γ̇) at
``--sample-hz`` while it runs the paper's 30°, 1 Hz sine; wing_node (a separate process, the
416-node wing, 10 modes) follows them. CPU of the wing node from /proc/<pid>/stat over the window.
Lag: arrival of each wing/points message in this process (system clock) minus its stamp (the
nodes and this process share the system clock), p50 and p99; with ``--sample-transport`` also
the samples' own transport lag (joint_states arrival minus stamp; receiving 1 kHz in this Python
process can itself fall behind on a loaded machine, so it is off by default). The bound: one sample interval + transport +
one publication period, or publish_delay_ms if larger.
"""
from __future__ import annotations

import argparse
import os
import time

import _rosenv  # noqa: E402,F401  (sys.path, ROS environment: before rclpy)
import numpy as np
from nodetools import RosHarness, start_node  # noqa: E402
from sensor_msgs.msg import JointState, PointCloud2  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from efw_ros.interfaces.wire import stamp_ns  # noqa: E402


def lags_ms(items, since_ns):
    """(arrival − stamp) [ms] of raw-received messages stamped after ``since_ns``: the arrival in
    this process's monotonic clock shifted to the system clock."""
    from rclpy.serialization import deserialize_message
    off = time.time_ns() - time.monotonic_ns()
    out = []
    for r, raw, kind in items:
        t = stamp_ns(deserialize_message(raw, kind).header.stamp)
        if t >= since_ns:
            out.append((r + off - t) * 1e-6)
    return np.array(out)


def run_case(sample_hz, cloud_hz, seconds, cache_dir, sample_transport=False):
    servo = start_node("efw_ros.ros.servo_node", {"publish_rate_hz": float(sample_hz)})
    wing = start_node("efw_ros.ros.wing_node", {"input": "joint_states", "publish_rate_hz": float(cloud_hz),
                                                "cache_dir": cache_dir})
    ros = RosHarness("bench_joint_state_input")
    try:
        points = ros.subscribe("wing/points", PointCloud2, 1000, raw=True)
        joints = ros.subscribe("joint_states", JointState, 5000, raw=True) if sample_transport else None
        sine = ros.publisher("flap_sine_cmd", Float64MultiArray, 10)
        if not ros.wait_for(lambda: len(points) >= 5 and sine.get_subscription_count() >= 1, 60):
            raise RuntimeError(wing.output())
        sine.publish(Float64MultiArray(data=[0.5236, 1.0]))
        time.sleep(1.0)
        since = time.time_ns()
        c0, t0 = wing.cpu_seconds(), time.monotonic()
        time.sleep(seconds)
        cpu = 100.0 * (wing.cpu_seconds() - c0) / (time.monotonic() - t0)
        lp = lags_ms([(r, m, PointCloud2) for r, m in points.items], since)
        lj = lags_ms([(r, m, JointState) for r, m in joints.items], since) if joints else np.full(1, np.nan)
        if lp.size == 0 or lj.size == 0:
            raise RuntimeError(f"no messages in the window ({lp.size} clouds, {lj.size} samples):\n"
                               f"{wing.output()[-2000:]}\n{servo.output()[-2000:]}")
        n_pts = len(lp)
        return dict(cpu=cpu, n=n_pts, rate=n_pts / seconds, p50=np.percentile(lp, 50), p99=np.percentile(lp, 99),
                    max=lp.max(), j50=np.percentile(lj, 50), j99=np.percentile(lj, 99),
                    rejected="rejected" in wing.output())
    finally:
        ros.close()
        servo.close()
        wing.close()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--sample-hz", type=float, nargs="+", default=[1000.0])
    ap.add_argument("--cloud-hz", type=float, default=100.0)
    ap.add_argument("--sample-transport", action="store_true", help="also the joint_states' own lag")
    args = ap.parse_args(argv)
    cache_dir = os.environ.get("EFW_CACHE_DIR", "")
    print("| samples | clouds | wing CPU | clouds received | lag p50 | lag p99 | lag max | sample transport p50 / p99 |")
    print("|---|---|---|---|---|---|---|---|")
    for hz in args.sample_hz:
        r = run_case(hz, args.cloud_hz, args.seconds, cache_dir, args.sample_transport)
        print(f"| {hz:g} Hz | {args.cloud_hz:g} Hz | {r['cpu']:.1f} % | {r['rate']:.1f} /s | {r['p50']:.2f} ms | "
              f"{r['p99']:.2f} ms | {r['max']:.2f} ms | {r['j50']:.2f} / {r['j99']:.2f} ms |"
              + (" (samples rejected!)" if r["rejected"] else ""))


if __name__ == "__main__":
    main()
