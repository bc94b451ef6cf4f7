"""wing_node: the elastic wing's response to the servo, as a ROS 2 node.

At start it builds the modal model (``wing_config`` through the cached FEM solve, or
``modes_file``), keeps the first ``n_modes`` modes with damping ``modal_damping``. It chains the
servo's segments (``servo/segment``) into its own ``Timeline`` — the exact closed form of the
servo (Eq. 17) and the modes (Eq. 15) per segment, no numerical integration — and publishes at
``publish_rate_hz`` the deformed wing as ``wing/points`` (PointCloud2 x, y, z, w in REP 103,
Eq. 58–62) and ``wing/modal_state`` (JointState mode_1..mode_n: η_r, η̇_r), stamped with the
exact evaluation time. Nothing is published before the first segment. Topics, QoS, parameters,
frames: docs/nodes.md.
"""
from __future__ import annotations

import sys
from collections import deque

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64MultiArray

from ..core.errors import InputError
from ..core.kinematics import deformed_wing
from ..core.model_sources import wing_modal_model
from ..core.timeline import NOT_AT_REST, RESTARTED, RESYNCHRONISED, TRUNCATED, SegmentFollower
from ..interfaces import topics
from ..interfaces.wire import decode_segment
from .messages import joint_state, point_cloud
from .parameters import declare
from .publication import HISTORY, sample_grid
from .qos import output_qos, segment_subscription_qos
from .runner import run_node

NODE_NAME = "wing_node"
SEGMENT_QUEUE = 10_000  # keep-last depth of the segment subscription: 10 s of 1 kHz commands can wait, none is lost


class WingNode(Node):
    """Thin ROS wrapper: a Timeline with the wing's modes, fed by the servo's segments."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        p = {}
        p["wing_config"] = declare(self, "wing_config", "",
                                   "wing YAML for the FEM modal solve; empty: the installed config/rrs_wing.yaml "
                                   "(restart)", read_only=True)
        p["modes_file"] = declare(self, "modes_file", "",
                                  "modal model file instead of wing_config: .npz (efw modes --out) or a CalculiX "
                                  ".frd/.dat result with mode shapes (restart)", read_only=True)
        p["n_modes"] = declare(self, "n_modes", 10, "number of modes kept (restart)", low=1, high=200, read_only=True)
        p["modal_damping"] = declare(self, "modal_damping", [0.07],
                                     "modal damping ratios ζ_r: one value or one per mode (restart)",
                                     read_only=True, array_of=float)
        p["publish_rate_hz"] = declare(self, "publish_rate_hz", 100.0, "wing/points and wing/modal_state rate [Hz] "
                                       "(restart)", low=0.1, high=10000.0, read_only=True)
        p["frame_id"] = declare(self, "frame_id", "wing_hinge", "frame of wing/points: REP 103 at the hinge (restart)",
                                read_only=True)
        p["points_qos"] = declare(self, "points_qos", "reliable",
                                  "wing/points QoS: 'reliable' or 'sensor_data' (best effort) (restart)", read_only=True)
        p["segment_topic"] = declare(self, "segment_topic", topics.SEGMENT, "servo segment topic (restart)",
                                     read_only=True)
        p["cache_dir"] = declare(self, "cache_dir", "", "modal-solve cache; empty: $EFW_CACHE_DIR or "
                                 "~/.cache/efw_ros (restart)", read_only=True)
        points_qos = output_qos(p["points_qos"])  # validates the name
        if not p["frame_id"]:
            raise InputError("frame_id", "must not be empty")
        model = wing_modal_model(p["wing_config"], p["modes_file"], p["n_modes"], p["modal_damping"], p["cache_dir"])
        self._shapes = np.ascontiguousarray(model.shapes)
        self._nodes = np.ascontiguousarray(model.nodes)
        self._frame_id = p["frame_id"]
        self._mode_names = tuple(f"mode_{r + 1}" for r in range(model.n_modes))
        self._follower = SegmentFollower.from_model(model, max_segments=HISTORY)
        self._last_ns = -1  # newest evaluation time
        self._pending = deque()  # decoded segments not yet in the timeline (chained at the next tick)
        self._published = False

        self._points_pub = self.create_publisher(PointCloud2, topics.POINTS, points_qos)
        self._modal_pub = self.create_publisher(JointState, topics.MODAL_STATE,
                                                output_qos("reliable"))
        self.create_subscription(Float64MultiArray, p["segment_topic"], self._on_segment,
                                 segment_subscription_qos(SEGMENT_QUEUE))
        self._grid = sample_grid(self, p["publish_rate_hz"])
        self.create_timer(1.0 / p["publish_rate_hz"], self._tick)
        self.get_logger().info(
            f"{model.n_modes} modes ({model.source}, f1={model.frequencies_hz[0]:.4g} Hz), {model.n_nodes} nodes; "
            f"publishing at {p['publish_rate_hz']} Hz once {p['segment_topic']} arrives")

    # -- timeline ------------------------------------------------------------------------------
    @property
    def resynchronised(self) -> int:
        """Segments whose servo state disagreed with the wing's (one was missed)."""
        return self._follower.resynchronised

    def _on_segment(self, msg):
        try:
            self._pending.append(decode_segment(msg))
        except InputError as exc:
            self.get_logger().warning(f"ignored a malformed segment: {exc}")

    def _apply_pending(self):
        """Chain every segment received since the last tick, in order, exactly."""
        while self._pending:
            self._apply(self._pending.popleft())

    def _apply(self, seg):
        """Chain ``seg`` into the one Timeline (``timeline.SegmentFollower``) and log what that took."""
        log = self.get_logger()
        tl = self._follower.timeline
        events = self._follower.follow(seg)
        if NOT_AT_REST in events:
            log.warning(f"first segment (t0={seg.t0_ns} ns) does not start at rest: the modal state before it "
                        "is unknown, starting the modes at rest")
        if RESTARTED in events:
            log.warning(f"segment t0={seg.t0_ns} ns is older than the kept history (from {tl.start_ns} ns; clock "
                        "jumped back?): restarting from it with the modes at rest")
        if TRUNCATED in events:
            log.warning(f"segment t0={seg.t0_ns} ns is older than the current one (clock jumped back?): "
                        "continuing from the history's state there", throttle_duration_sec=1.0)
        if RESYNCHRONISED in events:
            log.warning(f"segment t0={seg.t0_ns} ns starts at γ={seg.gamma0!r}, γ̇={seg.gamma_dot0!r}, not where this "
                        "node's servo state was (a segment was missed?): taking the servo state from the segment "
                        f"({self.resynchronised} so far)", throttle_duration_sec=1.0)

    def _jump_back(self, now: int) -> None:
        """The clock went back to ``now``: ``Timeline.clock_jumped_back`` decides (the history's
        state there until the servo's next segment, or a restart at rest before the kept history,
        as the servo does and publishes)."""
        tl = self._follower.timeline
        start = tl.start_ns
        if tl.clock_jumped_back(now, self._last_ns) == TRUNCATED:
            self.get_logger().warning(f"clock jumped back from {self._last_ns} ns to {now} ns: continuing from the "
                                      "history's state there")
        else:
            self.get_logger().warning(f"clock jumped back from {self._last_ns} ns to {now} ns, before the kept history "
                                      f"(from {start} ns): restarting at rest holding γ={tl.last.gamma0:.6g} rad")
        self._grid.restart(now)

    # -- output --------------------------------------------------------------------------------
    def _tick(self):
        self._apply_pending()
        if self._follower.timeline is None:
            return
        now = int(self.get_clock().now().nanoseconds)
        if now < self._last_ns:
            self._jump_back(now)
        self._last_ns = now
        for t in self._grid.due(now):
            try:
                st = self._follower.timeline.state(t)
            except InputError as exc:  # before the first segment or the kept history: nothing to publish
                if self._published:
                    self.get_logger().warning(f"sample at {t} ns not published: {exc}", throttle_duration_sec=1.0)
                continue
            self._published = True
            eta = np.asarray(st.eta, dtype=float)
            xyz, w = deformed_wing(self._nodes, self._shapes, eta, float(st.gamma))
            self._points_pub.publish(point_cloud(t, self._frame_id, xyz, w))
            self._modal_pub.publish(joint_state(t, self._mode_names, eta, np.asarray(st.eta_dot, dtype=float),
                                                frame_id=self._frame_id))


def main(args=None) -> int:
    return run_node(WingNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
