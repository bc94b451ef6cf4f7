"""Per-sample cost of each wing_node output (ros/wing_outputs.py), and what the mesh costs the node.

1. In process (a real rclpy node and publishers, no subscriber; the paper's wing, 416 nodes,
   10 modes, 375 elements): µs per call of the closed-form state (for scale), the kinematics,
   and each output's publish from the pre-serialised template: wing/points, wing/modal_state,
   wing/hinge_wrench (HingeLoads.wrench included), wing/mesh (2250 vertices), plus the same
   messages built field by field and published as objects (what the templates replace).
   Medians of 7 rounds.
2. The running node: two wing_node processes fed by one servo_node (a 2 Hz sine), one with
   mesh_rate_hz 20 and one with 0, at publish_rate_hz 100 and 1000; CPU from /proc over the same
   windows (several, alternating nothing: both run at once, so the machine's load hits both).

    .venv/bin/python bench/bench_outputs.py [--seconds 6] [--windows 3] [--no-nodes]

The machine is shared (2 CPUs, other jobs): the figures move by tens of percent between runs.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
import timeit
from pathlib import Path

import _rosenv  # noqa: E402,F401  (sys.path, ROS environment: before rclpy)
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from sensor_msgs.msg import JointState, PointCloud2  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from visualization_msgs.msg import Marker  # noqa: E402

from efw_ros.core.hinge import HingeLoads  # noqa: E402
from efw_ros.core.model_sources import wing_modal_model  # noqa: E402
from efw_ros.core.resources import installed_config  # noqa: E402
from efw_ros.core.scenario import load_scenario  # noqa: E402
from efw_ros.core.surface import default_color_range, quad_elements  # noqa: E402
from efw_ros.ros.messages import joint_state, point_cloud, triangle_marker, wrench_stamped  # noqa: E402
from efw_ros.ros.qos import mesh_qos, output_qos  # noqa: E402
from efw_ros.ros.wing_outputs import WingOutputs  # noqa: E402


def per_call_us(fn, number):
    return statistics.median(timeit.repeat(fn, number=number, repeat=7)) / number * 1e6


def in_process(cache_dir):
    model = wing_modal_model(cache_dir=cache_dir)
    tl = load_scenario(installed_config("scenario_paper.yaml")).timeline(model)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("bench_outputs", context=ctx)
    try:
        outs = WingOutputs.for_model(node, model, frame_id="wing_hinge", side="right", points_qos=output_qos(),
                                     state_qos=output_qos(), mesh_qos=mesh_qos(), period_ns=10_000_000, mesh_every=1,
                                     color_range=default_color_range(model), elements=quad_elements(model))
        by_type = {type(o).__name__: o for o in outs.outputs}
        t = 1_234_567_890
        s = outs.publish(t, tl.rows_at(t))  # fills the shared sample
        rows = [("Timeline.rows_at (one instant, the state)", per_call_us(lambda: tl.rows_at(t), 3000))]
        kin = outs.kinematics
        rows.append(("kinematics (WingKinematics.update)", per_call_us(lambda: kin.update(s.eta, s.gamma), 5000)))
        rows.append(("wing/points (template: copy + publish)", per_call_us(lambda: by_type["CloudOutput"].publish(s), 5000)))
        rows.append(("wing/modal_state (template)", per_call_us(lambda: by_type["ModalStateOutput"].publish(s), 5000)))
        rows.append(("wing/hinge_wrench (template: copy + publish)",
                     per_call_us(lambda: by_type["WrenchOutput"].publish(s), 5000)))
        mesh = by_type["MeshOutput"]
        mesh_us = per_call_us(lambda: mesh.publish(s), 300)
        rows.append(("wing/mesh (2250 vertices, template)", mesh_us))
        mesh.every = 10 ** 9                # not due at t: the sample without the mesh
        rows.append(("a sample without the mesh: state + kinematics + three outputs",
                     per_call_us(lambda: outs.publish(t, tl.rows_at(t)), 3000)))
        ts = t + 10_000_000 * np.arange(16, dtype=np.int64)
        rows.append(("a block of 16 samples (Timeline.evaluate + WingSampler.block), per sample",
                     per_call_us(lambda: outs.sampler.block(ts, tl.evaluate(ts)[0]), 300) / 16))
        block = outs.sampler.block(ts, tl.evaluate(ts)[0])
        rows.append(("a sample from a block: three outputs (publish_block)",
                     per_call_us(lambda: outs.publish_block(block, 3), 3000)))
        # the same messages built the normal way and published as objects
        pubs = {k: node.create_publisher(c, f"bench_object/{k}", output_qos())
                for k, c in (("points", PointCloud2), ("modal", JointState), ("wrench", WrenchStamped),
                             ("mesh", Marker))}
        names = [f"mode_{r + 1}" for r in range(model.n_modes)]
        loads = HingeLoads.from_model(model)
        xyz, w = s.cloud[:, :3].astype(float), s.w
        verts, cols = mesh._mesh.vertices(s.cloud), mesh._mesh.colors(s.w)
        obj = [
            ("object wing/points (point_cloud + publish)",
             per_call_us(lambda: pubs["points"].publish(point_cloud(t, "wing_hinge", xyz, w)), 2000)),
            ("object wing/modal_state (joint_state + publish)",
             per_call_us(lambda: pubs["modal"].publish(joint_state(t, names, s.eta, s.eta_dot, "wing_hinge")), 2000)),
            ("object wing/hinge_wrench (wrench + wrench_stamped + publish)",
             per_call_us(lambda: pubs["wrench"].publish(wrench_stamped(
                 t, "wing_hinge", loads.wrench(s.gamma, s.gamma_dot, s.gamma_ddot, s.eta, s.eta_dot))), 2000)),
            ("object wing/mesh (triangle_marker, Point objects + publish)",
             per_call_us(lambda: pubs["mesh"].publish(triangle_marker(t, "wing_hinge", verts, cols)), 20)),
        ]
        return rows, obj, mesh_us
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def node_cpu(cache_dir, rate, seconds, windows):
    from nodetools import RosHarness, start_node
    servo = start_node("efw_ros.ros.servo_node", {})
    wings = {m: start_node("efw_ros.ros.wing_node", {"cache_dir": cache_dir, "publish_rate_hz": float(rate),
                                                     "mesh_rate_hz": m, "segment_topic": "/servo/segment"},
                           remap={"__ns": f"/mesh{int(m)}"}) for m in (20.0, 0.0)}
    ros = RosHarness("bench_outputs_nodes")
    try:
        pts = {m: ros.subscribe(f"/mesh{int(m)}/wing/points", PointCloud2, 100, raw=True) for m in wings}
        sine = ros.publisher("flap_sine_cmd", Float64MultiArray, 10)
        if not ros.wait_for(lambda: all(len(b) >= 5 for b in pts.values()) and sine.get_subscription_count() >= 1, 120):
            raise RuntimeError("nodes did not start:\n" + "\n".join(p.output() for p in wings.values()))
        sine.publish(Float64MultiArray(data=[0.3, 2.0]))
        time.sleep(1.0)
        out = {m: [] for m in wings}
        for _ in range(windows):
            c0 = {m: p.cpu_seconds() for m, p in wings.items()}
            t0 = time.monotonic()
            time.sleep(seconds)
            dt = time.monotonic() - t0
            for m, p in wings.items():
                out[m].append(100.0 * (p.cpu_seconds() - c0[m]) / dt)
        return out, os.getloadavg()
    finally:
        ros.close()
        servo.close()
        for p in wings.values():
            p.close()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=6.0, help="CPU window [s]")
    ap.add_argument("--windows", type=int, default=3, help="CPU windows per rate")
    ap.add_argument("--no-nodes", action="store_true", help="in-process figures only")
    args = ap.parse_args(argv)
    cache = os.environ.get("EFW_CACHE_DIR") or str(Path(tempfile.gettempdir()) / "efw_bench_cache")
    rows, obj, mesh_us = in_process(cache)
    print("wing_node outputs, per call in process (µs, median of 7 rounds; paper wing: 416 nodes, 10 modes)")
    for label, us in rows + obj:
        print(f"  {label:<62} {us:9.1f}")
    for rate in (100, 1000):
        print(f"  mesh at 20 Hz amortised over a {rate} Hz cloud: {mesh_us * 20 / rate:.2f} µs per sample")
    if args.no_nodes:
        return 0
    print(f"\nthe running wing_node, mesh_rate_hz 20 vs 0 (same windows of {args.seconds:g} s; CPU % of one core)")
    for rate in (100, 1000):
        cpu, load = node_cpu(cache, rate, args.seconds, args.windows)
        on, off = cpu[20.0], cpu[0.0]
        diff = [a - b for a, b in zip(on, off)]
        print(f"  {rate:>5} Hz: mesh 20 Hz {min(on):5.1f}-{max(on):5.1f} %, no mesh {min(off):5.1f}-{max(off):5.1f} %, "
              f"difference {min(diff):+5.1f} to {max(diff):+5.1f} % (per window: "
              f"{', '.join(f'{d:+.1f}' for d in diff)}); load {load[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
