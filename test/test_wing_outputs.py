"""wing_node's new outputs from the running node: wing/hinge_wrench and wing/mesh (sizes, frames,
stamps on the cloud's grid, finite values, the mesh's vertices and z equal to the cloud's at the
same stamp, the wrench against HingeLoads evaluated on the published modal state and an
independent servo timeline), the left wing as the mirror of the right, point by point, and
/diagnostics changing level when a threshold is crossed."""
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nodetools import ClockDriver, RosHarness, reference_timeline, start_node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64, Float64MultiArray
from visualization_msgs.msg import Marker

from efw_ros.core.hinge import HingeLoads
from efw_ros.core.kinematics import wrench_mirror
from efw_ros.core.model_sources import wing_modal_model
from efw_ros.core.surface import diverging_colors, quad_elements, triangle_indices
from efw_ros.interfaces.wire import cloud_array, decode_segment, stamp_ns

F32 = 2.0 ** -23  # float32 spacing relative to the value

SEGMENT_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
STALE_NS = 100_000_000      # a sample may reflect the previous segment this long after a t0 (test_wing_node)


def _by_stamp(msgs):
    return {stamp_ns(m.header.stamp): m for m in msgs}


def _fresh(t, segs):
    """True if stamp ``t`` is not within STALE_NS after a commanded segment's start."""
    return all(not (0 <= t - s.t0_ns < STALE_NS) for s in segs[1:])


def _marker_arrays(m):
    v = np.array([(p.x, p.y, p.z) for p in m.points])
    c = np.array([(q.r, q.g, q.b, q.a) for q in m.colors], dtype=np.float32)
    return v, c


def test_wrench_and_mesh_from_the_running_node(model, cache_dir):
    ros = RosHarness("outputs_test")
    servo = start_node("efw_ros.ros.servo_node", {})
    wing = start_node("efw_ros.ros.wing_node", {"cache_dir": cache_dir, "joint_name": "flap"})
    try:
        segs = ros.subscribe("servo/segment", Float64MultiArray, SEGMENT_QOS)
        points = ros.subscribe("wing/points", PointCloud2, 1000)
        modal = ros.subscribe("wing/modal_state", JointState, 1000)
        wrench = ros.subscribe("wing/hinge_wrench", WrenchStamped, 1000)
        mesh = ros.subscribe("wing/mesh", Marker, 100, raw=True)     # decoded later: cheap under load
        sine = ros.publisher("flap_sine_cmd", Float64MultiArray, 10)
        angle = ros.publisher("flap_angle_cmd", Float64, 10)
        assert ros.wait_for(lambda: len(points) >= 3 and len(mesh) >= 1 and sine.get_subscription_count() >= 1, 60), \
            wing.output()
        sine.publish(Float64MultiArray(data=[0.4, 1.5]))
        assert ros.wait_for(lambda: len(segs) >= 2, 10)
        time.sleep(1.5)
        angle.publish(Float64(data=0.1))
        assert ros.wait_for(lambda: len(segs) >= 3, 10)
        time.sleep(0.8)
        sg = [decode_segment(m) for m in segs.messages]
        clouds = _by_stamp(points.messages)
        states = _by_stamp(modal.messages)
        wrenches = _by_stamp(wrench.messages)
        meshes = _by_stamp(mesh.decoded(Marker))
        # -- the wrench: one per cloud, same stamp and frame, finite
        assert len(wrenches) > 80 and set(wrenches) <= set(clouds)
        assert len(set(clouds) - set(wrenches)) <= 3          # a cloud in flight when the test stopped
        assert {m.header.frame_id for m in wrenches.values()} == {"wing_hinge"}
        w = {t: np.array([m.wrench.force.x, m.wrench.force.y, m.wrench.force.z,
                          m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z]) for t, m in wrenches.items()}
        assert all(np.all(np.isfinite(v)) for v in w.values())
        # against HingeLoads on the published η, η̇ and γ, γ̇, γ̈ of a servo-only timeline of the segments
        servo_tl = reference_timeline(sg)
        loads = HingeLoads.from_model(model)
        ts = np.array(sorted(t for t in w if t in states and _fresh(t, sg)), dtype=np.int64)
        assert ts.size > 60
        st = servo_tl.state(ts)
        eta = np.array([states[t].position for t in ts]).T
        eta_dot = np.array([states[t].velocity for t in ts]).T
        ref = loads.wrench(st.gamma, st.gamma_dot, st.gamma_ddot, eta, eta_dot)
        got = np.array([w[t] for t in ts]).T
        peak = np.abs(ref).max(axis=1)
        assert peak[3] > 0.1                                           # a real servo moment [N·m]
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * peak.max())
        # -- the mesh: every 5th cloud stamp (20 Hz of 100 Hz), 2250 coloured vertices on the cloud
        tm = np.array(sorted(meshes), dtype=np.int64)
        assert len(tm) >= 20 and set(tm) <= set(clouds)
        d = np.diff(tm)
        assert np.all(d % 50_000_000 == 0) and np.median(d) == 50_000_000     # every 5th stamp of the grid
        tri = triangle_indices(quad_elements(model), "right")
        checked = 0
        for t in tm:
            m = meshes[t]
            assert (m.header.frame_id, m.type, m.action, len(m.points), len(m.colors)) == ("wing_hinge", 11, 0,
                                                                                        2250, 2250)
            v, c = _marker_arrays(m)
            assert np.all(np.isfinite(v)) and np.all((c >= 0) & (c <= 1))
            cloud = cloud_array(clouds[t])
            assert np.array_equal(v, cloud[tri.ravel(), :3])           # x, y, z (so z) the cloud's exactly
            np.testing.assert_allclose(c, diverging_colors(cloud[:, 3], 0.05)[tri.ravel()], atol=1e-6)
            checked += 1
        assert checked >= 20
        assert np.abs(np.array([cloud_array(clouds[t])[:, 3] for t in tm])).max() > 0.01   # colours that vary
        assert "Traceback" not in wing.output()
    finally:
        ros.close()
        servo.close()
        wing.close()


def test_left_wing_is_the_mirror_of_the_right_in_the_running_nodes(model, cache_dir):
    """One servo, two wings (namespaces /right and /left, the servo's segments by absolute name),
    under sim time so both stamp the same grid: at every common stamp the left cloud is the right
    one mirrored (y → −y), the mesh too (its winding reversed), and the wrench is the right one
    times (1, −1, 1, −1, 1, −1). To float32 rounding, not bit for bit: each node evaluates a stamp
    alone or in a block of upcoming stamps (``core.samples``) depending on when the segments
    reached it, and the two evaluations round differently (1e-16 relative)."""
    ros = RosHarness("mirror_test")
    clock = ClockDriver(ros)
    servo = start_node("efw_ros.ros.servo_node", {"use_sim_time": True})
    wings = {side: start_node("efw_ros.ros.wing_node", {"cache_dir": cache_dir, "use_sim_time": True, "side": side,
                                                          "segment_topic": "/servo/segment", "frame_id": f"{side}_hinge"},
                              remap={"__ns": f"/{side}"}) for side in ("right", "left")}
    try:
        subs = {side: {"points": ros.subscribe(f"/{side}/wing/points", PointCloud2, 1000),
                       "mesh": ros.subscribe(f"/{side}/wing/mesh", Marker, 100, raw=True),
                       "wrench": ros.subscribe(f"/{side}/wing/hinge_wrench", WrenchStamped, 1000)}
                for side in wings}
        sine = ros.publisher("flap_sine_cmd", Float64MultiArray, 10)
        t = 1_000_000_000_000

        def step(n):
            nonlocal t
            for _ in range(n):
                t += 10_000_000
                clock.set(t)
                time.sleep(0.012)

        assert ros.wait_for(lambda: (step(1) or True) and all(len(s["points"]) >= 3 for s in subs.values())
                            and sine.get_subscription_count() >= 1, 60), wings["left"].output()
        sine.publish(Float64MultiArray(data=[0.5, 2.0]))
        time.sleep(0.3)
        step(80)
        time.sleep(0.3)
        got = {side: {k: _by_stamp(box.decoded(Marker) if k == "mesh" else box.messages) for k, box in s.items()}
               for side, s in subs.items()}
        common = sorted(set(got["right"]["points"]) & set(got["left"]["points"]))
        assert len(common) >= 70
        mirror4 = np.array([1.0, -1.0, 1.0, 1.0])
        moved = 0
        for ts in common:
            r, lft = cloud_array(got["right"]["points"][ts]), cloud_array(got["left"]["points"][ts])
            assert np.all(np.abs(lft - r * mirror4) <= F32 * np.abs(r))   # float32 rounding (see docstring)
            moved += np.abs(r[:, 3]).max() > 1e-3
            assert got["left"]["points"][ts].header.frame_id == "left_hinge"
        assert moved >= 30
        wc = sorted(set(got["right"]["wrench"]) & set(got["left"]["wrench"]))
        assert len(wc) >= 70
        for ts in wc:
            a, b = (np.array([m.wrench.force.x, m.wrench.force.y, m.wrench.force.z, m.wrench.torque.x,
                              m.wrench.torque.y, m.wrench.torque.z]) for m in (got["right"]["wrench"][ts],
                                                                                got["left"]["wrench"][ts]))
            np.testing.assert_allclose(b, a * wrench_mirror("left"), rtol=1e-12, atol=1e-14)
        mc = sorted(set(got["right"]["mesh"]) & set(got["left"]["mesh"]))
        assert len(mc) >= 12
        for ts in mc:
            (vr, cr), (vl, cl) = (_marker_arrays(got[s]["mesh"][ts]) for s in ("right", "left"))
            vr, vl, cr, cl = vr.reshape(-1, 3, 3), vl.reshape(-1, 3, 3), cr.reshape(-1, 3, 4), cl.reshape(-1, 3, 4)
            ref = vr[:, [0, 2, 1]] * np.array([1.0, -1.0, 1.0])
            assert np.all(np.abs(vl - ref) <= F32 * np.abs(ref))
            np.testing.assert_allclose(cl, cr[:, [0, 2, 1]], rtol=0, atol=1e-6)
        for p in wings.values():
            assert "Traceback" not in p.output()
    finally:
        ros.close()
        servo.close()
        for p in wings.values():
            p.close()


def _statuses(box, name):
    return [s for m in box.messages for s in m.status if s.name == name]


def test_diagnostics_levels_follow_the_thresholds(cache_dir):
    """A slow small sine is OK; a fast large one crosses γ̇²/ω₁² > 0.05 (and |w|/span > 0.25): WARN with
    the values; a hold brings OK back. A rejected command makes the servo WARN for one period."""
    ros = RosHarness("diag_test")
    servo = start_node("efw_ros.ros.servo_node", {"omega_c": 40.0, "joint_name": "right_flap"}, remap={"__ns": "/rw"})
    wing = start_node("efw_ros.ros.wing_node", {"cache_dir": cache_dir, "joint_name": "right_flap"},
                      remap={"__ns": "/rw"})
    try:
        diag = ros.subscribe("/diagnostics", DiagnosticArray, 100)
        sine = ros.publisher("/rw/flap_sine_cmd", Float64MultiArray, 10)
        angle = ros.publisher("/rw/flap_angle_cmd", Float64, 10)
        wing_name, servo_name = "/rw/wing_node: wing", "/rw/servo_node: servo"

        def last(name):
            st = _statuses(diag, name)
            return st[-1] if st else None

        def wait_level(name, level, timeout=20):
            return ros.wait_for(lambda: last(name) is not None and last(name).level == bytes([level]), timeout)

        assert ros.wait_for(lambda: sine.get_subscription_count() >= 1, 30)
        sine.publish(Float64MultiArray(data=[0.05, 0.5]))
        assert wait_level(wing_name, 0, 40), [(s.level, s.message) for s in _statuses(diag, wing_name)]
        s = last(wing_name)
        assert s.hardware_id == "right_flap" and float(dict((k.key, k.value) for k in s.values)[
            "peak gamma_dot^2/omega_1^2"]) < 0.05
        assert wait_level(servo_name, 0, 10) and last(servo_name).hardware_id == "right_flap"
        n0 = len(_statuses(diag, wing_name))
        sine.publish(Float64MultiArray(data=[0.6, 1.5]))              # γ̇ up to 5.7 rad/s: γ̇²/ω₁² ≈ 0.12
        assert wait_level(wing_name, 1), [(s.level, s.message) for s in _statuses(diag, wing_name)]
        s = last(wing_name)
        v = {k.key: k.value for k in s.values}
        assert "gamma_dot^2/omega_1^2" in s.message and float(v["peak gamma_dot^2/omega_1^2"]) > 0.05
        assert len(_statuses(diag, wing_name)) > n0
        angle.publish(Float64(data=0.0))
        assert wait_level(wing_name, 0, 20), [(s.level, s.message) for s in _statuses(diag, wing_name)[-5:]]
        # the servo: a rejected command (beyond max_angle) warns for one period, then OK again
        k = len(_statuses(diag, servo_name))
        angle.publish(Float64(data=3.0))
        assert wait_level(servo_name, 1), [(s.level, s.message) for s in _statuses(diag, servo_name)]
        sv = {kv.key: kv.value for kv in last(servo_name).values}
        assert sv["commands rejected"] == "1" and sv["commands accepted"] == "3" and "rejected" in last(servo_name).message
        assert sv["current command"] == "hold 0 rad" and sv["command-queue overflows"] == "0"
        assert int(sv["segments published"]) == 4
        assert wait_level(servo_name, 0)
        assert len(_statuses(diag, servo_name)) > k
        # 1 Hz
        stamps = [stamp_ns(m.header.stamp) for m in diag.messages if m.status[0].name == servo_name]
        assert 0.8e9 < float(np.median(np.diff(stamps))) < 1.2e9
    finally:
        ros.close()
        servo.close()
        wing.close()


@pytest.mark.parametrize("params, text", [
    ({"side": "centre"}, "side"),
    ({"joint_name": ""}, "joint_name"),
    ({"mesh_rate_hz": -1.0}, "mesh_rate_hz"),
    ({"mesh_color_range_m": -0.01}, "mesh_color_range_m"),
])
def test_bad_output_parameters_exit_2_with_one_fatal_line(cache_dir, params, text):
    from nodetools import run_to_exit
    rc, out = run_to_exit("efw_ros.ros.wing_node", dict(params, cache_dir=cache_dir), timeout=60)
    fatal = [ln for ln in out.splitlines() if "[FATAL]" in ln]
    assert rc == 2 and len(fatal) == 1 and text in fatal[0], out
    assert "Traceback" not in out


def test_mesh_rate_and_mesh_off(cache_dir):
    """mesh_rate_hz 50 at a 100 Hz cloud: every 2nd cloud stamp, coloured over the range given;
    mesh_rate_hz 0: no mesh, the other outputs as before."""
    ros = RosHarness("mesh_rate_test")
    servo = start_node("efw_ros.ros.servo_node", {})
    common = {"cache_dir": cache_dir, "segment_topic": "/servo/segment"}
    fast = start_node("efw_ros.ros.wing_node", dict(common, mesh_rate_hz=50.0, mesh_color_range_m=0.02),
                      remap={"__ns": "/fast"})
    off = start_node("efw_ros.ros.wing_node", dict(common, mesh_rate_hz=0.0), remap={"__ns": "/off"})
    try:
        fast_mesh = ros.subscribe("/fast/wing/mesh", Marker, 100, raw=True)
        fast_points = ros.subscribe("/fast/wing/points", PointCloud2, 1000)
        off_mesh = ros.subscribe("/off/wing/mesh", Marker, 100, raw=True)
        off_points = ros.subscribe("/off/wing/points", PointCloud2, 1000)
        off_wrench = ros.subscribe("/off/wing/hinge_wrench", WrenchStamped, 1000)
        sine = ros.publisher("flap_sine_cmd", Float64MultiArray, 10)
        assert ros.wait_for(lambda: len(off_points) >= 20 and len(fast_mesh) >= 2 and sine.get_subscription_count(), 60), \
            fast.output() + off.output()
        sine.publish(Float64MultiArray(data=[0.5, 1.0]))
        assert ros.wait_for(lambda: len(fast_mesh) >= 40 and len(off_wrench) >= 60, 30)
        assert len(off_mesh) == 0 and "no wing/mesh" in off.output()
        assert "colours ±0.02 m" in fast.output()
        meshes = _by_stamp(fast_mesh.decoded(Marker))
        tm = np.array(sorted(meshes), dtype=np.int64)
        clouds = _by_stamp(fast_points.messages)
        d = np.diff(tm)
        assert len(set(tm) & set(clouds)) >= 30 and np.all(d % 20_000_000 == 0) and np.median(d) == 20_000_000
        tri = triangle_indices(quad_elements(wing_modal_model(cache_dir=cache_dir)), "right").ravel()
        t = [x for x in tm if x in clouds][-1]
        _, c = _marker_arrays(meshes[t])
        np.testing.assert_allclose(c, diverging_colors(cloud_array(clouds[t])[:, 3], 0.02)[tri], atol=1e-6)
    finally:
        ros.close()
        for p in (servo, fast, off):
            p.close()
