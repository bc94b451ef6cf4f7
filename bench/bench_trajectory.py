"""servo_node and wing_node under a stream of joint_trajectory messages at 200 Hz (what an MPC or a
flapping controller streaming a short horizon does): each message 5 quintic points over 25 ms
(stamp 0: from arrival, replacing the rest of the previous one), so 6 segments per message.
Prints the core's cost per message in this process, each node's CPU (from /proc/<pid>/stat) with the stream and with a plain hold over the
same window, the segments per second, the latency from publishing a message to receiving (here)
the servo's handling of it (the issue time its segments carry, on the same system clock; median,
99th percentile, max), and whether the wing re-synchronised (a segment missed) or warned.

    .venv/bin/python bench/bench_trajectory.py [--seconds 5] [--rate 200]

The nodes run as separate processes next to this one (servo_node at 200 Hz joint_states, the
default wing_node at 100 Hz).
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import _rosenv  # noqa: E402,F401  (sys.path, ROS environment: before rclpy)
import numpy as np
from builtin_interfaces.msg import Duration  # noqa: E402
from nodetools import RosHarness, start_node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from efw_ros.interfaces.wire import decode_segment  # noqa: E402

SEGMENT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
N_POINTS, HORIZON_S = 5, 0.025


def message(t_s: float) -> JointTrajectory:
    """A 25 ms horizon of a 3 Hz, 0.3 rad flapping motion from t_s on (quintic: p, v, a)."""
    w = 2 * math.pi * 3.0
    msg = JointTrajectory()
    msg.joint_names = ["flap"]
    for k in range(1, N_POINTS + 1):
        tf = k * HORIZON_S / N_POINTS
        t = t_s + tf
        ns = int(round(tf * 1e9))
        msg.points.append(JointTrajectoryPoint(
            positions=[0.3 * math.sin(w * t)], velocities=[0.3 * w * math.cos(w * t)],
            accelerations=[-0.3 * w * w * math.sin(w * t)], time_from_start=Duration(sec=0, nanosec=ns)))
    return msg


def cpu(procs, seconds, during=None):
    c0, t0 = [p.cpu_seconds() for p in procs], time.monotonic()
    if during is not None:
        during(seconds)
    else:
        time.sleep(seconds)
    dt = time.monotonic() - t0
    return [100.0 * (p.cpu_seconds() - c) / dt for p, c in zip(procs, c0)]


def core_cost_us(n: int = 400) -> tuple:
    """In this process: µs per message of what servo_node does with one (decode, the pieces from
    the input's state, the 6 exact segments of a servo-only Timeline, their encoding)."""
    from efw_ros.core.servo import Servo
    from efw_ros.core.timeline import Timeline
    from efw_ros.core.trajectory import schedule_trajectory
    from efw_ros.interfaces.wire import decode_joint_trajectory
    from efw_ros.ros.messages import encode_segment
    e = np.zeros(0)
    tl = Timeline(Servo(0.5, 6.0), e, e, e, max_segments=2048)
    msgs = [message(k * 0.005) for k in range(n)]
    t0 = time.perf_counter()
    n_segs = 0
    for k, m in enumerate(msgs):
        tr = decode_joint_trajectory(m, "flap", 1000)
        t = 10 ** 9 + k * 5_000_000
        segs = schedule_trajectory(tl, t, tr.time_from_start, tr.positions, tr.velocities, tr.accelerations,
                                   max_angle=1.5, max_scheduled=1024, after_ns=t)
        for seg in segs:
            encode_segment(seg, t)
        n_segs += len(segs)
    return 1e6 * (time.perf_counter() - t0) / n, n_segs / n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--rate", type=float, default=200.0, help="joint_trajectory messages per second")
    args = ap.parse_args(argv)
    us, per = core_cost_us()
    print(f"core, in process: {us:.0f} µs per joint_trajectory message ({per:.0f} segments: decode, pieces, "
          f"exact segments, encoding) = {us * args.rate / 1e4:.1f} % of a CPU at {args.rate:g} Hz")
    print(f"load average before the node run: {os.getloadavg()[0]:.1f}")
    cache = os.environ.get("EFW_CACHE_DIR", str(Path.home() / ".cache" / "efw_ros"))
    servo = start_node("efw_ros.ros.servo_node", {"publish_rate_hz": 200.0})
    wing = start_node("efw_ros.ros.wing_node", {"cache_dir": cache})
    ros = RosHarness("bench_trajectory")
    try:
        segs = ros.subscribe("servo/segment", Float64MultiArray, SEGMENT_QOS, raw=True)
        modal = ros.subscribe("wing/modal_state", JointState, 100, raw=True)
        pub = ros.publisher("joint_trajectory", JointTrajectory, QoSProfile(depth=1000))
        assert ros.wait_for(lambda: len(modal) >= 5 and pub.get_subscription_count() >= 1, 120), \
            servo.output() + wing.output()
        time.sleep(1.0)
        idle = cpu([servo, wing], args.seconds)
        sent = []

        def stream(seconds):
            period = 1.0 / args.rate
            t_start = time.monotonic()
            k = 0
            while time.monotonic() - t_start < seconds:
                target = t_start + k * period
                time.sleep(max(0.0, target - time.monotonic()))
                sent.append(time.time_ns())
                pub.publish(message(k * period))
                k += 1
        n_before = len(segs)
        busy = cpu([servo, wing], args.seconds, stream)
        ros.wait_for(lambda: len(segs) - n_before >= 6 * len(sent), 10.0)
        decoded = [decode_segment(m) for m in segs.decoded(Float64MultiArray)[n_before:]]
        # each message's segments carry the servo's clock at its arrival (the issue time); the
        # node clock is the system clock here, as is ``sent``
        issued = sorted({s.issued_ns for s in decoded})
        lat = np.array([(i - s) * 1e-6 for s, i in zip(sent, issued)]) if len(issued) == len(sent) else None
        firsts = issued
        print(f"\njoint_trajectory at {args.rate:g} Hz ({N_POINTS} quintic points over {HORIZON_S * 1e3:g} ms each, "
              f"stamp 0), {args.seconds:g} s, {os.cpu_count()} CPUs")
        print(f"{'':<28} {'servo_node CPU %':>17} {'wing_node CPU %':>16}")
        print(f"{'holding (no commands)':<28} {idle[0]:>17.1f} {idle[1]:>16.1f}")
        print(f"{'trajectory stream':<28} {busy[0]:>17.1f} {busy[1]:>16.1f}")
        print(f"messages sent {len(sent)}, distinct issue times received {len(firsts)}, segments {len(decoded)} "
              f"({len(decoded) / args.seconds:.0f}/s)")
        if lat is not None:
            print(f"publish -> handled by servo_node (its issue time): median {np.median(lat):.2f} ms, "
                  f"p99 {np.percentile(lat, 99):.2f} ms, max {lat.max():.2f} ms")
        out = wing.output()
        print(f"wing warnings: {sum('[WARN]' in ln for ln in out.splitlines())} "
              f"(re-synchronised: {sum('not where this node' in ln for ln in out.splitlines())}); "
              f"servo rejections: {sum('rejected' in ln for ln in servo.output().splitlines())}")
    finally:
        ros.close()
        servo.close()
        wing.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
