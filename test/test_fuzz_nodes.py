"""ROS-level fuzzing: a few hundred random bad messages and parameter sets to a running servo_node
and wing_node (separate processes), between valid commands.

- flap_angle_cmd: NaN, ±inf, huge, beyond max_angle; flap_sine_cmd: wrong lengths (0, 1, 4–12),
  NaN/inf, negative amplitudes, frequencies beyond max_frequency_hz, |offset| + amplitude beyond
  max_angle; servo/segment to wing_node: foreign layouts, wrong lengths, NaN/inf, bad times, t0
  beyond int64, finite values without a finite response (1e300 Hz, ω_c = 1e300);
  random parameter sets to both nodes (wrong types, NaN, out of range, read-only, undeclared);
- both nodes keep running, every output is finite, RSS stays flat (±5 MiB from after the first
  batch to the end);
- the state after them equals the state without them: the servo published exactly one segment per
  valid command (and per accepted live change), its joint_states equal the closed form chained
  through those segments, and the wing's modal states equal the core's chained from them.

The random messages come from a seeded generator (one fixed list per run: reproducible)."""
import math
import time

import numpy as np
from nodetools import RosHarness, reference_timeline, start_node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension
from test_wing_node import LOADED_DELAY_MS, SEGMENT_QOS

from efw_ros.core.errors import InputError
from efw_ros.core.model_sources import wing_modal_model
from efw_ros.interfaces.wire import SEGMENT_LABEL, SEGMENT_V1_LABEL, cloud_array, decode_segment, stamp_ns

BAD_FLOATS = [math.nan, math.inf, -math.inf, 1e300, -1e300, 1.7e308, 4.0, -3.2, 1e9]
SEED = 20261223


def bad_angle(rng):
    return Float64(data=float(rng.choice(BAD_FLOATS)))


def bad_sine(rng):
    kind = rng.integers(6)
    if kind == 0:                                    # wrong length
        n = int(rng.choice([0, 1, 4, 5, 7, 12]))
        return Float64MultiArray(data=[float(x) for x in rng.uniform(0, 0.1, n)])
    d = [0.1, 1.0, 0.0]
    if kind == 1:
        d[rng.integers(3)] = float(rng.choice([math.nan, math.inf, -math.inf]))
    elif kind == 2:
        d[0] = -float(rng.uniform(1e-6, 1e6))       # negative amplitude
    elif kind == 3:
        d[1] = float(rng.choice([25.0, 1e6, 1e300, -1.0]))   # beyond max_frequency_hz 20 Hz, negative
    elif kind == 4:
        d[0], d[2] = 1.0, 0.6                        # |offset| + amplitude > max_angle 1.5
    else:
        d[0] = float(rng.choice([1e300, 1.7e308]))
    bad_offset = kind == 4 or not all(map(math.isfinite, d[2:]))
    return Float64MultiArray(data=d[:2] if rng.integers(2) and not bad_offset else d)


def bad_segment(rng):
    good = [1000.0, 0.0, 0.0, 0.1, 1.0, 0.0, 0.5, 6.0, 0.0, 0.0]
    kind = rng.integers(7)
    label, size, data, offset = SEGMENT_V1_LABEL, 10, list(good), 0     # version 1: 10 values
    if kind == 0:
        label = rng.choice(["", "t0_sec", SEGMENT_LABEL, SEGMENT_V1_LABEL + ",x", "garbage"])
    elif kind == 1:
        size = int(rng.choice([0, 9, 11, 2 ** 31]))
    elif kind == 2:
        data = [float(x) for x in rng.uniform(-1, 1, int(rng.choice([0, 3, 9])))]
    elif kind == 3:
        data[int(rng.integers(10))] = float(rng.choice([math.nan, math.inf, -math.inf]))
    elif kind == 4:
        data[0], data[1] = float(rng.choice([-1.0, 0.5, 1e300, 9.3e9])), float(rng.choice([0.0, -1.0, 2e9, 0.5]))
    elif kind == 5:
        data[4] = float(rng.choice([1e200, 1e300, 1.7e308]))           # a sine at an absurd frequency
    else:
        data[7] = float(rng.choice([1e160, 1e300]))                     # ω_c without a finite response
    if kind in (2,) and rng.integers(2):
        offset = int(rng.integers(1, 20))
    msg = Float64MultiArray(data=data)
    msg.layout.dim = [MultiArrayDimension(label=str(label), size=size, stride=size)]
    msg.layout.data_offset = offset
    return msg


def bad_servo_parameters(rng):
    name = str(rng.choice(["zeta_c", "omega_c", "max_angle", "max_frequency_hz", "publish_rate_hz",
                           "initial_angle", "joint_name", "no_such_parameter"]))
    values = [math.nan, math.inf, -math.inf, -1.0, 1e6, "text", True, 7, [0.5, 0.6]]
    value = 3.5 if name == "joint_name" else values[int(rng.integers(len(values)))]
    return {name: value}


def try_decode(msg):
    try:
        return decode_segment(msg)
    except InputError:
        return None


def test_random_bad_messages_and_parameters_change_nothing(tmp_path):
    rng = np.random.default_rng(SEED)
    ros = RosHarness("fuzz_nodes_test")
    servo = start_node("efw_ros.ros.servo_node", {"zeta_c": 0.5, "omega_c": 6.0})
    wing = start_node("efw_ros.ros.wing_node", {"cache_dir": str(tmp_path), "publish_delay_ms": LOADED_DELAY_MS})
    try:
        segs = ros.subscribe("servo/segment", Float64MultiArray, SEGMENT_QOS)
        joints = ros.subscribe("joint_states", JointState, 5000, raw=True)
        points = ros.subscribe("wing/points", PointCloud2, 5000, raw=True)
        modal = ros.subscribe("wing/modal_state", JointState, 5000, raw=True)
        angle = ros.publisher("flap_angle_cmd", Float64, QoSProfile(depth=1000))
        sine = ros.publisher("flap_sine_cmd", Float64MultiArray, QoSProfile(depth=1000))
        # a second writer on servo/segment sending only bad segments (rejected: no new servo either)
        fake = ros.publisher("servo/segment", Float64MultiArray, SEGMENT_QOS)
        assert ros.wait_for(lambda: len(points) >= 5 and angle.get_subscription_count() >= 1
                            and sine.get_subscription_count() >= 1 and fake.get_subscription_count() >= 2, 60), \
            wing.output()
        valid = [lambda: sine.publish(Float64MultiArray(data=[0.3, 2.0])),
                 lambda: angle.publish(Float64(data=0.2)),
                 lambda: sine.publish(Float64MultiArray(data=[0.25, 1.0, -0.1])),
                 lambda: ros.set_parameters("servo_node", {"zeta_c": 0.7}),      # a live change: a segment
                 lambda: angle.publish(Float64(data=-0.1))]
        n_bad = n_params = 0
        rss = None
        for batch, good in enumerate(valid):
            for _ in range(60):
                k = rng.integers(10)
                if k < 3:
                    angle.publish(bad_angle(rng))
                elif k < 6:
                    sine.publish(bad_sine(rng))
                elif k < 9:
                    fake.publish(bad_segment(rng))
                else:
                    params = bad_servo_parameters(rng)
                    node = "servo_node" if rng.integers(3) else "wing_node"
                    try:
                        results = ros.set_parameters(node, params)
                    except (TypeError, ValueError, AttributeError):
                        results = []              # not even expressible as a ROS parameter: nothing sent
                    assert all(not r.successful for r in results), (node, params)
                    n_params += 1
                n_bad += 1
                time.sleep(0.003)
            ros.wait_for(lambda: False, 0.3)
            if batch == 0:
                rss = (servo.rss_bytes(), wing.rss_bytes())
            before = len(segs)
            good()
            assert ros.wait_for(lambda b=before: len(segs) >= b + 1, 10), servo.output()
            ros.wait_for(lambda: False, 0.4)
        ros.wait_for(lambda: False, 1.0)
        rss_end = (servo.rss_bytes(), wing.rss_bytes())
        assert servo.alive() and wing.alive()
        print(f"\n{n_bad} bad messages ({n_params} parameter sets); RSS servo {rss[0] >> 20} → {rss_end[0] >> 20} MiB, "
              f"wing {rss[1] >> 20} → {rss_end[1] >> 20} MiB")
        for a, b in zip(rss, rss_end):
            assert abs(b - a) <= 5 << 20, (rss, rss_end)
        # the state without the bad messages: one segment per valid command, nothing else
        got = [s for s in map(try_decode, segs.messages) if s is not None]
        mine = [s for s in got if s.servo.omega_c == 6.0 and s.t0_ns > 10 ** 15]   # the servo's, not the bad ones
        assert len(mine) == 1 + len(valid), "\n".join(f"{s.t0_ns} {s.command} {s.servo}" for s in mine)
        assert mine[4].servo.zeta_c == 0.7 and mine[5].command.offset == -0.1
        tl = reference_timeline(mine)
        js = joints.decoded(JointState)
        t = np.array([stamp_ns(m.header.stamp) for m in js], dtype=np.int64)
        pos = np.array([m.position[0] for m in js])
        vel = np.array([m.velocity[0] for m in js])
        assert np.isfinite(pos).all() and np.isfinite(vel).all() and t.size > 500
        st = tl.state(t)
        np.testing.assert_allclose(pos, st.gamma, rtol=0, atol=1e-9)
        np.testing.assert_allclose(vel, st.gamma_dot, rtol=0, atol=1e-8)
        model = wing_modal_model(cache_dir=str(tmp_path))
        wtl = reference_timeline(mine, model)
        ms = modal.decoded(JointState)
        fresh = ms                      # every modal state (publish_delay_ms: none computed before its segment)
        tm = np.array([stamp_ns(m.header.stamp) for m in fresh], dtype=np.int64)
        eta = np.array([list(m.position) for m in fresh]).T
        assert np.isfinite(eta).all() and tm.size > 300
        np.testing.assert_allclose(eta, wtl.state(tm).eta, rtol=1e-9, atol=1e-15)
        clouds = [cloud_array(m) for m in points.decoded(PointCloud2)]
        assert len(clouds) > 300 and all(np.isfinite(c).all() for c in clouds)
        out_w, out_s = wing.output(), servo.output()
        assert "new servo" not in out_w and "Traceback" not in out_w and "Traceback" not in out_s
        assert "ignored" in out_w and "rejected" in out_s
    finally:
        ros.close()
        servo.close()
        wing.close()

