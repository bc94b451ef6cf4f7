"""wing_node: the elastic wing's response to the servo, as a ROS 2 node.

At start it builds the modal model (``wing_config`` through the cached FEM solve, or
``modes_file``), keeps the first ``n_modes`` modes with damping ``modal_damping``. ``input``
``segments``: it chains the servo's segments (``servo/segment``) into its own ``Timeline`` — the
exact closed form of the servo (Eq. 17) and the modes (Eq. 15) per segment, no numerical
integration; ``joint_states``: it follows a measured flap angle (``joint_states``, entry
``joint_name``) through ``core.measured.JointStateFollower`` (Hermite γ, every mode exact per
interval), no servo_node needed (``ros.wing_sources``). It publishes at
``publish_rate_hz`` the deformed wing as ``wing/points`` (PointCloud2 x, y, z, w in REP 103,
Eq. 58–62), ``wing/modal_state`` (JointState mode_1..mode_n: η_r, η̇_r) and
``wing/hinge_wrench`` (the hinge's wrench on the wing), stamped with the exact evaluation time,
and every k-th sample ``wing/mesh`` (the surface at ``mesh_rate_hz``): ``ros.wing_outputs``.
``side`` 'left' makes it the mirror image. A stamp t is evaluated once the node clock reaches
t + ``publish_delay_ms`` (and, from joint states, once the samples cover t). Nothing is published
before the first segment (sample interval).
``/diagnostics`` at 1 Hz. Topics, QoS, parameters, frames: docs/nodes.md.
"""
from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from ..core.errors import InputError
from ..core.kinematics import require_side
from ..core.model_sources import wing_modal_model
from ..core.surface import default_color_range, quad_elements, wing_span
from ..interfaces import topics
from ..interfaces.health import WingHealth
from ..interfaces.wire import FLAP_JOINT
from .messages import diagnostic_array
from .parameters import declare
from .publication import sample_grid
from .qos import create_output_publisher, diagnostics_qos, mesh_qos, output_qos
from .runner import run_node
from .wing_outputs import WingOutputs
from .wing_sources import SEGMENTS, JointStateSource, SegmentSource, max_gap_ns, require_input

NODE_NAME = "wing_node"
#: input segments: while the timeline does not change, the samples of the next LOOKAHEAD_S (at
#: most MAX_BLOCK stamps) are evaluated together (``core.samples``; docs/nodes.md "Performance")
LOOKAHEAD_S = 0.2
MAX_BLOCK = 16


class WingNode(Node):
    """Thin ROS wrapper: the wing's modes driven by a source (``ros.wing_sources``: the servo's
    segments or measured joint states), published on a grid by ``WingOutputs``."""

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
                                  "hardware_id; input joint_states: the JointState entry followed) (restart)",
                                  read_only=True)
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
        p["input"] = declare(self, "input", SEGMENTS, "what drives the modes: 'segments' (servo_node's "
                             "servo/segment) or 'joint_states' (a measured flap angle: sensor_msgs/JointState on "
                             "joint_states, entry joint_name) (restart)", read_only=True)
        p["max_sample_gap_s"] = declare(self, "max_sample_gap_s", 0.1, "input joint_states: a sample more than this "
                                        "after the previous one restarts the modes at rest [s] (restart)",
                                        low=1e-6, high=3600.0, read_only=True)
        p["cache_dir"] = declare(self, "cache_dir", "", "modal-solve cache; empty: $EFW_CACHE_DIR or "
                                 "~/.cache/efw_ros (restart)", read_only=True)
        points_qos = output_qos(p["points_qos"])  # validates the name
        for name in ("frame_id", "joint_name"):
            if not p[name]:
                raise InputError(name, "must not be empty")
        side = require_side(p["side"])
        source = require_input(p["input"])
        gap_ns = max_gap_ns(p["max_sample_gap_s"])
        model = wing_modal_model(p["wing_config"], p["modes_file"], p["n_modes"], p["modal_damping"], p["cache_dir"])
        self._last_ns = -1  # newest evaluation time
        self._published = False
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
            elements=elements, log=log.warning,
            max_block=min(MAX_BLOCK, int(LOOKAHEAD_S * p["publish_rate_hz"])) if source == SEGMENTS else 1)
        self._health = WingHealth(period_ns, float(model.omega[0]), wing_span(model.nodes), due_after_ns=self._delay_ns,
                                  input=source)
        self._diag_name = f"{self.get_fully_qualified_name()}: wing"
        self._hardware_id = p["joint_name"]
        self._diag_pub = create_output_publisher(self, DiagnosticArray, topics.DIAGNOSTICS, diagnostics_qos())
        if source == SEGMENTS:
            self._source = SegmentSource(self, model, p["segment_topic"], self._delay_ns, self._health)
            waits_for = p["segment_topic"]
        else:
            self._source = JointStateSource(self, model, topics.JOINT_STATES, p["joint_name"], gap_ns, self._delay_ns,
                                            self._health, on_samples=self._on_samples, check_clock=self._check_clock)
            waits_for = f"{topics.JOINT_STATES} ({p['joint_name']!r}) covers a stamp"
        self.create_timer(1.0, self._publish_diagnostics)
        mesh = (f"wing/mesh every {mesh_every} samples (colours ±{color_range:.4g} m)" if elements is not None
                else "no wing/mesh")
        log.info(f"{side} wing: {model.n_modes} modes ({model.source}, f1={model.frequencies_hz[0]:.4g} Hz), "
                 f"{model.n_nodes} nodes; publishing at {p['publish_rate_hz']} Hz once {waits_for}, "
                 f"{mesh}")

    # -- output --------------------------------------------------------------------------------
    def _check_clock(self) -> int:
        """The node clock now; if it went back, the source decides what that means (segments:
        ``Timeline.clock_jumped_back``; joint states: a restart at rest) and the grid restarts."""
        now = int(self.get_clock().now().nanoseconds)
        if now < self._last_ns:
            self._outputs.lookahead.changed()
            self._source.clock_jumped_back(now, self._last_ns)
            self._grid.restart(now)  # stamps from now on, each evaluated publish_delay_ms after it
            self._last_ns = now
        return now

    def _on_samples(self):
        """After a batch of joint_states samples: the tick, if a new stamp of the grid may be
        covered now (most 1 kHz samples cover none of a 100 Hz grid: no tick for them)."""
        end = self._source.follower.end_ns
        last = self._grid.last_ns
        if end is not None and (last is None or end >= last + self._grid.period_ns):
            self._tick()

    def _tick(self):
        src = self._source
        now = self._check_clock()
        if src.take():  # the clock after taking (a late joiner's quiet period counts from the take)
            now = int(self.get_clock().now().nanoseconds)
            self._outputs.lookahead.changed()
        if not src.ready(now):
            return
        self._last_ns = now
        anchor = src.take_grid_restart()
        if anchor is not None:
            self._grid.restart(anchor)
        health = self._health
        for t in self._grid.due(src.horizon(now)):  # stamps publish_delay_ms old (and covered by the samples)
            try:
                s = self._publish(t)
            except InputError as exc:  # older than the kept history: nothing to publish
                if self._published:
                    health.unpublished()
                    self.get_logger().warning(f"sample at {t} ns not published: {exc}", throttle_duration_sec=1.0)
                continue
            if s is None:  # not covered by the joint_states samples (before the first, across a gap)
                continue
            self._published = True
            health.sample(now - t, s.gamma_dot, s.peak_abs_w)

    def _publish(self, t: int):
        """Publish the sample at stamp t: a row of the current block, else of a new block of the
        next stamps (``core.samples.Lookahead``: the timeline has not changed for a while), else t
        alone. None if the input does not cover t; InputError if t is older than the history."""
        outputs = self._outputs
        la = outputs.lookahead
        j = la.index(t)
        if j < 0:
            ts = la.stamps_from(t)
            if ts is not None:
                la.set(outputs.sampler.block(ts, self._source.rows_many(ts)))
                j = 0
        la.served()
        if j >= 0:
            return outputs.publish_block(la.block, j)
        rows = self._source.rows(t)
        return None if rows is None else outputs.publish(t, rows)

    def _publish_diagnostics(self):
        r = self._health.report()
        now = int(self.get_clock().now().nanoseconds)
        self._diag_pub.publish(diagnostic_array(now, self._diag_name, self._hardware_id, r.level, r.message,
                                                r.values))


def main(args=None) -> int:
    return run_node(WingNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
