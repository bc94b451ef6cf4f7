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

import math
import sys
import time
from collections import deque
from dataclasses import replace
from typing import Optional, Sequence

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64MultiArray

from .errors import InputError
from .kinematics import deformed_positions, elastic_displacement
from .modal_model import ModalModel, load_modal_model, modal_model_for
from .node_params import (continued_command, declare, output_qos, run_node, sample_grid,
                          segment_subscription_qos)
from .ros_messages import decode_segment, joint_state, point_cloud
from .timeline import Timeline
from .wing_config import Modes, installed_config, load_wing_config

NODE_NAME = "wing_node"
DEFAULT_WING = "rrs_wing.yaml"
GAMMA_TOL = 1e-9  # rad: a segment's γ0 and the node's own γ at t0 must agree to this
GAMMA_DOT_TOL = 1e-7  # rad/s
HISTORY = 128  # segments kept: late samples (SampleGrid catch-up) may fall before the newest ones
EPOCHS = 8  # timelines kept after restarts (overload skips, missed segments) for late samples


def model_from_parameters(wing_config: str = "", modes_file: str = "", n_modes: int = 10,
                          modal_damping: Sequence[float] = (0.07,), cache_dir: str = "") -> ModalModel:
    """The wing node's modal model: the first ``n_modes`` modes of ``modes_file`` (.npz or a
    CalculiX result) or of the FEM solve of ``wing_config`` (default: the installed
    config/rrs_wing.yaml; cached), with damping ``modal_damping`` (one value or one per mode).
    Bad input raises InputError naming the parameter."""
    if wing_config and modes_file:
        raise InputError("modes_file", "give either wing_config or modes_file, not both")
    if isinstance(n_modes, bool) or not isinstance(n_modes, int) or n_modes < 1:
        raise InputError("n_modes", f"must be an integer >= 1, got {n_modes!r}")
    if modes_file:
        model = load_modal_model(modes_file)
        if model.shapes is None or model.nodes is None:
            raise InputError("modes_file", f"{modes_file} has no mode shapes and nodes; wing/points needs them "
                                           "(a frequency table cannot drive wing_node)")
        if n_modes > model.n_modes:
            raise InputError("n_modes", f"{n_modes} requested but {modes_file} holds {model.n_modes} modes")
    else:
        cfg = load_wing_config(wing_config or installed_config(DEFAULT_WING))
        if n_modes > cfg.modes.count:
            cfg = replace(cfg, modes=Modes(count=n_modes, damping=(cfg.modes.damping_per_mode()[0],)))
        model = modal_model_for(cfg, cache_dir or None)
        if model.shapes is None or model.nodes is None:
            raise InputError("wing_config", "the FEM model came without mode shapes")
    model = model.truncated(n_modes)
    z = [float(v) for v in modal_damping]
    if len(z) not in (1, n_modes):
        raise InputError("modal_damping", f"give one value or {n_modes} (one per mode), got {len(z)}")
    for i, v in enumerate(z):
        if not (math.isfinite(v) and 0.0 <= v < 1.0):
            raise InputError(f"modal_damping[{i}]", f"must be in [0, 1), got {v}")
    return model.with_damping(z[0] if len(z) == 1 else z)


def _starts_at_rest(seg) -> bool:
    """True if the servo is at rest at t0 and holds there (the servo's initial segment)."""
    c = seg.command
    return seg.gamma_dot0 == 0.0 and c.is_constant and c.constant_value == seg.gamma0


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
        p["segment_topic"] = declare(self, "segment_topic", "servo/segment", "servo segment topic (restart)",
                                     read_only=True)
        p["cache_dir"] = declare(self, "cache_dir", "", "modal-solve cache; empty: $EFW_CACHE_DIR or "
                                 "~/.cache/efw_ros (restart)", read_only=True)
        points_qos = output_qos(p["points_qos"])  # validates the name
        if not p["frame_id"]:
            raise InputError("frame_id", "must not be empty")
        model = model_from_parameters(p["wing_config"], p["modes_file"], p["n_modes"], p["modal_damping"],
                                      p["cache_dir"])
        self._model = model
        self._shapes = np.ascontiguousarray(model.shapes)
        self._nodes = np.ascontiguousarray(model.nodes)
        self._frame_id = p["frame_id"]
        self._mode_names = tuple(f"mode_{r + 1}" for r in range(model.n_modes))
        self._timeline: Optional[Timeline] = None
        self._epochs = []  # (start ns, Timeline): the current timeline and up to EPOCHS - 1 earlier ones
        self._seg_t0 = -1  # t0 of the newest segment in the timeline
        self._last_ns = -1  # newest evaluation time
        self._pending = deque()  # decoded segments not yet in the timeline (applied at the next tick)
        self._budget_s = 0.3 / p["publish_rate_hz"]  # time per tick for chaining pending segments
        self.skipped_segments = 0
        self._published = False

        self._points_pub = self.create_publisher(PointCloud2, "wing/points", points_qos)
        self._modal_pub = self.create_publisher(JointState, "wing/modal_state",
                                                output_qos("reliable"))
        self.create_subscription(Float64MultiArray, p["segment_topic"], self._on_segment,
                                 segment_subscription_qos(1000))
        self._grid = sample_grid(self, p["publish_rate_hz"])
        self.create_timer(1.0 / p["publish_rate_hz"], self._tick)
        self.get_logger().info(
            f"{model.n_modes} modes ({model.source}, f1={model.frequencies_hz[0]:.4g} Hz), {model.n_nodes} nodes; "
            f"publishing at {p['publish_rate_hz']} Hz once {p['segment_topic']} arrives")

    # -- timeline ------------------------------------------------------------------------------
    def _restart(self, t0_ns, servo, command, gamma0, gamma_dot0, eta0=None, eta_dot0=None, keep_past=True):
        """A new Timeline from t0_ns on; the previous ones still answer for earlier times
        (late samples) unless ``keep_past`` is False (the clock went back)."""
        m = self._model
        self._timeline = Timeline(servo, m.omega, m.zeta, m.gim, t0_ns=t0_ns, gamma0=gamma0, gamma_dot0=gamma_dot0,
                                  eta0=eta0, eta_dot0=eta_dot0, initial_command=command, max_segments=HISTORY)
        self._epochs = (self._epochs[-(EPOCHS - 1):] if keep_past else []) + [(t0_ns, self._timeline)]
        self._seg_t0 = t0_ns

    def _state(self, t_ns):
        """The state at t_ns from the newest timeline that starts at or before it."""
        for start, tl in reversed(self._epochs):
            if t_ns >= start:
                return tl.state(t_ns)
        raise InputError("t_ns", f"{t_ns} is before the first segment")

    def _on_segment(self, msg):
        try:
            self._pending.append(decode_segment(msg))
        except InputError as exc:
            self.get_logger().warning(f"ignored a malformed segment: {exc}")

    def _apply_pending(self):
        """Chain the segments received since the last tick, in order, exactly. If that takes more
        than half a tick (commands faster than the core chains them), all but the newest of the
        remaining ones are skipped with a warning: the newest then starts from its own servo state and the modal
        state this node has at its t0."""
        deadline = time.perf_counter() + self._budget_s
        while self._pending:
            if len(self._pending) > 1 and time.perf_counter() > deadline:
                n = len(self._pending) - 1
                newest = self._pending.pop()
                self._pending.clear()
                self.skipped_segments += n
                self.get_logger().warning(
                    f"overload: {n} segments skipped ({self.skipped_segments} so far); continuing from the newest "
                    f"(t0={newest.t0_ns} ns)", throttle_duration_sec=1.0)
                self._apply(newest, after_skip=True)
                return
            self._apply(self._pending.popleft())

    def _apply(self, seg, after_skip=False):
        log = self.get_logger()
        if self._timeline is None:
            self._restart(seg.t0_ns, seg.servo, seg.command, seg.gamma0, seg.gamma_dot0)
            if not _starts_at_rest(seg):
                log.warning(f"first segment (t0={seg.t0_ns} ns) does not start at rest: the modal state before it "
                            "is unknown, starting the modes at rest")
            return
        if seg.t0_ns < self._seg_t0:
            st = self._timeline.state(max(self._last_ns, self._seg_t0))
            log.warning(f"segment t0={seg.t0_ns} ns is older than the current one ({self._seg_t0} ns; clock jumped "
                        "back?): restarting from it, modal state carried over")
            self._restart(seg.t0_ns, seg.servo, seg.command, seg.gamma0, seg.gamma_dot0,
                          np.array(st.eta, dtype=float), np.array(st.eta_dot, dtype=float), keep_past=False)
            return
        st = self._timeline.state(seg.t0_ns)
        if (abs(float(st.gamma) - seg.gamma0) <= GAMMA_TOL * (1.0 + abs(seg.gamma0))
                and abs(float(st.gamma_dot) - seg.gamma_dot0) <= GAMMA_DOT_TOL * (1.0 + abs(seg.gamma_dot0))):
            self._timeline.command(seg.t0_ns, seg.command, seg.servo)
            self._seg_t0 = seg.t0_ns
            return
        if not after_skip:
            log.warning(f"segment t0={seg.t0_ns} ns starts at γ={seg.gamma0!r}, γ̇={seg.gamma_dot0!r} but this node has "
                        f"γ={float(st.gamma)!r}, γ̇={float(st.gamma_dot)!r} there (a segment was missed?): "
                        "taking the servo state from the segment", throttle_duration_sec=1.0)
        self._restart(seg.t0_ns, seg.servo, seg.command, seg.gamma0, seg.gamma_dot0,
                      np.array(st.eta, dtype=float), np.array(st.eta_dot, dtype=float))

    # -- output --------------------------------------------------------------------------------
    def _tick(self):
        self._apply_pending()
        if self._timeline is None:
            return
        now = int(self.get_clock().now().nanoseconds)
        if now < self._last_ns:
            last = max(self._last_ns, self._seg_t0)
            st = self._timeline.state(last)
            seg = self._timeline.segment_at(last)
            self.get_logger().warning(f"clock jumped back from {last} ns to {now} ns: the wing state carries over to "
                                      "the new time")
            self._restart(now, seg.servo, continued_command(seg.command, last - seg.t0_ns), float(st.gamma),
                          float(st.gamma_dot), np.array(st.eta, dtype=float), np.array(st.eta_dot, dtype=float),
                          keep_past=False)
            self._grid.restart(now)
        self._last_ns = now
        for t in self._grid.due(now):
            try:
                st = self._state(t)
            except InputError as exc:  # before the first segment or the kept history: nothing to publish
                if self._published:
                    self.get_logger().warning(f"sample at {t} ns not published: {exc}", throttle_duration_sec=1.0)
                continue
            self._published = True
            eta = np.asarray(st.eta, dtype=float)
            w = elastic_displacement(self._shapes, eta)
            xyz = deformed_positions(self._nodes, w, float(st.gamma), frame="rep103")
            self._points_pub.publish(point_cloud(t, self._frame_id, xyz, w))
            self._modal_pub.publish(joint_state(t, self._mode_names, eta, np.asarray(st.eta_dot, dtype=float),
                                                frame_id=self._frame_id))


def main(args=None) -> int:
    return run_node(WingNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
