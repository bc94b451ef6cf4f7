"""command_player: a scenario YAML onto flap_sine_cmd / flap_angle_cmd at its times, then exit 0."""
import math
import signal
import sys
import time
from pathlib import Path

import pytest
from std_msgs.msg import Float64, Float64MultiArray

sys.path.insert(0, str(Path(__file__).resolve().parent))
from nodetools import NodeProcess, RosHarness, run_to_exit  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from efw_ros.core.errors import InputError  # noqa: E402
from efw_ros.core.scenario import Scenario, load_scenario  # noqa: E402
from efw_ros.core.servo import FlapCommand, Servo  # noqa: E402
from efw_ros.interfaces.topics import ANGLE_CMD, SINE_CMD  # noqa: E402
from efw_ros.interfaces.wire import decode_segment  # noqa: E402
from efw_ros.ros.command_player import command_messages  # noqa: E402

SHORT = """servo: {zeta_c: 0.5, omega_c: 6.0}
initial_angle_deg: 0.0
commands:
  - {t: 0.0, sine: {amplitude_deg: 20.0, frequency_hz: 2.0, offset_deg: 1.0}}
  - {t: 0.6, hold: {angle_deg: 4.0}}
  - {t: 1.2, hold: {angle: 0.01}}
"""


def test_paper_scenario_messages(config_dir):
    msgs = command_messages(load_scenario(config_dir / "scenario_paper.yaml"))
    assert msgs == [(0, SINE_CMD, [math.radians(30.0), 1.0, 0.0]),
                    (4_200_000_000, ANGLE_CMD, [math.radians(5.0)])]


def test_a_phase_cannot_be_played():
    sc = Scenario(Servo(0.5, 6.0), 0.0, ((0.0, FlapCommand.sine(0.1, 1.0, phase=0.3)),))
    with pytest.raises(InputError) as e:
        command_messages(sc)
    assert e.value.field == "commands[0].phase"


def test_a_sine_after_a_sine_must_have_the_running_phase():
    """The servo keeps a running sine's phase (servo.modulated_sine): a scenario sine after a sine
    plays only with that phase, 2π·2 Hz·0.3 s = 1.2π here, so efw response and the nodes agree."""
    first = FlapCommand.sine(0.1, 2.0)
    for phase, ok in ((0.0, False), (1.2 * math.pi, True), (1.2 * math.pi - 2 * math.pi, True), (1.2 * math.pi + 1e-6, False)):
        sc = Scenario(Servo(0.5, 6.0), 0.0, ((0.0, first), (0.3, FlapCommand.sine(0.2, 3.0, phase=phase))))
        if ok:
            assert command_messages(sc)[1] == (300_000_000, SINE_CMD, [0.2, 3.0, 0.0])
        else:
            with pytest.raises(InputError) as e:
                command_messages(sc)
            assert e.value.field == "commands[1].phase" and "3.7699" in str(e.value)


def test_plays_the_scenario_on_time_and_exits_0(tmp_path):
    path = tmp_path / "short.yaml"
    path.write_text(SHORT)
    with RosHarness("player_test") as h:
        sines = h.subscribe(SINE_CMD, Float64MultiArray, 10)
        angles = h.subscribe(ANGLE_CMD, Float64, 10)
        with NodeProcess("efw_ros.ros.command_player", {"scenario": str(path), "wait_for_subscribers": 20.0,
                                                        "servo_node": "player_test"}) as p:
            assert p.wait(60) == 0, p.output()
            log = p.output()
        assert h.wait_for(lambda: len(sines) == 1 and len(angles) == 2, 5)
        (ts, s), = sines.items
        (ta1, a1), (ta2, a2) = angles.items
        assert list(s.data) == pytest.approx([math.radians(20.0), 2.0, math.radians(1.0)], abs=1e-15)
        assert a1.data == pytest.approx(math.radians(4.0), abs=1e-15) and a2.data == 0.01
        # the schedule (0, 0.6, 1.2 s) as received: order and spacing, loosely (loopback delivery)
        assert 0.45 < (ta1 - ts) * 1e-9 < 0.9 and 0.45 < (ta2 - ta1) * 1e-9 < 0.9
        assert "scenario done" in log


TRAJ = """servo: {zeta_c: 0.5, omega_c: 6.0}
commands:
  - t: 0.0
    trajectory:
      time_from_start: [0.2, 0.45, 0.7]
      positions_deg: [15, -10, 0]
      velocities_deg: [0, -30, 0]
  - {t: 1.0, hold: {angle_deg: 2.0}}
"""


def test_trajectory_steps_play_as_joint_trajectory_and_the_servo_makes_the_scenario_pieces(tmp_path):
    """command_player -> servo_node (both processes): the trajectory step goes out as one
    JointTrajectory (joint 'flap', stamp 0, the points in radians, integer-ns times), and the servo's
    segments are the scenario's own pieces (Scenario.pieces): the same commands, the same offsets."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from trajectory_msgs.msg import JointTrajectory

    from efw_ros.interfaces.wire import decode_segment
    path = tmp_path / "traj.yaml"
    path.write_text(TRAJ)
    sc = load_scenario(path)
    msgs = command_messages(sc)
    assert [(t, topic) for t, topic, _ in msgs] == [(0, "joint_trajectory"), (1_000_000_000, ANGLE_CMD)]
    assert msgs[0][2] is sc.commands[0][1]
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    with RosHarness("player_traj") as h, NodeProcess("efw_ros.ros.servo_node") as servo:
        trajs = h.subscribe("joint_trajectory", JointTrajectory, 10)
        h.subscribe(ANGLE_CMD, Float64, 10)             # so that the player waits for both of us
        segs = h.subscribe("servo/segment", Float64MultiArray, qos)
        assert h.wait_for(lambda: len(segs) >= 1, 30), servo.output()
        with NodeProcess("efw_ros.ros.command_player", {"scenario": str(path), "wait_for_subscribers": 20.0,
                                                        "min_subscribers": 2}) as p:
            assert p.wait(60) == 0, p.output()
        assert h.wait_for(lambda: len(trajs) == 1 and len(segs) >= 6, 10), (len(trajs), len(segs), servo.output())
        (m,) = trajs.messages
        assert list(m.joint_names) == ["flap"] and (m.header.stamp.sec, m.header.stamp.nanosec) == (0, 0)
        assert [list(pt.positions) for pt in m.points] == [[math.radians(15)], [math.radians(-10)], [0.0]]
        assert [list(pt.velocities) for pt in m.points] == [[0.0], [math.radians(-30)], [0.0]]
        assert [(pt.time_from_start.sec, pt.time_from_start.nanosec) for pt in m.points] == [
            (0, 200_000_000), (0, 450_000_000), (0, 700_000_000)]
        assert all(len(pt.accelerations) == 0 for pt in m.points)
        got = [decode_segment(x) for x in segs.messages][1:]
        want = sc.pieces()          # the trajectory at t = 0 replaced the scenario's initial hold
        assert [s.command for s in got] == [c for _, c in want]
        assert [s.t0_ns - got[0].t0_ns for s in got[:4]] == [t for t, _ in want[:4]]
        assert "Traceback" not in servo.output()


def test_start_time_parameter(tmp_path):
    path = tmp_path / "one.yaml"
    path.write_text("servo: {zeta_c: 0.5, omega_c: 6.0}\ncommands:\n  - {t: 0.2, hold: {angle_deg: 2.0}}\n")
    with RosHarness("player_start") as h:
        angles = h.subscribe(ANGLE_CMD, Float64, 10)
        start = time.time() + 2.0
        with NodeProcess("efw_ros.ros.command_player", {"scenario": str(path), "start_time": start,
                                                        "servo_node": "player_start"}) as p:
            assert p.wait(60) == 0, p.output()
        assert h.wait_for(lambda: len(angles) == 1, 5)
        received_wall = time.time() - (time.monotonic_ns() - angles.items[0][0]) * 1e-9
        assert received_wall >= start + 0.2 - 0.01


def test_no_subscriber_times_out_with_status_1(tmp_path):
    path = tmp_path / "short.yaml"
    path.write_text(SHORT)
    rc, out = run_to_exit("efw_ros.ros.command_player", {"scenario": str(path), "wait_for_subscribers": 0.5,
                                                     "min_subscribers": 1}, remap={SINE_CMD: "nobody_sine",
                                                                                   ANGLE_CMD: "nobody_angle"})
    assert rc == 1 and "timed out" in out


@pytest.mark.parametrize("bad,field", [("missing.yaml", "scenario"), ("phase.yaml", "commands[0].phase")])
def test_bad_scenario_exits_2(tmp_path, bad, field):
    (tmp_path / "phase.yaml").write_text(
        "servo: {zeta_c: 0.5, omega_c: 6.0}\ncommands:\n  - {t: 0.0, sine: {amplitude: 0.1, frequency_hz: 1, phase: 0.5}}\n")
    rc, out = run_to_exit("efw_ros.ros.command_player", {"scenario": str(tmp_path / bad)})
    assert rc == 2
    fatal = [line for line in out.splitlines() if "FATAL" in line]
    assert len(fatal) == 1 and field in fatal[0], out


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_mid_scenario_exits_130_without_traceback(tmp_path, sig):
    path = tmp_path / "long.yaml"
    path.write_text("servo: {zeta_c: 0.5, omega_c: 6.0}\ncommands:\n  - {t: 0.0, hold: {angle_deg: 1.0}}\n"
                    "  - {t: 60.0, hold: {angle_deg: 2.0}}\n")
    with NodeProcess("efw_ros.ros.command_player", {"scenario": str(path), "wait_for_subscribers": 0.0}) as p:
        deadline = time.monotonic() + 30
        while "t = 0.000 s" not in p.output() and p.alive() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert "t = 0.000 s" in p.output(), p.output()
        rc = p.stop(sig, timeout=10)   # well before the second command at 60 s
        out = p.output()
    assert rc == 130 and "Traceback" not in out and "t = 60.000 s" not in out, out


def test_help_prints_usage_and_exits_0():
    rc, out = run_to_exit("efw_ros.ros.command_player", args=["--help"], timeout=30)
    assert rc == 0 and out.startswith("usage: command_player") and "servo_node (string)" in out, out
    assert "playing" not in out


def test_another_subscriber_is_not_the_servo(tmp_path):
    """A subscriber on both command topics that is not ``servo_node`` (a recorder, this test's
    node): the player does not start, and times out with status 1 naming the servo."""
    path = tmp_path / "short.yaml"
    path.write_text(SHORT)
    with RosHarness("not_the_servo") as h:
        h.subscribe(SINE_CMD, Float64MultiArray, 10)
        h.subscribe(ANGLE_CMD, Float64, 10)
        rc, out = run_to_exit("efw_ros.ros.command_player", {"scenario": str(path), "wait_for_subscribers": 2.0})
    assert rc == 1 and "timed out" in out and "/servo_node" in out and "t = 0.000 s" not in out, out


SEGMENT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
PLAYS = 10


def play_with_recorder_first(tmp_path, plays=PLAYS, servo_node="servo_node", min_subscribers=2):
    """``efw record`` of every namespace first; then, ``plays`` times, a fresh servo_node and a
    command_player started together in namespace cp_k (two holds, angles 0.01 (k+1) and
    -0.01 (k+1) rad, 0.1 s apart; ``min_subscribers`` 2: the servo and the recorder, as efw demo
    plays). Returns per play (player status, the hold angles of the
    servo's segments after its initial one, the angles of the commands in the bag) and the
    players' outputs."""
    from nodetools import ros_args
    bag = tmp_path / "bag"
    ns = [f"cp_{k}" for k in range(plays)]
    rec = NodeProcess("efw_ros.cli", args=["record", "--out", str(bag)] + [a for n in ns for a in ("-n", n)])
    results, outputs = [], []
    with rec, RosHarness("player_check") as h:
        assert h.wait_for(lambda: "recording into" in rec.output(), 30), rec.output()
        for k, n in enumerate(ns):
            a = 0.01 * (k + 1)
            scenario = tmp_path / f"play_{k}.yaml"
            scenario.write_text(f"servo: {{zeta_c: 0.5, omega_c: 6.0}}\ncommands:\n  - {{t: 0.0, hold: {{angle: {a}}}}}\n"
                                f"  - {{t: 0.1, hold: {{angle: {-a}}}}}\n")
            with NodeProcess("efw_ros.ros.servo_node", args=ros_args(extra=["-r", f"__ns:=/{n}"])), \
                    NodeProcess("efw_ros.ros.command_player",
                                args=ros_args({"scenario": str(scenario), "servo_node": servo_node,
                                               "min_subscribers": min_subscribers, "wait_for_subscribers": 30.0},
                                               extra=["-r", f"__ns:=/{n}"])) as player:
                rc = player.wait(60)
                outputs.append(player.output())
                segs = h.subscribe(f"/{n}/servo/segment", Float64MultiArray, SEGMENT_QOS)
                h.wait_for(lambda segs=segs: len(segs) >= 3, 5)
                time.sleep(0.2)
                holds = [decode_segment(m).command.constant_value for m in segs.messages[1:]]
                results.append([rc, holds])
        time.sleep(0.3)
        assert rec.stop(signal.SIGINT) == 0, rec.output()
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        for k, n in enumerate(ns):
            conns = [c for c in r.connections if c.topic == f"/{n}/{ANGLE_CMD}"]
            results[k].append([r.deserialize(raw, c.msgtype).data for c, _, raw in r.messages(connections=conns)])
    return results, outputs


def test_recorder_first_then_players_every_command_reaches_the_servo(tmp_path):
    """The issue's failure (1-3 of 5 lost with a recorder subscribed first; servo_node:='' , the old
    wait for any subscriber, lost the first command of 1 in 10 plays here): now every one of the
    PLAYS x 2 commands is a segment of the servo, and in the bag."""
    results, outputs = play_with_recorder_first(tmp_path)
    for k, (rc, holds, recorded) in enumerate(results):
        a = 0.01 * (k + 1)
        assert rc == 0, outputs[k]
        assert holds == [a, -a], (k, holds, outputs[k])
        assert recorded == [a, -a], (k, recorded)


def test_a_servo_that_stops_acknowledging_fails_the_play(tmp_path):
    """The servo is frozen (SIGSTOP) after the first command: the second is never acknowledged,
    and the player says so and exits 1 after ACK_TIMEOUT_S instead of reporting success."""
    from efw_ros.ros.command_player import ACK_TIMEOUT_S
    path = tmp_path / "two.yaml"
    path.write_text("servo: {zeta_c: 0.5, omega_c: 6.0}\ncommands:\n  - {t: 0.0, hold: {angle_deg: 1.0}}\n"
                    "  - {t: 0.5, hold: {angle_deg: 2.0}}\n")
    with NodeProcess("efw_ros.ros.servo_node") as servo, \
            NodeProcess("efw_ros.ros.command_player", {"scenario": str(path), "wait_for_subscribers": 30.0}) as p:
        assert RosHarness.wait_for(lambda: "t = 0.000 s" in p.output() or not p.alive(), 40), p.output()
        servo.proc.send_signal(signal.SIGSTOP)
        try:
            t0 = time.monotonic()
            rc = p.wait(ACK_TIMEOUT_S + 30)
            waited = time.monotonic() - t0
        finally:
            servo.proc.send_signal(signal.SIGCONT)
        out = p.output()
    assert rc == 1 and "not every subscriber acknowledged" in out and "scenario done" not in out, out
    assert waited >= ACK_TIMEOUT_S, waited
