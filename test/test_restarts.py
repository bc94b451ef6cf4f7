"""Restarts (kill -9) in the middle of the paper's scenario (Table 3: a 30°, 1 Hz sine from rest,
the 5° glide hold at 4.2 s), the nodes as separate processes:

- wing_node killed and started again re-synchronises from the ``servo/segment`` transient-local
  history: every cloud of the restarted wing, like every cloud of a wing that ran throughout,
  equals the core's closed form chained from the servo's segments at its stamp (float32);
- servo_node killed and started again: wing_node follows the new servo (its publication
  sequence restarts) from the new servo's first segment with the modes at rest, warns once,
  counts it in /diagnostics, and never publishes a non-finite value.
"""
import math
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nodetools import RosHarness, reference_timeline, start_node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64, Float64MultiArray
from test_wing_node import LOADED_DELAY_MS, SEGMENT_QOS, assert_f32_close, expected_cloud

from efw_ros.interfaces.wire import cloud_array, decode_segment, stamp_ns

SINE = [math.radians(30.0), 1.0]      # Table 3: 30°, 1 Hz
#: a cloud computed before a segment arrived would match the history without it this soon after
#: its start; with publish_delay_ms none may (the tests assert 0 such clouds)
STALE_NS = 100_000_000
GLIDE = math.radians(5.0)             # the glide hold at t = 4.2 s


def last_stamp(inbox) -> int:
    """Stamp of the newest message of a raw PointCloud2 inbox (0 if none)."""
    from rclpy.serialization import deserialize_message
    items = inbox.messages
    return stamp_ns(deserialize_message(items[-1], PointCloud2).header.stamp) if items else 0


def clouds_of(inbox):
    return [(stamp_ns(m.header.stamp), cloud_array(m)) for m in inbox.decoded(PointCloud2)]


def check_against(model, clouds, segs, t_from=0):
    """Every cloud stamped ≥ t_from equals the closed form chained from ``segs`` (modes at rest at
    the first), or within STALE_NS after a segment's start the closed form without it (computed
    before it arrived). (clouds checked, stale ones)."""
    tl = reference_timeline(segs, model)
    starts = [s.t0_ns for s in segs]
    n = stale = 0
    for t, c in clouds:
        if t < t_from:
            continue
        assert np.all(np.isfinite(c))
        ref, _ = expected_cloud(model, tl, t)
        if not np.all(np.abs(c - ref) <= 2.0 ** -23 * np.abs(ref) + 1e-12):
            k = int(np.searchsorted(starts, t, side="right")) - 1
            assert k >= 1 and t - starts[k] < STALE_NS, f"cloud at {t} matches no segment history"
            ref, _ = expected_cloud(model, reference_timeline(segs[:k], model), t)
            stale += 1
        assert_f32_close(c, ref)
        n += 1
    return n, stale


def test_wing_killed_and_restarted_resynchronises_from_the_segment_history(model, cache_dir):
    ros = RosHarness("restart_wing_test")
    servo = start_node("efw_ros.ros.servo_node", {"zeta_c": 0.5, "omega_c": 6.0})
    common = {"cache_dir": cache_dir, "segment_topic": "/servo/segment", "publish_delay_ms": LOADED_DELAY_MS}
    steady = start_node("efw_ros.ros.wing_node", common, remap={"__ns": "/steady"})
    victim = start_node("efw_ros.ros.wing_node", common, remap={"__ns": "/victim"})
    again = None
    try:
        segs = ros.subscribe("/servo/segment", Float64MultiArray, SEGMENT_QOS)
        steady_pts = ros.subscribe("/steady/wing/points", PointCloud2, 1000, raw=True)
        victim_pts = ros.subscribe("/victim/wing/points", PointCloud2, 1000, raw=True)
        sine = ros.publisher("/flap_sine_cmd", Float64MultiArray, QoSProfile(depth=10))
        hold = ros.publisher("/flap_angle_cmd", Float64, QoSProfile(depth=10))
        assert ros.wait_for(lambda: len(steady_pts) >= 3 and len(victim_pts) >= 3 and len(segs) >= 1
                            and sine.get_subscription_count() >= 1 and hold.get_subscription_count() >= 1, 60), \
            steady.output() + victim.output()
        sine.publish(Float64MultiArray(data=SINE))
        assert ros.wait_for(lambda: len(segs) >= 2, 10)
        t_sine = time.monotonic()
        ros.wait_for(lambda: False, 2.0)
        victim.kill()                                    # SIGKILL, mid-sine
        n_before = len(victim_pts)
        ros.wait_for(lambda: False, 1.0)
        again = start_node("efw_ros.ros.wing_node", common, remap={"__ns": "/victim"})
        assert ros.wait_for(lambda: len(victim_pts) >= n_before + 20, 60), again.output()   # publishing again
        ros.wait_for(lambda: False, max(0.0, 4.2 - (time.monotonic() - t_sine)))
        hold.publish(Float64(data=GLIDE))               # the glide at 4.2 s (later if the restart took longer)
        assert ros.wait_for(lambda: len(segs) >= 3, 10)
        assert ros.wait_for(lambda: len(victim_pts) >= n_before + 150, 60), again.output()
        ros.wait_for(lambda: False, 1.0)
        s = [decode_segment(m) for m in segs.messages]
        assert len(s) == 3 and s[2].command.offset == pytest.approx(GLIDE)
        restarted = clouds_of(victim_pts)[n_before:]
        t_restart = restarted[0][0]
        assert s[1].t0_ns + 2_500_000_000 < t_restart < s[2].t0_ns   # it did restart mid-sine, before the glide
        n, stale = check_against(model, restarted, s)
        assert n >= 150 and stale == 0, (n, stale)
        n_steady, stale_steady = check_against(model, clouds_of(steady_pts), s)
        assert n_steady >= 400 and stale_steady == 0
        # and the wings agree with each other: the restarted one's γ and w against the steady one's
        # closed form at the restarted one's stamps are the same numbers as above (one reference)
        assert np.abs(np.array([c[:, 3] for _, c in restarted])).max() > 1e-4     # a deformed, moving wing
        out = again.output()
        assert "does not start at rest" not in out and "new servo" not in out and "Traceback" not in out
    finally:
        ros.close()
        for p in (servo, steady, victim, again):
            if p is not None:
                p.close()


def _wing_values(diag, name):
    vals = [dict((v.key, v.value) for v in st.values) for m in diag.messages for st in m.status if st.name == name]
    return vals[-1] if vals else {}


def test_servo_killed_and_restarted_the_wing_follows_the_new_servo(model, cache_dir):
    ros = RosHarness("restart_servo_test")
    servo = start_node("efw_ros.ros.servo_node", {"zeta_c": 0.5, "omega_c": 6.0})
    wing = start_node("efw_ros.ros.wing_node", {"cache_dir": cache_dir, "publish_delay_ms": LOADED_DELAY_MS})
    new = None
    try:
        segs = ros.subscribe("servo/segment", Float64MultiArray, SEGMENT_QOS)
        pts = ros.subscribe("wing/points", PointCloud2, 1000, raw=True)
        diag = ros.subscribe("/diagnostics", DiagnosticArray, 100)
        sine = ros.publisher("flap_sine_cmd", Float64MultiArray, QoSProfile(depth=10))
        assert ros.wait_for(lambda: len(pts) >= 3 and sine.get_subscription_count() >= 1, 60), wing.output()
        sine.publish(Float64MultiArray(data=SINE))
        assert ros.wait_for(lambda: len(segs) >= 2, 10)
        ros.wait_for(lambda: False, 2.0)
        servo.kill()                                     # SIGKILL, mid-sine
        ros.wait_for(lambda: False, 1.0)
        old = [decode_segment(m) for m in segs.messages]
        assert len(old) == 2
        new = start_node("efw_ros.ros.servo_node", {"zeta_c": 0.5, "omega_c": 6.0})
        assert ros.wait_for(lambda: len(segs) >= 3 and sine.get_subscription_count() >= 1, 30), new.output()
        # the wing follows once it has discovered the new servo (0.3 s here; 2.8 s seen with a busy core)
        assert ros.wait_for(lambda: _wing_values(diag, "/wing_node: wing").get("servo restarts followed") == "1",
                            30), wing.output()
        sine.publish(Float64MultiArray(data=[0.2, 2.0]))     # the new servo's commands are followed too
        assert ros.wait_for(lambda: len(segs) >= 4, 10)
        t4 = decode_segment(segs.messages[3]).t0_ns
        assert ros.wait_for(lambda: last_stamp(pts) > t4 + 1_000_000_000, 30)
        fresh = [decode_segment(m) for m in segs.messages][2:]
        assert len(fresh) == 2 and fresh[0].t0_ns > old[1].t0_ns + 2_900_000_000
        assert (fresh[0].gamma0, fresh[0].gamma_dot0, fresh[0].command.offset) == (0.0, 0.0, 0.0)   # at rest
        clouds = clouds_of(pts)
        assert all(np.all(np.isfinite(c)) for _, c in clouds)
        # up to the new servo's start: the old servo's segments; from it on: the new servo's, modes at rest
        n_old, _ = check_against(model, [(t, c) for t, c in clouds if t < fresh[0].t0_ns], old)
        # from the new servo's start: the old servo's last command continued until its first segment
        # reached the wing (discovery, ~0.1–0.3 s), then the new servo's chain — one switch
        after = sorted((t, c) for t, c in clouds if t >= fresh[0].t0_ns)
        new_tls = [reference_timeline(fresh, model), reference_timeline(fresh[:1], model)]   # (stale: the hold only)

        def matches(t, c, tl):
            ref = expected_cloud(model, tl, t)[0]
            return bool(np.all(np.abs(c - ref) <= 2.0 ** -23 * np.abs(ref) + 1e-12))
        is_new = [matches(t, c, new_tls[0]) or (t < fresh[1].t0_ns + STALE_NS and matches(t, c, new_tls[1]))
                  for t, c in after]
        k = is_new.index(True)
        assert not any(is_new[:k]) and all(is_new[k:]), "more than one switch to the new servo"
        n_cont, _ = check_against(model, after[:k], old)                # the old chain, continued
        n_new, stale = check_against(model, after[k:], fresh)
        switch_ms = (after[k][0] - fresh[0].t0_ns) * 1e-6
        print(f"\nswitched to the new servo {switch_ms:.0f} ms after its first segment's t0; {n_old} clouds before, "
              f"{n_cont} continuing the old command, {n_new} from the new servo")
        assert n_old >= 250 and n_new >= 100 and stale == 0, (n_old, n_new, switch_ms, stale)   # ≥ 1 s of each
        out = wing.output()
        assert out.count("from a new servo") == 1 and "Traceback" not in out and wing.alive()
    finally:
        ros.close()
        for p in (servo, wing, new):
            if p is not None:
                p.close()
