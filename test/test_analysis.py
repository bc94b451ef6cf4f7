"""efw analyze without ROS: synthetic rosbag2 bags written with rosbags (what ros2 bag record
writes), decoded, re-evaluated and reported; bad input exits 2 with one line."""
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from efw_ros.analysis.bag import read_bag
from efw_ros.analysis.figures import MAX_GIF_FRAMES
from efw_ros.analysis.reevaluation import POINT_TOL, reevaluate, unique_segments
from efw_ros.analysis.report import analyze
from efw_ros.core.hinge import HingeLoads
from efw_ros.core.kinematics import deformed_positions, elastic_displacement, wrench_mirror
from efw_ros.core.model_sources import modal_model_for
from efw_ros.core.response import ROW_GAMMA, ROW_GAMMA_DDOT, ROW_GAMMA_DOT
from efw_ros.core.scenario import Scenario
from efw_ros.core.servo import FlapCommand, Servo
from efw_ros.core.timeline import Timeline
from efw_ros.core.trajectory import Trajectory
from efw_ros.core.wing_config import load_wing_config
from efw_ros.interfaces.wire import SEGMENT_LABEL, ServoSegment, segment_values

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
T0 = 1_700_000_000_000_000_000     # a wall-clock-like start [ns]
SCENARIO = Scenario(Servo(0.5, 6.0), 0.0, ((0.0, FlapCommand.sine(math.radians(20.0), 2.0)),
                                           (0.8, FlapCommand.hold(math.radians(4.0)))))


@pytest.fixture(scope="module")
def small_wing(tmp_path_factory):
    """A 6 x 4 element wing with 4 modes (35 nodes): quick to solve."""
    d = tmp_path_factory.mktemp("wing")
    cfg = yaml.safe_load(open(Path(__file__).resolve().parents[1] / "config" / "rrs_wing.yaml"))
    cfg["mesh"] = {"span_elements": 6, "chord_elements": 4}
    cfg["modes"] = {"count": 4, "damping": 0.07}
    path = d / "small_wing.yaml"
    path.write_text(yaml.safe_dump(cfg))
    model = modal_model_for(load_wing_config(path), cache_dir=d / "cache")
    return path, model, d / "cache"


def _stamp(t_ns):
    return T["builtin_interfaces/msg/Time"](sec=int(t_ns) // 10**9, nanosec=int(t_ns) % 10**9)


def _header(t_ns, frame=""):
    return T["std_msgs/msg/Header"](stamp=_stamp(t_ns), frame_id=frame)


def segment_message(s, version=2):
    """The servo/segment message of ``s`` as servo_node writes it (version 2) or wrote it before
    trajectories (version 1: the bare field names, 10 values, written out here)."""
    if version == 1:
        c, sv = s.command, s.servo
        label = "t0_sec,t0_nanosec,offset,amplitude,frequency_hz,phase,zeta_c,omega_c,gamma0,gamma_dot0"
        values = [s.t0_ns // 10**9, s.t0_ns % 10**9, c.offset, c.amplitude, c.frequency_hz, c.phase, sv.zeta_c,
                  sv.omega_c, s.gamma0, s.gamma_dot0]
    else:
        label, values = SEGMENT_LABEL, segment_values(s)
    dim = T["std_msgs/msg/MultiArrayDimension"](label=label, size=len(values), stride=len(values))
    return T["std_msgs/msg/Float64MultiArray"](layout=T["std_msgs/msg/MultiArrayLayout"](dim=[dim], data_offset=0),
                                               data=np.array(values, dtype=np.float64))


def write_bag(path, model, *, storage="mcap", ns="", t_end=1.6, perturb=None, topics=None, stale=None,
              joints=("flap",), wings=None, wrench=False, perturb_wrench=None, segment_version=2, scenario=None):
    """The scenario as the nodes would publish it: the servo's initial hold 0.5 s before the
    first command, segments, joint_states at 200 Hz, wing/points and modal_state at 100 Hz.
    ``stale`` [s]: the cloud and modal state that long after the hold command are evaluated from the
    sine segment continued (what the wing node does before the new segment reaches it).
    ``joints``: the joint_states names; the flap angle goes into the last one, 9.0 into the others.
    ``wings``: [(namespace, side)] for several wings of the same commands (default [(ns, 'right')]);
    ``wrench``: wing/hinge_wrench too, stamped like the clouds (HingeLoads × the side's mirror);
    ``segment_version``: the servo/segment encoding (1: a bag recorded before version 2);
    ``scenario``: another scenario (trajectory steps too): its segments as servo_node publishes
    them (``servo_publications``: a trajectory's pieces all at its start, replaced ones included)."""
    sc = SCENARIO if scenario is None else scenario
    tl = sc.timeline(model, t0_ns=T0)
    segs = tl.segments
    hold0 = SimpleSeg(T0 - 500_000_000, FlapCommand.hold(0.0), sc.servo, 0.0, 0.0)
    if scenario is None:
        published = [(s, s.t0_ns) for s in [hold0] + segs]   # the initial hold at rest, then the two commands
    else:
        published = [(hold0, hold0.t0_ns)] + servo_publications(scenario, T0)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    msgs = []
    for s, issued in published:
        seg = ServoSegment(s.t0_ns, s.command, s.servo, s.gamma0, s.gamma_dot0, issued_ns=issued)
        msgs.append(("servo/segment", issued + 1000, segment_message(seg, segment_version)))
    tj = np.arange(T0 - 400_000_000, T0 + int(t_end * 1e9), 5_000_000, dtype=np.int64)
    st = tl.state(np.clip(tj, T0, None))
    for k, t in enumerate(tj):
        other = [9.0] * (len(joints) - 1)
        m = T["sensor_msgs/msg/JointState"](header=_header(t), name=list(joints), position=np.array(other + [st.gamma[k]]),
                                            velocity=np.array(other + [st.gamma_dot[k]]), effort=np.zeros(0))
        msgs.append(("joint_states", int(t) + 500_000, m))
    tp = np.arange(T0, T0 + int(t_end * 1e9), 10_000_000, dtype=np.int64)
    if stale is not None:
        t_stale = T0 + 800_000_000 + int(round(stale * 1e9))
        tp = np.sort(np.append(tp, t_stale))
    sp = tl.state(tp)
    if stale is not None:
        k = int(np.searchsorted(tp, t_stale))
        resp = segs[0].response
        y = resp.evaluate(np.array([(t_stale - T0) * 1e-9]))
        sp.gamma[k], sp.gamma_dot[k], sp.gamma_ddot[k] = y[ROW_GAMMA, 0], y[ROW_GAMMA_DOT, 0], y[ROW_GAMMA_DDOT, 0]
        sp.eta[:, k] = y[resp.eta_rows, 0]
        sp.eta_dot[:, k] = y[resp.eta_dot_rows, 0]
    w = elastic_displacement(model.shapes, sp.eta)
    fields = [T["sensor_msgs/msg/PointField"](name=c, offset=4 * i, datatype=7, count=1) for i, c in enumerate("xyzw")]
    loads = HingeLoads.from_model(model)
    wr = loads.wrench(sp.gamma, sp.gamma_dot, sp.gamma_ddot, sp.eta, sp.eta_dot)
    per_wing = []
    for wing_ns, side in (wings or [(ns, "right")]):
        xyz = deformed_positions(model.nodes, w, sp.gamma, frame="rep103", side=side)
        out = [(wing_ns, topic, t, m) for topic, t, m in msgs]
        frame = f"{side}_wing_hinge" if wings else "wing_hinge"
        for k, t in enumerate(tp):
            buf = np.empty((model.n_nodes, 4), "<f4")
            buf[:, :3] = xyz[k]
            buf[:, 3] = w[k]
            if perturb is not None and k == perturb:
                buf[7, 2] += 1e-3
            m = T["sensor_msgs/msg/PointCloud2"](header=_header(t, frame), height=1, width=model.n_nodes,
                                                 fields=fields, is_bigendian=False, point_step=16,
                                                 row_step=16 * model.n_nodes, data=np.frombuffer(buf.tobytes(), np.uint8),
                                                 is_dense=True)
            out.append((wing_ns, "wing/points", int(t) + 700_000, m))
            names = [f"mode_{r + 1}" for r in range(model.n_modes)]
            mm = T["sensor_msgs/msg/JointState"](header=_header(t, frame), name=names, position=sp.eta[:, k].copy(),
                                                 velocity=sp.eta_dot[:, k].copy(), effort=np.zeros(0))
            out.append((wing_ns, "wing/modal_state", int(t) + 700_000, mm))
            if wrench:
                f = wr[:, k] * wrench_mirror(side)
                if perturb_wrench is not None and k == perturb_wrench:
                    f = f + np.array([0.0, 0.0, 0.0, 0.01, 0.0, 0.0])
                v3 = T["geometry_msgs/msg/Vector3"]
                wm = T["geometry_msgs/msg/WrenchStamped"](header=_header(t, frame), wrench=T["geometry_msgs/msg/Wrench"](
                    force=v3(x=f[0], y=f[1], z=f[2]), torque=v3(x=f[3], y=f[4], z=f[5])))
                out.append((wing_ns, "wing/hinge_wrench", int(t) + 700_000, wm))
        per_wing.append(out)
    msgs = [m for out in per_wing for m in out]
    for wing_ns, _ in (wings or [(ns, "right")]):
        msgs.append((wing_ns, "flap_sine_cmd", T0 - 1000, T["std_msgs/msg/Float64MultiArray"](
            layout=T["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0),
            data=np.array([math.radians(20.0), 2.0, 0.0]))))
        msgs.append((wing_ns, "flap_angle_cmd", T0 + 800_000_000 - 1000, T["std_msgs/msg/Float64"](data=math.radians(4.0))))
    if topics is not None:
        msgs = [m for m in msgs if m[1] in topics]
    with Writer(path, version=9, storage_plugin=plugin) as bw:
        conns = {}
        for wing_ns, topic, t, m in sorted(msgs, key=lambda x: x[2]):
            name = f"{wing_ns}/{topic}"
            if name not in conns:
                conns[name] = bw.add_connection(name, m.__msgtype__, typestore=TS)
            bw.write(conns[name], t, TS.serialize_cdr(m, m.__msgtype__))
    return tl, tp, w


def servo_publications(scenario, t0_ns):
    """[(segment, issued_ns)] servo_node publishes for the scenario's commands played at
    t0_ns + t: each command's segments at its time, a trajectory's pieces all then (a later
    command replaces the rest, but they were published)."""
    e = np.zeros(0)
    tl = Timeline(scenario.servo, e, e, e, t0_ns=t0_ns, gamma0=scenario.initial_angle)
    out = []
    for t, cmd in scenario.commands:
        tn = t0_ns + int(round(t * 1e9))
        segs = cmd.schedule(tl, tn) if isinstance(cmd, Trajectory) else [tl.replace(tn, cmd)]
        out += [(s, tn) for s in segs]
    return out


class SimpleSeg:
    def __init__(self, t0_ns, command, servo, gamma0, gamma_dot0):
        self.t0_ns, self.command, self.servo, self.gamma0, self.gamma_dot0 = t0_ns, command, servo, gamma0, gamma_dot0


def efw(*args):
    return subprocess.run([sys.executable, "-m", "efw_ros.cli", *args], capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("storage,ns,version", [("mcap", "", 2), ("sqlite3", "/robot1", 2), ("sqlite3", "", 1)],
                         ids=["mcap", "sqlite3-namespaced", "version-1-segments"])
def test_analysis_of_a_synthetic_bag(tmp_path, small_wing, storage, ns, version):
    wing, model, cache = small_wing
    bag = tmp_path / "bag"
    tl, tp, w = write_bag(bag, model, storage=storage, ns=ns, segment_version=version)
    out = tmp_path / "out"
    gif = storage == "mcap"
    r = efw("analyze", str(bag), "--out", str(out), "--config", str(wing), "--cache-dir", str(cache),
            *([] if gif else ["--no-gif"]))
    assert r.returncode == 0, r.stderr
    for name in ("demo_flap_angle.png", "demo_node_histories.png", "demo_first_cycle.png", "report.md"):
        assert (out / name).stat().st_size > 1000
    assert (out / "demo_wing.gif").exists() == gif
    if gif:
        from PIL import Image
        with Image.open(out / "demo_wing.gif") as im:
            assert im.n_frames == MAX_GIF_FRAMES
    rep = (out / "report.md").read_text()
    # the key numbers, computed here straight from the core timeline at the same instants
    k, j = np.unravel_index(np.argmax(np.abs(w)), w.shape)
    m = re.search(r"peak elastic displacement: ([-+]\d+\.\d+) mm at .* \(node (\d+)\), t = (\d+\.\d+) s", rep)
    assert m, rep
    assert float(m.group(1)) == pytest.approx(1e3 * w[k, j], abs=1.5e-3)
    assert int(m.group(2)) == j == 34            # the trailing-edge tip of the 6 x 4 mesh
    assert float(m.group(3)) == pytest.approx((tp[k] - T0) * 1e-9, abs=1e-3)
    m = re.search(r"TE tip ([-+]\d+\.\d+) mm, largest", rep)
    assert float(m.group(1)) == pytest.approx(1e3 * w[-1, 34], abs=1.5e-3)
    # re-evaluation: γ exact, points to float32 rounding
    a = analyze(bag, tmp_path / "out2", model, gif=False)
    assert a.reevaluation.gamma < 1e-12 and a.reevaluation.eta_rel < 1e-10
    assert a.reevaluation.points_xyz < 1e-7 and a.reevaluation.points_w < 1e-8
    assert a.reevaluation.resynchronised == 0
    assert a.reevaluation.n_extrapolated == 0 and a.reevaluation.n_unexplained == 0
    assert a.recording.counts[f"{ns}/wing/points"] == tp.size
    assert [s.t0_ns for s in a.segments] == [T0 - 500_000_000, T0, T0 + 800_000_000]
    assert all((s.issued_ns is None) == (version == 1) for s in unique_segments(a.recording))


def test_the_flap_joint_is_found_by_its_configured_name(tmp_path, small_wing):
    """joint_states with two joints: γ is the entry named like servo_node's joint_name (efw analyze
    --joint-name), never the other joint; with the default name ("flap") absent nothing is taken."""
    wing, model, cache = small_wing
    bag = tmp_path / "bag"
    tl, _, _ = write_bag(bag, model, joints=("elbow", "wing_flap"))
    assert read_bag(bag).gamma.size == 0
    rec = read_bag(bag, joint_name="wing_flap")
    assert rec.gamma.size == 400 and np.array_equal(rec.gamma, tl.state(np.clip(rec.joint_t_ns, T0, None)).gamma)
    out = tmp_path / "out"
    r = efw("analyze", str(bag), "--out", str(out), "--config", str(wing), "--cache-dir", str(cache), "--no-gif",
            "--joint-name", "wing_flap")
    assert r.returncode == 0, r.stderr
    m = re.search(r"γ \(joint_states\): (\S+) rad", (out / "report.md").read_text())
    assert m and float(m.group(1)) < 1e-12


def test_reevaluation_finds_a_wrong_point(tmp_path, small_wing):
    """One z value off by 1 mm in one cloud: the re-evaluation reports 1 mm."""
    _, model, _ = small_wing
    bag = tmp_path / "bag"
    write_bag(bag, model, perturb=50)
    r = reevaluate(read_bag(bag), model)
    assert r.points_xyz == pytest.approx(1e-3, rel=1e-3)
    assert r.gamma < 1e-12
    assert r.n_unexplained == 1 and r.n_extrapolated == 0


@pytest.mark.parametrize("after_s", [3e-3, 3e-4])
def test_a_cloud_ahead_of_its_segment_is_recognised(tmp_path, small_wing, after_s):
    """A cloud evaluated from the previous segment continued (3 ms or 0.3 ms after the command) is
    told apart: it differs from the final history but equals the extrapolation. At 0.3 ms its
    x, y, z are still within float32 rounding of the new closed form (the absolute motion is
    continuous to second order), so only w gives it away."""
    _, model, _ = small_wing
    bag = tmp_path / "bag"
    write_bag(bag, model, stale=after_s)
    r = reevaluate(read_bag(bag), model)
    assert r.points_w > 1e-7                         # the stale cloud differs from the final history
    if after_s < 1e-3:
        assert r.points_xyz < POINT_TOL           # ... in w only
    assert r.n_extrapolated == 1 and r.n_extrapolated_eta == 1 and r.n_unexplained == 0
    assert r.points_xyz_settled < 1e-7 and r.points_w_settled < 1e-8 and r.eta_rel_settled < 1e-10


def _one_line_exit_2(r, word):
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("efw analyze: error:") and word in lines[0], lines


def test_bad_inputs_exit_2_with_one_line(tmp_path, small_wing):
    wing, model, cache = small_wing
    common = ["--config", str(wing), "--cache-dir", str(cache)]
    _one_line_exit_2(efw("analyze", str(tmp_path / "nope"), "--out", str(tmp_path / "o"), *common), "bag")
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    (corrupt / "metadata.yaml").write_text("rosbag2_bagfile_information: [this is not a bag\n")
    _one_line_exit_2(efw("analyze", str(corrupt), "--out", str(tmp_path / "o"), *common), "bag")
    good = tmp_path / "good"
    write_bag(good, model)
    trunc = tmp_path / "trunc"
    trunc.mkdir()
    (trunc / "metadata.yaml").write_text((good / "metadata.yaml").read_text())
    (mcap,) = good.glob("*.mcap")
    data = mcap.read_bytes()
    (trunc / mcap.name).write_bytes(data[: len(data) // 2])
    _one_line_exit_2(efw("analyze", str(trunc), "--out", str(tmp_path / "o"), *common), "bag")
    other = tmp_path / "other"
    with Writer(other, version=9, storage_plugin=StoragePlugin.MCAP) as wr:
        c = wr.add_connection("/chatter", "std_msgs/msg/String", typestore=TS)
        wr.write(c, 1, TS.serialize_cdr(T["std_msgs/msg/String"](data="hi"), "std_msgs/msg/String"))
    _one_line_exit_2(efw("analyze", str(other), "--out", str(tmp_path / "o"), *common), "none of the efw_ros topics")
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    _one_line_exit_2(efw("analyze", str(good), "--out", str(blocker / "sub"), *common), "out")
    # the modal model of another wing: the node counts differ
    _one_line_exit_2(efw("analyze", str(good), "--out", str(tmp_path / "o")), "config")
    # same node count, another chord: the positions give it away
    import yaml as _y
    other_wing = tmp_path / "wider.yaml"
    cfg = _y.safe_load(wing.read_text())
    cfg["plate"]["chord"] = 0.35
    other_wing.write_text(_y.safe_dump(cfg))
    _one_line_exit_2(efw("analyze", str(good), "--out", str(tmp_path / "o"), "--config", str(other_wing),
                         "--cache-dir", str(cache)), "chordwise positions")
    # neither servo/segment nor joint_states: nothing to re-evaluate (with joint_states only, the
    # run is taken as joint-state-driven: test_wing_joint_states.py)
    noseg = tmp_path / "noseg"
    write_bag(noseg, model, topics={"wing/points"})
    _one_line_exit_2(efw("analyze", str(noseg), "--out", str(tmp_path / "o"), *common), "servo/segment")


def test_two_wings_in_one_bag_are_analysed_each(tmp_path, small_wing):
    """A bag of efw_pair.launch.py (namespaces /left_wing and /right_wing, the left cloud and
    wrench mirrored): read by namespace, re-evaluated with the side's mirror (clouds to float32
    rounding, the recorded wrench to float64), analysed wing by wing into OUT/<ns>/ with the servo
    sizing numbers, which equal hinge_numbers of the core timeline built here from the scenario."""
    from efw_ros.analysis.bag import bag_namespaces
    from efw_ros.core.errors import InputError
    from efw_ros.core.hinge import hinge_numbers
    wing, model, cache = small_wing
    bag = tmp_path / "bag"
    tl, tp, _ = write_bag(bag, model, wings=[("/left_wing", "left"), ("/right_wing", "right")], wrench=True)
    assert bag_namespaces(bag) == ["/left_wing", "/right_wing"]
    with pytest.raises(InputError, match="several namespaces"):
        read_bag(bag)
    for ns, side in (("/left_wing", "left"), ("/right_wing", "right")):
        rec = read_bag(bag, namespace=ns)
        assert rec.side == side and rec.wrench.shape == (tp.size, 6) and rec.points_frame == f"{side}_wing_hinge"
        r = reevaluate(rec, model)
        assert r.points_xyz < 1e-7 and r.points_w < 1e-8 and r.gamma < 1e-12
        assert r.n_wrench == tp.size and r.hinge_moment < 1e-12 and r.wrench_settled < 1e-11
        assert r.n_unexplained == 0
    out = tmp_path / "out"
    res = efw("analyze", str(bag), "--out", str(out), "--config", str(wing), "--cache-dir", str(cache), "--no-gif")
    assert res.returncode == 0, res.stderr
    assert "== /left_wing (left wing)" in res.stdout and "== /right_wing (right wing)" in res.stdout
    # the reference: the scenario's own timeline every 1 ms from the first command to the last stamp
    t_ns = np.arange(T0, int(tp[-1]) + 1, 1_000_000, dtype=np.int64)
    st = tl.state(t_ns)
    loads = HingeLoads.from_model(model)
    ref = hinge_numbers((t_ns - T0) * 1e-9, st.gamma_dot, loads.moment(st.gamma_ddot, st.eta, st.eta_dot),
                        loads.rigid_moment(st.gamma_ddot))
    for ns in ("left_wing", "right_wing"):
        rep = (out / ns / "report.md").read_text()
        assert (out / ns / "hinge_moment.png").stat().st_size > 1000
        m = re.search(r"peak \\\|M_h\\\| \[N·m\] \| (\S+) \| (\S+) \|", rep)
        assert m, rep
        assert float(m.group(1)) == pytest.approx(ref.peak_moment, rel=1e-3)
        assert float(m.group(2)) == pytest.approx(ref.rigid_peak_moment, rel=1e-3)
        m = re.search(r"RMS M_h \[N·m\] \| (\S+) \| (\S+) \|", rep)
        assert float(m.group(1)) == pytest.approx(ref.rms_moment, rel=1e-3)
        m = re.search(r"wing/hinge_wrench \((\d+) messages\): M_x (\S+) N·m", rep)
        assert int(m.group(1)) == tp.size and float(m.group(2)) < 1e-12
    assert ref.peak_moment > ref.rigid_peak_moment > 0
    one = tmp_path / "one"
    res = efw("analyze", str(bag), "--out", str(one), "--namespace", "right_wing", "--config", str(wing),
              "--cache-dir", str(cache), "--no-gif")
    assert res.returncode == 0, res.stderr
    assert (one / "report.md").is_file() and "the right wing" in (one / "report.md").read_text()
    assert "servo sizing: peak |M_h|" in res.stdout


def test_a_wrong_or_early_recorded_wrench_is_found(tmp_path, small_wing):
    """M_x off by 0.01 N·m in one message: reported and unexplained; a wrench computed before its
    segment arrived (the previous segment continued, like its cloud) is recognised."""
    _, model, _ = small_wing
    bag = tmp_path / "bag"
    write_bag(bag, model, wrench=True, perturb_wrench=40)
    r = reevaluate(read_bag(bag), model)
    assert r.hinge_moment == pytest.approx(0.01, rel=1e-6) and r.n_unexplained == 1
    stale = tmp_path / "stale"
    write_bag(stale, model, wrench=True, stale=3e-3)
    r = reevaluate(read_bag(stale), model)
    assert r.hinge_moment > 1e-6                       # it differs from the final history
    assert r.n_extrapolated_wrench == 1 and r.n_unexplained == 0 and r.hinge_moment_settled < 1e-12


TRAJ_SCENARIO = Scenario(Servo(0.5, 6.0), 0.0, (
    (0.0, FlapCommand.sine(math.radians(15.0), 2.0)),
    (0.3, Trajectory((0.1, 0.3, 0.5, 0.9), tuple(np.radians([20.0, -10.0, 5.0, 0.0])),
                     tuple(np.radians([0.0, -60.0, 20.0, 0.0])), (0.0, 0.0, 0.0, 0.0))),
    (0.7, FlapCommand.hold(math.radians(3.0)))))


def test_a_bag_with_trajectory_segments_is_analysed(tmp_path, small_wing):
    """Version-2 segments of a quintic trajectory whose rest (two pieces and the hold) a hold
    replaced: the replay orders them by issue time and truncates at the hold exactly, so the
    recorded clouds and modal states re-evaluate to rounding and the report lists the segments
    in force only."""
    wing, model, cache = small_wing
    bag = tmp_path / "bag"
    tl, tp, w = write_bag(bag, model, scenario=TRAJ_SCENARIO)
    rec = read_bag(bag)
    assert len(rec.segments) == 1 + 1 + 5 + 1           # initial hold, sine, 5 pieces, hold
    a = analyze(bag, tmp_path / "out", model, gif=False)
    assert a.reevaluation.gamma < 1e-12 and a.reevaluation.eta_rel < 1e-10
    assert a.reevaluation.points_xyz < 1e-7 and a.reevaluation.points_w < 1e-8
    assert a.reevaluation.resynchronised == 0
    assert a.reevaluation.n_extrapolated == 0 and a.reevaluation.n_unexplained == 0
    t0s = [T0 - 500_000_000, T0, T0 + 300_000_000, T0 + 400_000_000, T0 + 600_000_000, T0 + 700_000_000]
    assert [s.t0_ns for s in a.segments] == t0s
    assert [s.command.degree for s in a.segments] == [0, 0, 5, 5, 5, 0]
    rep = (tmp_path / "out" / "report.md").read_text()
    assert rep.count("polynomial of degree 5") == 3
