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
  servo_node (string)           the servo node to wait for: a name in the player's namespace, or
                                a fully qualified one (/ns/name); empty: wait for no named node
  wait_for_subscribers (double) seconds to wait (0: do not wait); exit 1 on timeout
  min_subscribers (int)         matched subscriptions to wait for on each command topic, at least
  start_time (double)           node-clock time [s] of scenario t = 0; 0: when the subscribers
                                are there
  joint_name (string)           the servo's flap joint, named in the trajectories (default flap)

Before the first command the player waits until, on every command topic the scenario uses, the
graph shows a subscription of ``servo_node`` and the player's publisher has matched every
subscription the graph shows that is QoS-compatible with it (and at least ``min_subscribers``):
a recorder already subscribed does not count for the servo. After the last command it waits
until every subscriber has acknowledged every command (typically 3 s, Fast DDS's heartbeat
period; exit 1 after ``ACK_TIMEOUT_S`` = 10 s), so the last command is not lost with the player.

The scenario's servo (ζ_c, ω_c) and initial angle are the servo node's parameters: start
servo_node with them (``efw demo`` does).

SIGINT or SIGTERM (once or several times, at any moment) stops the player within 50 ms
(``stopping.stop_requested``): exit status 130, no traceback.
"""
from __future__ import annotations

import math
import sys
import time
from typing import List, Tuple

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSCompatibility, qos_check_compatible
from std_msgs.msg import Float64, Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from ..core.errors import InputError
from ..core.resources import installed_config
from ..core.scenario import NS_PER_S, load_scenario, seconds_to_ns
from ..core.servo import FlapCommand, modulated_sine
from ..core.trajectory import Trajectory
from ..interfaces.topics import ANGLE_CMD, JOINT_TRAJECTORY, SINE_CMD
from ..interfaces.wire import FLAP_JOINT
from ..stopping import stop_requested
from .graph import full_name, subscriptions_by
from .messages import joint_trajectory
from .parameters import declare
from .qos import output_qos
from .runner import run_node

INTERRUPTED = 130  # exit status after SIGINT/SIGTERM
ACK_TIMEOUT_S = 10.0  # longest wait for the subscribers' acknowledgements after the last command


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
        servo = declare(self, "servo_node", "servo_node",
                        "servo node whose command subscriptions are waited for (name in this namespace, "
                        "or /ns/name; empty: none)", read_only=True)
        self.servo_fqn = servo if not servo or servo.startswith("/") else full_name(self.get_namespace(), servo)
        self.wait_s = declare(self, "wait_for_subscribers", 10.0,
                              "seconds to wait for the servo's subscriptions on the command topics (0: no wait)",
                              low=0.0, high=3600.0, read_only=True)
        self.min_subs = declare(self, "min_subscribers", 1, "matched subscriptions to wait for on each command topic",
                                low=0, high=100, read_only=True)
        self.start_time = declare(self, "start_time", 0.0,
                                  "node-clock time [s] of scenario t = 0 (0: when subscribed)",
                                  low=0.0, high=1e10, read_only=True)
        self.joint_name = declare(self, "joint_name", FLAP_JOINT, "the servo's flap joint (trajectories)",
                                  read_only=True)
        self.scenario_path = path or str(installed_config("scenario_paper.yaml"))
        self.messages = command_messages(load_scenario(self.scenario_path))
        qos = self.qos = output_qos("reliable")
        self.pubs = {ANGLE_CMD: self.create_publisher(Float64, ANGLE_CMD, qos),
                     SINE_CMD: self.create_publisher(Float64MultiArray, SINE_CMD, qos),
                     JOINT_TRAJECTORY: self.create_publisher(JointTrajectory, JOINT_TRAJECTORY, qos)}
        self._types = {ANGLE_CMD: Float64, SINE_CMD: Float64MultiArray}

    def now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def topic_ready(self, topic: str) -> bool:
        """The servo's subscription on ``topic`` is in the graph and the publisher has matched
        every QoS-compatible subscription there (at least ``min_subscribers``)."""
        if self.servo_fqn and not subscriptions_by(self, topic, self.servo_fqn):
            return False
        compatible = [i for i in self.get_subscriptions_info_by_topic(self.resolve_topic_name(topic))
                      if qos_check_compatible(self.qos, i.qos_profile)[0] != QoSCompatibility.ERROR]
        return self.pubs[topic].get_subscription_count() >= max(len(compatible), self.min_subs)

    def wait_for_subscribers(self) -> bool:
        used = sorted({topic for _, topic, _ in self.messages})
        if self.wait_s <= 0:
            return True
        deadline = time.monotonic() + self.wait_s
        while time.monotonic() < deadline and not stop_requested():
            if all(self.topic_ready(t) for t in used):
                return True
            time.sleep(0.01)
        if stop_requested():  # a signal, not a timeout
            return False
        have = {t: {"matched": self.pubs[t].get_subscription_count(),
                    "servo": bool(self.servo_fqn and subscriptions_by(self, t, self.servo_fqn))} for t in used}
        self.get_logger().error(f"timed out after {self.wait_s} s waiting for the subscriptions of "
                                f"{self.servo_fqn or '(no named node)'} and {self.min_subs} matched on each of {used}: "
                                f"have {have}")
        return False

    def play(self) -> int:
        self.get_logger().info(f"playing {self.scenario_path}: {len(self.messages)} command(s)")
        if not self.wait_for_subscribers():
            return INTERRUPTED if stop_requested() else 1
        t_zero = int(self.start_time * NS_PER_S) if self.start_time > 0 else self.now_ns()
        for t_ns, topic, values in self.messages:
            while True:
                if stop_requested():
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
        # every subscriber acknowledges every command (Fast DDS asks at its 3 s heartbeat period)
        t_done = time.monotonic()
        for topic, pub in self.pubs.items():
            while not pub.wait_for_all_acked(Duration(seconds=0.05)):
                if stop_requested():
                    return INTERRUPTED
                if time.monotonic() > t_done + ACK_TIMEOUT_S:
                    self.get_logger().error(f"{topic}: not every subscriber acknowledged the commands "
                                            f"within {ACK_TIMEOUT_S} s")
                    return 1
        self.get_logger().info(f"scenario done: every command acknowledged by every subscriber "
                               f"({time.monotonic() - t_done:.1f} s after the last)")
        return 0


USAGE = """usage: command_player [--ros-args -p scenario:=FILE.yaml -p servo_node:=NAME ...]
"""


def main(args=None) -> int:
    argv = list(sys.argv if args is None else args)
    mine = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if "-h" in mine or "--help" in mine:
        print(USAGE + __doc__)
        return 0
    return run_node(CommandPlayer, "command_player", args, body=lambda node: node.play(), interrupted=INTERRUPTED)


if __name__ == "__main__":
    sys.exit(main())
