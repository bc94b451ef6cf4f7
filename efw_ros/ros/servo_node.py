"""servo_node: the flap servo (Eq. 17) as a ROS 2 node.

Commands (``flap_angle_cmd`` std_msgs/Float64 [rad]: hold/step; ``flap_sine_cmd``
std_msgs/Float64MultiArray [amplitude_rad, frequency_hz(, offset_rad)]: a sine from its arrival,
at phase 0 from a hold, at the running phase while a sine runs, nothing for a sine equal to the
running one: ``Timeline.sine``) each start a new segment of a servo-only ``Timeline`` at the
node-clock time of arrival, from the servo's exact state there; a ``joint_trajectory``'s pieces
are built and published shortly before each starts (``trajectory.PieceQueue``,
``trajectory_lead_ms``). The node publishes ``joint_states`` (γ, γ̇ of the closed form at
the exact stamp) at ``publish_rate_hz`` and every segment on ``servo/segment`` (reliable,
transient-local, the last ``SEGMENT_HISTORY`` kept; encoding in ``efw_ros.interfaces.wire``), and
``/diagnostics`` at 1 Hz (``interfaces.health.ServoHealth``). Topics, parameters and QoS:
docs/nodes.md.
"""
from __future__ import annotations

import math
import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from ..core.errors import InputError
from ..core.servo import FlapCommand, Servo
from ..core.timeline import TRUNCATED, Timeline
from ..core.trajectory import MAX_POINTS, PieceQueue, trajectory_start
from ..interfaces import topics
from ..interfaces.health import ServoHealth, command_text
from ..interfaces.wire import FLAP_JOINT, decode_joint_trajectory, segment_values
from .intake import Intake
from .messages import diagnostic_array
from .parameters import declare
from .publication import HISTORY, MAX_SCHEDULED, sample_grid
from .qos import create_output_publisher, diagnostics_qos, output_qos, segment_qos
from .runner import run_node
from .serialized import joint_state_template, segment_template

NODE_NAME = "servo_node"
_EMPTY = np.zeros(0)
COMMAND_DEPTH = 1000  # keep-last depth of the command subscriptions: a burst of commands waits instead of being lost
#: commands handled per callback at most: the joint_states timer runs between batches, however long
#: the queue (an unbounded batch starved it for seconds under 1 kHz commands on a busy machine; 10
#: cost throughput: a starved servo then woke its timer more often and lost commands)
COMMAND_BATCH = 50


class ServoNode(Node):
    """Thin ROS wrapper around a servo-only ``Timeline`` (no modes)."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        p = {}
        p["zeta_c"] = declare(self, "zeta_c", 0.5, "servo damping ratio ζ_c of Eq. 17 [-] (live)", low=0.0, high=10.0)
        p["omega_c"] = declare(self, "omega_c", 6.0, "servo natural frequency ω_c of Eq. 17 [rad/s] (live)",
                               low=0.01, high=10000.0)
        p["max_angle"] = declare(self, "max_angle", 1.5, "largest accepted |flap angle| of a command [rad] (live)",
                                 low=0.0, high=math.pi)
        p["max_frequency_hz"] = declare(self, "max_frequency_hz", 20.0,
                                        "largest accepted sine frequency [Hz] (live)", low=0.0, high=1000.0)
        p["max_trajectory_points"] = declare(self, "max_trajectory_points", MAX_POINTS,
                                             "largest accepted number of points of a joint_trajectory (live)",
                                             low=1, high=MAX_POINTS)
        p["trajectory_lead_ms"] = declare(self, "trajectory_lead_ms", 0.0,
                                          "a trajectory's later pieces are built and published at least this long "
                                          "before they start, at most one joint_states period more [ms] (live)",
                                          low=0.0, high=60000.0)
        p["initial_angle"] = declare(self, "initial_angle", 0.0, "flap angle held at start, at rest [rad] (restart)",
                                     low=-math.pi, high=math.pi, read_only=True)
        p["joint_name"] = declare(self, "joint_name", FLAP_JOINT, "JointState name of the flap joint (restart)",
                                  read_only=True)
        p["publish_rate_hz"] = declare(self, "publish_rate_hz", 200.0, "joint_states rate [Hz] (restart)",
                                       low=0.1, high=10000.0, read_only=True)
        self._max_angle = p["max_angle"]
        self._max_frequency_hz = p["max_frequency_hz"]
        self._max_points = p["max_trajectory_points"]
        self._lead_ns = int(round(p["trajectory_lead_ms"] * 1e6))
        self._joint_name = p["joint_name"]
        if not p["joint_name"]:
            raise InputError("joint_name", "must not be empty")
        if abs(p["initial_angle"]) > self._max_angle:
            raise InputError("initial_angle", f"|{p['initial_angle']}| exceeds max_angle {self._max_angle}")

        servo = Servo(zeta_c=p["zeta_c"], omega_c=p["omega_c"])
        t0 = self._now_ns()
        # servo only (no modes), from rest at the initial angle
        self._timeline = Timeline(servo, _EMPTY, _EMPTY, _EMPTY, t0_ns=t0, gamma0=p["initial_angle"],
                                  initial_command=FlapCommand.hold(p["initial_angle"]), max_segments=HISTORY)
        # the commands go through the queue: a trajectory's pieces are built only shortly before they start
        self._queue = PieceQueue(self._timeline)
        self._last_ns = t0
        #: diagnostics counts; ``health.overflow(n)`` is for the command intake to report lost commands
        self.health = ServoHealth()
        self._diag_name = f"{self.get_fully_qualified_name()}: servo"
        self._diag_pub = create_output_publisher(self, DiagnosticArray, topics.DIAGNOSTICS, diagnostics_qos())

        self._segment_pub = create_output_publisher(self, Float64MultiArray, topics.SEGMENT, segment_qos())
        self._joint_pub = create_output_publisher(self, JointState, topics.JOINT_STATES, output_qos("reliable"))
        # pre-serialised messages (ros.serialized): per segment / sample only the values are written
        self._segment_tpl = segment_template()
        self._segment_data = self._segment_tpl.fields["data"]
        self._joint_tpl = joint_state_template((self._joint_name,))
        self._joint_pos, self._joint_vel = self._joint_tpl.fields["position"], self._joint_tpl.fields["velocity"]
        # every waiting command in one callback (at most COMMAND_BATCH), the lost ones counted (ros.intake)
        self._intakes = [Intake(self, msg_type, topic, COMMAND_DEPTH, self._commands(topic, handle),
                                max_batch=COMMAND_BATCH)
                         for msg_type, topic, handle in ((Float64, topics.ANGLE_CMD, self._on_angle),
                                                         (Float64MultiArray, topics.SINE_CMD, self._on_sine),
                                                         (JointTrajectory, topics.JOINT_TRAJECTORY,
                                                          self._on_trajectory))]
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._publish_segment(self._timeline.segment_at(t0), t0)
        self._grid = sample_grid(self, p["publish_rate_hz"])
        self.create_timer(1.0 / p["publish_rate_hz"], self._tick)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f"servo ζ_c={servo.zeta_c} ω_c={servo.omega_c} rad/s holding {p['initial_angle']} rad; "
            f"joint_states at {p['publish_rate_hz']} Hz")

    # -- core glue -----------------------------------------------------------------------------
    def _now_ns(self) -> int:
        return int(self.get_clock().now().nanoseconds)

    def _time(self) -> int:
        """Node-clock time, handling a clock that jumped back (``_jump_back``)."""
        t = self._now_ns()
        if t < self._last_ns:
            self._jump_back(t)
        self._last_ns = t
        return t

    def _jump_back(self, t: int) -> None:
        """The clock went back to ``t``: ``Timeline.clock_jumped_back`` decides (the history's
        state there, or a restart at rest before the kept history; the pending trajectory pieces
        are dropped: ``PieceQueue``); the segment now in force is published, so wing_node follows."""
        tl = self._timeline
        start = tl.start_ns
        if self._queue.clock_jumped_back(t, self._last_ns) == TRUNCATED:
            st = tl.state(t)
            self.get_logger().warning(
                f"clock jumped back from {self._last_ns} ns to {t} ns: continuing from the history's state there "
                f"(γ={float(st.gamma):.6g} rad, segment from {tl.last.t0_ns} ns)")
        else:
            self.get_logger().warning(
                f"clock jumped back from {self._last_ns} ns to {t} ns, before the kept history (from {start} ns): "
                f"the servo restarts at rest holding γ={tl.last.gamma0:.6g} rad")
        self._publish_segment(tl.last, t)
        self._grid.restart(t)

    def _accept(self, topic: str, start, text=None) -> None:
        """A command: the trajectory pieces that have started by the arrival time t are released
        first; then the segments ``start(t)`` makes (``PieceQueue``) are published (none when the
        command changes nothing); an InputError from the core's checks rejects it (nothing else
        changed). The diagnostics' current command is ``text``, else the first new segment's
        command (unchanged when there is none)."""
        t = self._time()
        self._release(t, t)
        try:
            segs = start(t)
        except InputError as exc:
            return self._reject(topic, str(exc))
        for seg in segs:
            self._publish_segment(seg, t)
        self.health.accept(text or (command_text(segs[0].command) if segs else self.health.command))

    def _release(self, until_ns: int, t: int) -> None:
        """Build and publish, at node-clock time ``t``, the pending trajectory pieces that start
        before ``until_ns``."""
        for seg in self._queue.release(until_ns, t):
            self._publish_segment(seg, t, describe=False)

    def _horizon(self, t: int) -> int:
        """Pieces starting before this are released at ``t``: at the next tick (one joint_states
        period later) the rest still start at least ``trajectory_lead_ms`` ahead."""
        return t + self._lead_ns + self._grid.period_ns

    def _publish_segment(self, seg, issued_ns: int, describe: bool = True):
        """Publish ``seg`` (version 2), issued at node-clock time ``issued_ns`` (ahead of its t0 for
        a trajectory's later pieces), from the pre-serialised template; ``describe``: it is the
        diagnostics' current command (not a released piece: the trajectory is)."""
        self._segment_data[...] = segment_values(seg, issued_ns)
        self._segment_pub.publish(self._segment_tpl.bytes())
        self.health.segments += 1
        if describe:
            self.health.command = command_text(seg.command)

    def _publish_diagnostics(self):
        r = self.health.report()
        self._diag_pub.publish(diagnostic_array(self._now_ns(), self._diag_name, self._joint_name, r.level, r.message,
                                                r.values))

    def _tick(self):
        now = self._time()
        self._release(self._horizon(now), now)
        for t in self._grid.due(now):
            try:
                st = self._timeline.state(t)
            except InputError as exc:  # older than the kept history (a very late tick): skip that sample
                self.health.unpublished()
                self.get_logger().warning(f"sample at {t} ns not published: {exc}", throttle_duration_sec=1.0)
                continue
            tpl = self._joint_tpl
            tpl.stamp(t)
            self._joint_pos[0] = st.gamma
            self._joint_vel[0] = st.gamma_dot
            self._joint_pub.publish(tpl.bytes())

    # -- commands ------------------------------------------------------------------------------
    def _commands(self, topic: str, handle):
        """The ``Intake`` callback of ``topic``: report the commands lost before the batch, then
        handle each command in order."""
        def on_messages(msgs, _infos, lost):
            if lost:
                self.health.overflow(lost)
                self.get_logger().warning(
                    f"{topic}: {lost} command(s) lost before this node could take them "
                    f"({self.health.overflows_total} so far; publication sequence numbers): the command queue "
                    f"(keep last {COMMAND_DEPTH}) overflowed or the transport dropped them", throttle_duration_sec=1.0)
            for m in msgs:
                handle(m)
        return on_messages

    def _reject(self, topic: str, reason: str):
        self.health.reject()
        self.get_logger().warning(f"{topic} rejected: {reason}; command unchanged")

    def _on_angle(self, msg):
        a = float(msg.data)
        if not math.isfinite(a):
            return self._reject(topics.ANGLE_CMD, f"angle {a} is not finite")
        if abs(a) > self._max_angle:
            return self._reject(topics.ANGLE_CMD, f"|angle| {abs(a):.6g} rad exceeds max_angle {self._max_angle} rad")
        cmd = FlapCommand.hold(a)
        self._accept(topics.ANGLE_CMD, lambda t: self._queue.replace(t, cmd))

    def _on_sine(self, msg):
        d = [float(v) for v in msg.data]
        if len(d) not in (2, 3):
            return self._reject(topics.SINE_CMD, f"expected [amplitude_rad, frequency_hz] or "
                                                 f"[amplitude_rad, frequency_hz, offset_rad], got {len(d)} values")
        if not all(math.isfinite(v) for v in d):
            return self._reject(topics.SINE_CMD, f"values {d} are not all finite")
        amplitude, frequency_hz = d[0], d[1]
        offset = d[2] if len(d) == 3 else 0.0
        if amplitude < 0:
            return self._reject(topics.SINE_CMD, f"amplitude {amplitude} rad is negative")
        if frequency_hz < 0 or frequency_hz > self._max_frequency_hz:
            return self._reject(topics.SINE_CMD, f"frequency {frequency_hz} Hz outside [0, {self._max_frequency_hz}] Hz")
        if abs(offset) + amplitude > self._max_angle:
            return self._reject(topics.SINE_CMD, f"|offset| + amplitude = {abs(offset) + amplitude:.6g} rad exceeds "
                                                 f"max_angle {self._max_angle} rad")
        # the rule (phase 0 from a hold, the running phase kept while a sine runs, nothing for an
        # equal sine) is the core's: Timeline.sine / servo.modulated_sine
        self._accept(topics.SINE_CMD, lambda t: self._queue.sine(t, amplitude, frequency_hz, offset))

    def _on_trajectory(self, msg):
        """A JointTrajectory (ros2_control's convention): decoded (``wire.decode_joint_trajectory``),
        started at its stamp or at arrival (``trajectory.trajectory_start``), checked whole and
        queued (``PieceQueue.trajectory``, replacing what was scheduled from its start; any bad
        value rejects it whole); the pieces starting within the horizon (``_horizon``) are built
        and published now, the others by the tick shortly before they start."""
        try:
            traj = decode_joint_trajectory(msg, self._joint_name, self._max_points)
        except InputError as exc:
            return self._reject(topics.JOINT_TRAJECTORY, str(exc))
        late = []

        def start(t):
            t_start, past = trajectory_start(traj.stamp_ns, t)
            segs = self._queue.trajectory(t_start, traj.time_from_start, traj.positions, traj.velocities,
                                          traj.accelerations, now_ns=t, max_angle=self._max_angle,
                                          max_points=self._max_points, max_scheduled=MAX_SCHEDULED)
            segs += self._queue.release(self._horizon(t), t)
            if past:
                late.append(t - traj.stamp_ns)
            return segs

        n = len(traj.positions)
        self._accept(topics.JOINT_TRAJECTORY, start, f"trajectory of {n} point{'s' if n > 1 else ''}")
        if late:
            # throttled: a controller stamping its messages with its own now streams past stamps
            self.get_logger().warning(f"{topics.JOINT_TRAJECTORY}: header.stamp is {late[0] * 1e-9:.6g} s in the past: "
                                      "started at arrival instead", throttle_duration_sec=1.0)

    # -- live parameters -----------------------------------------------------------------------
    def _apply_parameters(self, params):
        """After a successful live change (types, ranges and read-only are checked by rclpy from
        the descriptors): new limits, or a new segment with the new servo."""
        names = {p.name: p.value for p in params}
        if "max_angle" in names:
            self._max_angle = float(names["max_angle"])
        if "max_frequency_hz" in names:
            self._max_frequency_hz = float(names["max_frequency_hz"])
        if "max_trajectory_points" in names:
            self._max_points = int(names["max_trajectory_points"])
        if "trajectory_lead_ms" in names:
            self._lead_ns = int(round(float(names["trajectory_lead_ms"]) * 1e6))
        if "zeta_c" in names or "omega_c" in names:
            servo = Servo(zeta_c=self.get_parameter("zeta_c").value, omega_c=self.get_parameter("omega_c").value)
            t = self._time()
            for seg in self._queue.change_servo(t, servo):
                self._publish_segment(seg, t)
            self.get_logger().info(f"servo changed to ζ_c={servo.zeta_c}, ω_c={servo.omega_c} rad/s: new segment")


def main(args=None) -> int:
    return run_node(ServoNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
