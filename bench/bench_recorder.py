#!/usr/bin/env python3
"""efw record throughput: 416-point PointCloud2 (6.7 kB) published at 1, 2 and 5 kHz for a few
seconds (reliable, keep last 1000) into the recorder (a separate process, mcap and sqlite3);
prints the rate reached by the publisher, the messages in the bag and the recorder's CPU load.

    .venv/bin/python bench/bench_recorder.py [--seconds 3] [--rates 1000 2000 5000]

Runs on loopback in its own ROS domain (ROS_DOMAIN_ID=ROS_DOMAIN_ID or 77).
"""
import argparse
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", "77")
os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="efw_bench_log_"))

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import PointCloud2, PointField  # noqa: E402

from efw_ros.analysis.bag import read_bag  # noqa: E402

CLK_TCK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        s = f.read()
    fields = s[s.rindex(")") + 2:].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def cloud(k: int) -> PointCloud2:
    msg = PointCloud2()
    msg.height, msg.width = 1, 416
    msg.fields = [PointField(name=c, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, c in enumerate("xyzw")]
    msg.point_step, msg.row_step, msg.is_dense = 16, 16 * 416, True
    d = np.zeros((416, 4), np.float32)
    d[:, 3] = k
    msg.data = d.tobytes()
    msg.header.stamp.sec = k
    return msg


def one(node, rate: float, seconds: float, storage: str, work: Path):
    bag = work / f"bag_{storage}_{int(rate)}"
    rec = subprocess.Popen([sys.executable, "-m", "efw_ros.cli", "record", "--out", str(bag), "--storage", storage,
                            "wing/points"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
    lines = []
    threading.Thread(target=lambda: lines.extend(rec.stdout), daemon=True).start()
    pub = node.create_publisher(PointCloud2, "wing/points", QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    end = time.monotonic() + 30
    while pub.get_subscription_count() < 1 and time.monotonic() < end:
        time.sleep(0.01)
    time.sleep(0.3)
    n = int(rate * seconds)
    msgs = [cloud(k) for k in range(n)]
    cpu0 = cpu_seconds(rec.pid)
    t0 = time.perf_counter()
    for k, m in enumerate(msgs):
        pub.publish(m)
        target = t0 + (k + 1) / rate
        while time.perf_counter() < target:
            pass
    elapsed = time.perf_counter() - t0
    acked = pub.wait_for_all_acked(Duration(seconds=10))
    time.sleep(0.3)
    cpu = cpu_seconds(rec.pid) - cpu0
    rec.send_signal(signal.SIGINT)
    rec.wait(30)
    node.destroy_publisher(pub)
    got = read_bag(bag).counts.get("/wing/points", 0)
    return n / elapsed, n, got, acked, cpu / elapsed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--rates", type=float, nargs="+", default=[1000.0, 2000.0, 5000.0])
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("bench_recorder_pub")
    work = Path(tempfile.mkdtemp(prefix="efw_bench_rec_"))
    print(f"{'storage':>8} {'target Hz':>10} {'reached Hz':>11} {'published':>10} {'in bag':>8} {'lost':>6} "
          f"{'recorder CPU':>13}")
    try:
        for storage in ("mcap", "sqlite3"):
            for rate in args.rates:
                reached, n, got, acked, load = one(node, rate, args.seconds, storage, work)
                print(f"{storage:>8} {rate:>10.0f} {reached:>11.0f} {n:>10d} {got:>8d} {n - got:>6d} {100 * load:>12.0f}%"
                      + ("" if acked else "  (not all acknowledged)"), flush=True)
    finally:
        node.destroy_node()
        rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
