"""servo_node and wing_node under a stream of joint_trajectory messages at 200 Hz (what an MPC or a
flapping controller streaming a short horizon does): each message 5 quintic points over 25 ms
(stamp 0: from arrival, replacing the rest of the previous one), so 6 pieces per message, most
of them replaced by the next message before they start (servo_node builds and publishes a piece
only shortly before it starts: ``PieceQueue``).
Prints the core's cost per message in this process, each node's CPU (from /proc/<pid>/stat) with
the stream and with a plain hold over the same window, the segments per second, the latency from
publishing a message to the servo's handling of it (the issue time of its first segment, which
starts then) and to the DDS receipt here of that segment (both on the same system clock; median,
99th percentile, max), and whether the wing re-synchronised (a segment missed) or warned.
``--at-once`` measures the core's cost with every piece built at arrival as well (the servo
before ``PieceQueue``).

    .venv/bin/python bench/bench_trajectory.py [--seconds 5] [--rate 200]

The nodes run as separate processes next to this one (servo_node at 200 Hz joint_states, the
default wing_node at 100 Hz). This process sends from one thread and takes the segments between
sends (no executor thread: its GIL would delay the sends and count as latency).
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
import rclpy  # noqa: E402
from builtin_interfaces.msg import Duration  # noqa: E402
from nodetools import start_node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from efw_ros.interfaces.wire import decode_segment  # noqa: E402
from efw_ros.ros.intake import take_pending  # noqa: E402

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


def core_cost_us(n: int = 400, at_once: bool = False) -> tuple:
    """In this process: µs per message of what servo_node does with one (decode, the pieces from
    the input's state, the exact segments of a servo-only Timeline, their encoding), and the
    segments built per message: messages 5 ms apart, the pieces released as servo_node's 200 Hz
    tick does (default trajectory_lead_ms 0: one period ahead), or all built at arrival (``at_once``)."""
    from efw_ros.core.servo import Servo
    from efw_ros.core.timeline import Timeline
    from efw_ros.core.trajectory import PieceQueue, schedule_trajectory
    from efw_ros.interfaces.wire import decode_joint_trajectory
    from efw_ros.ros.messages import encode_segment
    e = np.zeros(0)
    tl = Timeline(Servo(0.5, 6.0), e, e, e, max_segments=2048)
    queue = PieceQueue(tl)
    msgs = [message(k * 0.005) for k in range(n)]
    t0 = time.perf_counter()
    n_segs = 0
    for k, m in enumerate(msgs):
        tr = decode_joint_trajectory(m, "flap", 1000)
        t = 10 ** 9 + k * 5_000_000
        if at_once:
            segs = schedule_trajectory(tl, t, tr.time_from_start, tr.positions, tr.velocities, tr.accelerations,
                                       max_angle=1.5, max_scheduled=1024, after_ns=t)
        else:
            segs = queue.release(t, t)
            segs += queue.trajectory(t, tr.time_from_start, tr.positions, tr.velocities, tr.accelerations, now_ns=t,
                                     max_angle=1.5, max_scheduled=1024)
            segs += queue.release(t + 5_000_000, t)
        for seg in segs:
            encode_segment(seg, t)
        n_segs += len(segs)
    return 1e6 * (time.perf_counter() - t0) / n, n_segs / n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--rate", type=float, default=200.0, help="joint_trajectory messages per second")
    ap.add_argument("--at-once", action="store_true", help="also the core's cost with every piece built at arrival")
    ap.add_argument("--lead-ms", type=float, default=None, help="servo_node's trajectory_lead_ms (default: its own)")
    args = ap.parse_args(argv)
    core_cost_us(50)                                                   # warm up
    for label, at_once in (("pieces when due", False),) + ((("all at arrival", True),) if args.at_once else ()):
        us, per = core_cost_us(at_once=at_once)
        print(f"core, in process, {label}: {us:.0f} µs per joint_trajectory message ({per:.1f} segments: decode, "
              f"pieces, exact segments, encoding) = {us * args.rate / 1e4:.1f} % of a CPU at {args.rate:g} Hz")
    print(f"load average before the node run: {os.getloadavg()[0]:.1f}")
    cache = os.environ.get("EFW_CACHE_DIR", str(Path.home() / ".cache" / "efw_ros"))
    servo_params = {"publish_rate_hz": 200.0}
    if args.lead_ms is not None:
        servo_params["trajectory_lead_ms"] = float(args.lead_ms)
    servo = start_node("efw_ros.ros.servo_node", servo_params)
    wing = start_node("efw_ros.ros.wing_node", {"cache_dir": cache})
    # one thread, no executor: the segments are taken between sends (an executor thread here would
    # hold the GIL while this loop wants to send, and that wait would count as the servo's latency)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("bench_trajectory", context=ctx)
    try:
        n_max = int(args.seconds * args.rate * (N_POINTS + 1)) + 2000     # every piece published: the bound
        seg_sub = node.create_subscription(Float64MultiArray, "servo/segment", lambda _m: None,
                                           QoSProfile(depth=n_max, reliability=ReliabilityPolicy.RELIABLE,
                                                      durability=DurabilityPolicy.TRANSIENT_LOCAL), raw=True)
        modal_sub = node.create_subscription(JointState, "wing/modal_state", lambda _m: None, 100, raw=True)
        pub = node.create_publisher(JointTrajectory, "joint_trajectory", QoSProfile(depth=1000))
        segs, modal = [], []
        end = time.monotonic() + 120
        while not (len(modal) >= 5 and pub.get_subscription_count() >= 1):
            assert time.monotonic() < end and servo.alive() and wing.alive(), servo.output() + wing.output()
            time.sleep(0.05)
            modal.extend(take_pending(modal_sub))
        time.sleep(1.0)
        idle = cpu([servo, wing], args.seconds)
        segs.extend(take_pending(seg_sub, with_info=True))
        n_before = len(segs)
        sent = []

        def stream(seconds):
            period = 1.0 / args.rate
            t_start = time.monotonic()
            k = 0
            while time.monotonic() - t_start < seconds:
                target = t_start + k * period
                msg = message(k * period)            # built before the send time is taken
                time.sleep(max(0.0, target - time.monotonic()))
                sent.append(time.time_ns())
                pub.publish(msg)
                k += 1
                segs.extend(take_pending(seg_sub, with_info=True))
        busy = cpu([servo, wing], args.seconds, stream)
        time.sleep(0.5)                                # the last message's pieces and hold
        segs.extend(take_pending(seg_sub, with_info=True))
        decoded = [(decode_segment(deserialize_message(m, Float64MultiArray)), info["received_timestamp"])
                   for m, info in segs[n_before:]]
        # each message's first piece starts at its arrival and is issued then (t0 = issue time, a
        # polynomial; the later pieces are issued before their t0); the node clock is the system
        # clock here, as is ``sent`` and the DDS receipt time
        first_receipt = {seg.issued_ns: received for seg, received in decoded
                         if seg.t0_ns == seg.issued_ns and seg.command.degree > 0}
        issued = sorted(first_receipt)
        lat = lat_rx = None
        if len(issued) == len(sent):
            lat = np.array([(i - s) * 1e-6 for s, i in zip(sent, issued)])
            lat_rx = np.array([(first_receipt[i] - s) * 1e-6 for s, i in zip(sent, issued)])
        lead = "default" if args.lead_ms is None else f"{args.lead_ms:g} ms"
        print(f"\njoint_trajectory at {args.rate:g} Hz ({N_POINTS} quintic points over {HORIZON_S * 1e3:g} ms each, "
              f"stamp 0), {args.seconds:g} s, {os.cpu_count()} CPUs; load average {os.getloadavg()[0]:.1f}; "
              f"trajectory_lead_ms {lead}")
        print(f"{'':<28} {'servo_node CPU %':>17} {'wing_node CPU %':>16}")
        print(f"{'holding (no commands)':<28} {idle[0]:>17.1f} {idle[1]:>16.1f}")
        print(f"{'trajectory stream':<28} {busy[0]:>17.1f} {busy[1]:>16.1f}")
        print(f"messages sent {len(sent)}, first pieces received {len(issued)}, segments {len(decoded)} "
              f"({len(decoded) / args.seconds:.0f}/s, {len(decoded) / max(1, len(sent)):.2f} per message)")
        if lat is not None:
            print(f"publish -> handled by servo_node (its issue time): median {np.median(lat):.2f} ms, "
                  f"p99 {np.percentile(lat, 99):.2f} ms, max {lat.max():.2f} ms")
            print(f"publish -> its first segment received here (DDS receipt): median {np.median(lat_rx):.2f} ms, "
                  f"p99 {np.percentile(lat_rx, 99):.2f} ms, max {lat_rx.max():.2f} ms")
        out = wing.output()
        print(f"wing warnings: {sum('[WARN]' in ln for ln in out.splitlines())} "
              f"(re-synchronised: {sum('not where this node' in ln for ln in out.splitlines())}); "
              f"servo rejections: {sum('rejected' in ln for ln in servo.output().splitlines())}")
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        servo.close()
        wing.close()
    return 0

if __name__ == "__main__":
    sys.exit(main())
