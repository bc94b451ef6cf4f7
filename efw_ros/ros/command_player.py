"""command_player: plays a scenario YAML (the file ``efw response`` reads) onto the servo's command
topics at the scenario's times on the node clock, then exits 0.

A hold (amplitude 0) goes out as std_msgs/Float64 on ``flap_angle_cmd`` [rad]; a sine as
std_msgs/Float64MultiArray [amplitude_rad, frequency_hz, offset_rad] on ``flap_sine_cmd``. The
servo starts a sine at phase 0 from a hold and at the running phase while a sine runs
(``servo.modulated_sine``), so a scenario sine must have that phase (0 after a hold; after a sine
the running phase at its time, to 1e-9 rad) or it is refused. A trajectory step goes out as
trajectory_msgs/JointTrajectory on ``joint_trajectory`` (joint ``joint_name``, header.stamp 0:
the servo starts it at arrival, like the other commands).

Parameters:
  scenario (string)             scenario YAML; default the installed config/scenario_paper.yaml
  wait_for_subscribers (double) seconds to wait until every command topic the scenario uses has
                                ``min_subscribers`` subscribers (0: do not wait); exit 1 on timeout
  min_subscribers (int)         subscribers to wait for (1: the servo; 2: servo and a recorder)
  start_time (double)           node-clock time [s] of scenario t = 0; 0: when the subscribers
                                are there
  joint_name (string)           the servo's flap joint, named in the trajectories (default flap)

The scenario's servo (ζ_c, ω_c) and initial angle are the servo node's parameters: start
servo_node with them (``efw demo`` does).

SIGINT or SIGTERM stops the player at once (rclpy shuts its context down): exit status 130, no
traceback.
"""
from __future__ import annotations

import math
import sys
import time
from typing import List, Tuple

from rclpy.duration import Duration
from rclpy.node import Node
from std_msgs.msg import Float64, Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from ..core.errors import InputError
from ..core.resources import installed_config
from ..core.scenario import NS_PER_S, load_scenario, seconds_to_ns
from ..core.servo import FlapCommand, modulated_sine
from ..core.trajectory import Trajectory
from ..interfaces.topics import ANGLE_CMD, JOINT_TRAJECTORY, SINE_CMD
from ..interfaces.wire import FLAP_JOINT
from .messages import joint_trajectory
from .parameters import declare
from .qos import output_qos
from .runner import run_node

INTERRUPTED = 130  # exit status after SIGINT/SIGTERM


def command_messages(scenario) -> List[Tuple[int, str, list]]:
    """[(t_ns, topic, values)] of a scenario's commands: values [angle] for ``flap_angle_cmd``,
    [amplitude, frequency_hz, offset] for ``flap_sine_cmd``, the ``Trajectory`` for
    ``joint_trajectory``. Pure (no ROS)."""
    out = []
    running, running_ns = FlapCommand.hold(scenario.initial_angle), 0
    for i, (t_s, cmd) in enumerate(scenario.commands):
        t_ns = seconds_to_ns(f"commands[{i}].t", t_s)
        if isinstance(cmd, Trajectory):
            out.append((t_ns, JOINT_TRAJECTORY, cmd))
            running, running_ns = FlapCommand.hold(0.0), t_ns    # a sine after it starts at phase 0
            continue
        if cmd.is_constant:
            out.append((t_ns, ANGLE_CMD, [float(cmd.constant_value)]))
        else:
            played = modulated_sine(running, t_ns - running_ns, cmd.amplitude, cmd.frequency_hz, cmd.offset)
            phase = running.continued(t_ns - running_ns).phase if played is None else played.phase
            if abs(math.remainder(cmd.phase - phase, 2 * math.pi)) > 1e-9:
                raise InputError(f"commands[{i}].phase",
                                 f"{SINE_CMD} carries no phase; the servo would start this sine at phase {phase:.12g} "
                                 f"rad (0 from a hold, the running phase after a sine), not {cmd.phase}")
            out.append((t_ns, SINE_CMD, [float(cmd.amplitude), float(cmd.frequency_hz), float(cmd.offset)]))
        running, running_ns = cmd, t_ns
    return sorted(out, key=lambda m: m[0])


class CommandPlayer(Node):
    """Plays the scenario's commands at their times (module docstring)."""

    def __init__(self):
        super().__init__("command_player")
        path = declare(self, "scenario", "", "scenario YAML (empty: the installed scenario_paper.yaml)",
                       read_only=True)
        self.wait_s = declare(self, "wait_for_subscribers", 10.0,
                              "seconds to wait for subscribers on the command topics (0: no wait)",
                              low=0.0, high=3600.0, read_only=True)
        self.min_subs = declare(self, "min_subscribers", 1, "subscribers to wait for on each command topic",
                                low=0, high=100, read_only=True)
        self.start_time = declare(self, "start_time", 0.0,
                                  "node-clock time [s] of scenario t = 0 (0: when subscribed)",
                                  low=0.0, high=1e10, read_only=True)
        self.joint_name = declare(self, "joint_name", FLAP_JOINT, "the servo's flap joint (trajectories)",
                                  read_only=True)
        self.scenario_path = path or str(installed_config("scenario_paper.yaml"))
        self.messages = command_messages(load_scenario(self.scenario_path))
        qos = output_qos("reliable")
        self.pubs = {ANGLE_CMD: self.create_publisher(Float64, ANGLE_CMD, qos),
                     SINE_CMD: self.create_publisher(Float64MultiArray, SINE_CMD, qos),
                     JOINT_TRAJECTORY: self.create_publisher(JointTrajectory, JOINT_TRAJECTORY, qos)}
        self._types = {ANGLE_CMD: Float64, SINE_CMD: Float64MultiArray}

    def now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def wait_for_subscribers(self) -> bool:
        used = sorted({topic for _, topic, _ in self.messages})
        if self.wait_s <= 0 or self.min_subs <= 0:
            return True
        deadline = time.monotonic() + self.wait_s
        while time.monotonic() < deadline and self.context.ok():
            if all(self.pubs[t].get_subscription_count() >= self.min_subs for t in used):
                return True
            time.sleep(0.01)
        if not self.context.ok():  # a signal, not a timeout
            return False
        counts = {t: self.pubs[t].get_subscription_count() for t in used}
        self.get_logger().error(f"timed out after {self.wait_s} s waiting for {self.min_subs} "
                                f"subscriber(s) on each of {used}: have {counts}")
        return False

    def play(self) -> int:
        self.get_logger().info(f"playing {self.scenario_path}: {len(self.messages)} command(s)")
        if not self.wait_for_subscribers():
            return INTERRUPTED if not self.context.ok() else 1
        t_zero = int(self.start_time * NS_PER_S) if self.start_time > 0 else self.now_ns()
        for t_ns, topic, values in self.messages:
            while True:
                if not self.context.ok():  # a signal: rclpy shut the context down
                    return INTERRUPTED
                left = t_zero + t_ns - self.now_ns()
                if left <= 0:
                    break
                time.sleep(min(left * 1e-9, 0.05) if left > 2_000_000 else left * 1e-9)
            if topic == JOINT_TRAJECTORY:
                msg = joint_trajectory(self.joint_name, values)
                what = f"{len(values.positions)} points"
            else:
                msg = self._types[topic]()
                msg.data = values[0] if topic == ANGLE_CMD else values
                what = str(values)
            self.pubs[topic].publish(msg)
            self.get_logger().info(f"t = {t_ns * 1e-9:.3f} s: {topic} {what}")
        for pub in self.pubs.values():
            pub.wait_for_all_acked(Duration(seconds=2.0))
        self.get_logger().info("scenario done")
        return 0


def main(args=None) -> int:
    return run_node(CommandPlayer, "command_player", args, body=lambda node: node.play(), interrupted=INTERRUPTED)


if __name__ == "__main__":
    sys.exit(main())
