"""ros.intake: lost messages counted from the publication sequence numbers (SequenceGaps), and
the nodes' command and segment intakes under an overflow provoked by stopping the node
(SIGSTOP) while messages keep coming: every message published is either taken or counted as
lost, the count is in the diagnostics and in one warning."""
import signal
import time

from diagnostic_msgs.msg import DiagnosticArray
from nodetools import RosHarness, start_node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray

from efw_ros.interfaces.wire import decode_segment
from efw_ros.ros.intake import SequenceGaps

SEGMENT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


def info(seq):
    return {"publication_sequence_number": seq, "source_timestamp": 0}


def test_sequence_gaps_one_publisher():
    g = SequenceGaps()
    assert [g.see(info(s)) for s in (7, 8, 9, 12, 13, 20)] == [0, 0, 0, 2, 0, 6]   # 7: joined late, not lost
    assert g.lost == 8


def test_sequence_gaps_two_publishers_interleaved_and_a_restart():
    g = SequenceGaps()
    seqs = [100, 1, 101, 2, 103, 4, 104, 7]    # A: 100 101 103 104 (102 lost), B: 1 2 4 7 (3, 5, 6 lost)
    assert [g.see(info(s)) for s in seqs] == [0, 0, 0, 0, 1, 1, 0, 2] and g.lost == 4
    g2 = SequenceGaps()
    assert sum(g2.see(info(s)) for s in (5, 6, 7, 1, 2, 4)) == 1   # a restarted publisher counts afresh


def test_sequence_gaps_without_numbers_count_nothing():
    g = SequenceGaps(max_publishers=2)
    assert g.see({}) == 0 and g.see(None) == 0 and g.see(info(None)) == 0 and g.see(info(0)) == 0
    for s in (5, 3, 1):                      # three publishers, two followed: the oldest (5) is forgotten
        assert g.see(info(s)) == 0
    assert g.see(info(7)) == 3 and g.lost == 3   # continues the one at 3 (the largest below 7)


def diag_values(diag, name_part):
    for m in reversed(diag.messages):
        for st in m.status:
            if name_part in st.name:
                return {kv.key: kv.value for kv in st.values}
    return None


def test_servo_counts_commands_lost_to_a_full_queue():
    """The servo is stopped while 1500 commands are published by a writer keeping the last 100
    (the writer overwrites what the stopped reader has not acknowledged): after it resumes,
    every command is either a segment or counted lost, and it says so."""
    servo = start_node("efw_ros.ros.servo_node", {"publish_rate_hz": 50.0})
    ros = RosHarness("intake_servo")
    try:
        segs = ros.subscribe("servo/segment", Float64MultiArray, SEGMENT_QOS)
        diag = ros.subscribe("/diagnostics", DiagnosticArray, 100)
        ros.subscribe("joint_states", JointState, 10)
        cmd = ros.publisher("flap_angle_cmd", Float64, QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                                                                  reliability=ReliabilityPolicy.RELIABLE))
        assert ros.wait_for(lambda: len(segs) >= 1 and cmd.get_subscription_count() >= 1, 30), servo.output()
        cmd.publish(Float64(data=0.01))                      # the first: its sequence number is seen
        assert ros.wait_for(lambda: len(segs) >= 2, 10), servo.output()
        servo.proc.send_signal(signal.SIGSTOP)
        try:
            time.sleep(0.2)
            n = 1500
            for k in range(n):
                cmd.publish(Float64(data=0.001 * (k % 100)))
            time.sleep(0.5)
        finally:
            servo.proc.send_signal(signal.SIGCONT)

        def settled():
            v = diag_values(diag, "servo")
            return v is not None and int(v["commands accepted"]) + int(v["command-queue overflows"]) == n + 1
        assert ros.wait_for(settled, 20), (diag_values(diag, "servo"), servo.output())
        v = diag_values(diag, "servo")
        lost, accepted = int(v["command-queue overflows"]), int(v["commands accepted"])
        assert lost >= n - 1000 and accepted >= 100                   # at least the writer's last 100 arrive
        assert ros.wait_for(lambda: len(segs) == 1 + accepted, 10)    # the initial hold + one per accepted
        assert [decode_segment(m).command.constant_value for m in segs.messages[-3:]] == \
            [0.001 * (k % 100) for k in range(n - 3, n)]
        out = servo.output()
        assert "command(s) lost before this node could take them" in out and "flap_angle_cmd" in out
        assert out.count("command(s) lost") <= 2                      # throttled
        assert servo.alive()
    finally:
        ros.close()
        servo.close()


def test_wing_counts_segments_lost_when_the_servo_history_overflows(cache_dir):
    """The wing is stopped while the servo publishes more segments than its writer keeps (1000):
    after it resumes, every segment is either chained or counted lost, in the diagnostics."""
    servo = start_node("efw_ros.ros.servo_node", {"publish_rate_hz": 50.0})
    wing = start_node("efw_ros.ros.wing_node", {"cache_dir": cache_dir, "publish_rate_hz": 50.0})
    ros = RosHarness("intake_wing")
    try:
        segs = ros.subscribe("servo/segment", Float64MultiArray, SEGMENT_QOS)
        diag = ros.subscribe("/diagnostics", DiagnosticArray, 100)
        modal = ros.subscribe("wing/modal_state", JointState, 10)
        cmd = ros.publisher("flap_angle_cmd", Float64, QoSProfile(depth=5000))
        assert ros.wait_for(lambda: len(modal) >= 3 and cmd.get_subscription_count() >= 1, 120), wing.output()
        wing.proc.send_signal(signal.SIGSTOP)
        try:
            n = 1500
            for k in range(n):
                cmd.publish(Float64(data=0.001 * (k % 100)))
                if k % 100 == 99:
                    time.sleep(0.05)
            def servo_done():  # every command taken: a segment each, or counted lost by the servo
                v = diag_values(diag, "servo")
                return v is not None and int(v["segments published"]) + int(v["command-queue overflows"]) >= n + 1
            # the servo's own count, not this test's subscriber (whose reader queue may overflow
            # on a busy machine: once only 1 of the 1501 was missing there)
            assert ros.wait_for(servo_done, 60), diag_values(diag, "servo")
        finally:
            wing.proc.send_signal(signal.SIGCONT)
        total = int(diag_values(diag, "servo")["segments published"])
        assert total > 1000 and len(segs) <= total

        def settled():
            v = diag_values(diag, "wing")
            return v is not None and int(v["segments chained"]) + int(v["segments lost"]) == total
        assert ros.wait_for(settled, 30), (diag_values(diag, "wing"), wing.output())
        v = diag_values(diag, "wing")
        assert int(v["segments lost"]) > 0               # more than the writer keeps and the transport buffers
        assert "segment(s) lost before this node could take them" in wing.output()
        assert wing.alive()
    finally:
        ros.close()
        wing.close()
        servo.close()
