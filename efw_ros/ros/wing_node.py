"""wing_node: the elastic wing's response to the servo, as a ROS 2 node.

At start it builds the modal model (``wing_config`` through the cached FEM solve, or
``modes_file``), keeps the first ``n_modes`` modes with damping ``modal_damping``. It chains the
servo's segments (``servo/segment``) into its own ``Timeline`` — the exact closed form of the
servo (Eq. 17) and the modes (Eq. 15) per segment, no numerical integration — and publishes at
``publish_rate_hz`` the deformed wing as ``wing/points`` (PointCloud2 x, y, z, w in REP 103,
Eq. 58–62), ``wing/modal_state`` (JointState mode_1..mode_n: η_r, η̇_r) and
``wing/hinge_wrench`` (the hinge's wrench on the wing), stamped with the exact evaluation time,
and every k-th sample ``wing/mesh`` (the surface at ``mesh_rate_hz``): ``ros.wing_outputs``.
``side`` 'left' makes it the mirror image. Nothing is published before the first segment.
``/diagnostics`` at 1 Hz. Topics, QoS, parameters, frames: docs/nodes.md.
"""
from __future__ import annotations

import sys
from collections import deque

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from ..core.errors import InputError
from ..core.kinematics import require_side
from ..core.model_sources import wing_modal_model
from ..core.surface import default_color_range, quad_elements, wing_span
from ..core.timeline import NOT_AT_REST, RESTARTED, RESYNCHRONISED, TRUNCATED, SegmentFollower
from ..interfaces import topics
from ..interfaces.health import WingHealth
from ..interfaces.wire import FLAP_JOINT, decode_segment
from .intake import take_pending
from .messages import diagnostic_array
from .parameters import declare
from .publication import HISTORY, sample_grid
from .qos import diagnostics_qos, mesh_qos, output_qos, segment_subscription_qos
from .runner import run_node
from .wing_outputs import WingOutputs

NODE_NAME = "wing_node"
SEGMENT_QUEUE = 10_000  # keep-last depth of the segment subscription: 10 s of 1 kHz commands can wait, none is lost
#: before its first publication the node waits until no segment has arrived for this long: a late
#: joiner receives the servo's transient-local history (up to SEGMENT_HISTORY segments) as a burst,
#: and a cloud published in the middle of it would show a command that the history already replaced
STARTUP_QUIET_NS = 50_000_000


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
        p["publish_rate_hz"] = declare(self, "publish_rate_hz", 100.0, "wing/points, wing/modal_state and "
                                       "wing/hinge_wrench rate [Hz] "
                                       "(restart)", low=0.1, high=10000.0, read_only=True)
        p["frame_id"] = declare(self, "frame_id", "wing_hinge", "frame of wing/points, wing/mesh and "
                                "wing/hinge_wrench: REP 103 at the hinge (restart)", read_only=True)
        p["side"] = declare(self, "side", "right", "'right' (the model's wing, along -y) or 'left' (its mirror "
                            "image, along +y) (restart)", read_only=True)
        p["joint_name"] = declare(self, "joint_name", FLAP_JOINT, "the servo's flap joint (diagnostics' "
                                  "hardware_id) (restart)", read_only=True)
        p["mesh_rate_hz"] = declare(self, "mesh_rate_hz", 20.0, "wing/mesh rate [Hz], at most publish_rate_hz; "
                                    "0: no mesh (restart)", low=0.0, high=10000.0, read_only=True)
        p["mesh_color_range_m"] = declare(self, "mesh_color_range_m", 0.0, "w at the ends of the mesh's colour "
                                          "map [m]; 0: 10 % of the span (restart)", low=0.0, high=100.0,
                                          read_only=True)
        p["points_qos"] = declare(self, "points_qos", "reliable",
                                  "wing/points QoS: 'reliable' or 'sensor_data' (best effort) (restart)", read_only=True)
        p["segment_topic"] = declare(self, "segment_topic", topics.SEGMENT, "servo segment topic (restart)",
                                     read_only=True)
        p["publish_delay_ms"] = declare(self, "publish_delay_ms", 5.0, "a sample stamped t is evaluated once the "
                                        "node clock reaches t + this delay [ms], so a segment that reaches the node "
                                        "within it is in the sample (restart)", low=0.0, high=1000.0, read_only=True)
        p["cache_dir"] = declare(self, "cache_dir", "", "modal-solve cache; empty: $EFW_CACHE_DIR or "
                                 "~/.cache/efw_ros (restart)", read_only=True)
        points_qos = output_qos(p["points_qos"])  # validates the name
        for name in ("frame_id", "joint_name"):
            if not p[name]:
                raise InputError(name, "must not be empty")
        side = require_side(p["side"])
        model = wing_modal_model(p["wing_config"], p["modes_file"], p["n_modes"], p["modal_damping"], p["cache_dir"])
        self._follower = SegmentFollower.from_model(model, max_segments=HISTORY)
        self._last_ns = -1  # newest evaluation time
        self._pending = deque()  # decoded segments not yet in the timeline (chained at the next tick)
        self._published = False
        self._quiet_from_ns = 0  # before the first publication: no segment arrived since (node clock)
        self._delay_ns = int(round(p["publish_delay_ms"] * 1e6))

        log = self.get_logger()
        # the grid is anchored just before its timer starts (the timer's phase); the outputs are
        # built afterwards (their templates take ~0.1 s), before the first callback can run (spin)
        self._grid = sample_grid(self, p["publish_rate_hz"], lead_ns=self._delay_ns)
        self.create_timer(1.0 / p["publish_rate_hz"], self._tick)
        period_ns = self._grid.period_ns
        mesh_every, elements = 0, None
        color_range = p["mesh_color_range_m"] or default_color_range(model)
        if p["mesh_rate_hz"] > 0:
            mesh_every = max(1, round(p["publish_rate_hz"] / p["mesh_rate_hz"]))
            try:
                elements = quad_elements(model)
            except InputError as exc:
                log.warning(f"{topics.MESH} not published: {exc}")
        self._outputs = WingOutputs.for_model(
            self, model, frame_id=p["frame_id"], side=side, points_qos=points_qos, state_qos=output_qos("reliable"),
            mesh_qos=mesh_qos(p["points_qos"]), period_ns=period_ns, mesh_every=mesh_every, color_range=color_range,
            elements=elements, log=log.warning)
        self._health = WingHealth(period_ns, float(model.omega[0]), wing_span(model.nodes), due_after_ns=self._delay_ns)
        self._diag_name = f"{self.get_fully_qualified_name()}: wing"
        self._hardware_id = p["joint_name"]
        self._diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, diagnostics_qos())
        self._segment_sub = self.create_subscription(Float64MultiArray, p["segment_topic"], self._on_segment,
                                                     segment_subscription_qos(SEGMENT_QUEUE))
        self.create_timer(1.0, self._publish_diagnostics)
        mesh = (f"wing/mesh every {mesh_every} samples (colours ±{color_range:.4g} m)" if elements is not None
                else "no wing/mesh")
        log.info(f"{side} wing: {model.n_modes} modes ({model.source}, f1={model.frequencies_hz[0]:.4g} Hz), "
                 f"{model.n_nodes} nodes; publishing at {p['publish_rate_hz']} Hz once {p['segment_topic']} arrives, "
                 f"{mesh}")

    # -- timeline ------------------------------------------------------------------------------
    @property
    def resynchronised(self) -> int:
        """Segments whose servo state disagreed with the wing's (one was missed)."""
        return self._follower.resynchronised

    def _on_segment(self, msg):
        """Decode ``msg`` and every segment waiting behind it (``take_pending``): a burst is
        chained by one tick, never split by it."""
        self._on_segments((msg, *take_pending(self._segment_sub)))

    def _on_segments(self, msgs):
        n = len(self._pending)
        for m in msgs:
            try:
                self._pending.append(decode_segment(m))
            except InputError as exc:
                self.get_logger().warning(f"ignored a malformed segment: {exc}")
        if not self._published and len(self._pending) > n:
            self._quiet_from_ns = int(self.get_clock().now().nanoseconds) + STARTUP_QUIET_NS

    def _apply_pending(self):
        """Chain every segment received since the last tick, in order, exactly, including those
        still waiting in the subscription's queue (the executor may run the timer first)."""
        self._on_segments(take_pending(self._segment_sub))
        while self._pending:
            self._apply(self._pending.popleft())

    def _apply(self, seg):
        """Chain ``seg`` into the one Timeline (``timeline.SegmentFollower``) and log what that took."""
        log = self.get_logger()
        tl = self._follower.timeline
        events = self._follower.follow(seg)
        self._health.segment(RESYNCHRONISED in events)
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
        self._grid.restart(now)  # stamps from now on, each evaluated publish_delay_ms after it

    # -- output --------------------------------------------------------------------------------
    def _tick(self):
        self._apply_pending()
        if self._follower.timeline is None:
            return
        now = int(self.get_clock().now().nanoseconds)
        if not self._published and 0 < self._quiet_from_ns - now <= STARTUP_QUIET_NS:
            return  # the first segments may still be arriving (a late joiner's history)
        if now < self._last_ns:
            self._jump_back(now)
        self._last_ns = now
        timeline, outputs, health = self._follower.timeline, self._outputs, self._health
        for t in self._grid.due(now - self._delay_ns):  # every stamp publish_delay_ms old, the segments received
            try:
                st = timeline.state(t)
            except InputError as exc:  # before the first segment or the kept history: nothing to publish
                if self._published:
                    health.unpublished()
                    self.get_logger().warning(f"sample at {t} ns not published: {exc}", throttle_duration_sec=1.0)
                continue
            self._published = True
            s = outputs.publish(t, st)
            health.sample(now - t, s.gamma_dot, s.peak_abs_w)

    def _publish_diagnostics(self):
        r = self._health.report()
        now = int(self.get_clock().now().nanoseconds)
        self._diag_pub.publish(diagnostic_array(now, self._diag_name, self._hardware_id, r.level, r.message,
                                                r.values))


def main(args=None) -> int:
    return run_node(WingNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
