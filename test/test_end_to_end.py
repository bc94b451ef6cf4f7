"""The scenario end to end: servo_node, wing_node, the recorder and command_player as separate
processes, a shortened scenario (2 s), then everything checked from the bag alone."""
import math
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from sensor_msgs.msg import JointState, PointCloud2

sys.path.insert(0, str(Path(__file__).resolve().parent))
from nodetools import NodeProcess, RosHarness  # noqa: E402

from efw_ros.analysis.bag import read_bag  # noqa: E402
from efw_ros.analysis.key_numbers import scenario_start_ns  # noqa: E402
from efw_ros.analysis.reevaluation import extrapolated_state, reevaluate, replay_timeline, unique_segments  # noqa: E402
from efw_ros.core.kinematics import deformed_positions, elastic_displacement  # noqa: E402
from efw_ros.core.model_sources import modal_model_for  # noqa: E402
from efw_ros.core.scenario import load_scenario  # noqa: E402
from efw_ros.core.timeline import Timeline  # noqa: E402
from efw_ros.core.wing_config import load_wing_config  # noqa: E402
from efw_ros.interfaces import topics  # noqa: E402
from efw_ros.interfaces.topics import EFW_TOPICS  # noqa: E402
from efw_ros.ros.graph import GraphWatch  # noqa: E402
from efw_ros.ros.recorder import NODE_NAME as RECORDER_NODE  # noqa: E402

SHORT = """servo: {zeta_c: 0.5, omega_c: 6.0}
initial_angle_deg: 0.0
t_end: 2.0
commands:
  - {t: 0.0, sine: {amplitude_deg: 20.0, frequency_hz: 2.0}}
  - {t: 1.1, hold: {angle_deg: 3.0}}
"""


def _wait(what, pred, procs, timeout=60):
    """Wait for ``pred`` (the graph or the messages a GraphWatch sees), failing early with the
    output of a process that exited."""
    ok = RosHarness.wait_for(lambda: pred() or not all(p.alive() for p in procs), timeout, 0.05)
    dead = [p for p in procs if not p.alive()]
    assert not dead, f"{dead[0].module} exited while waiting for {what}:\n{dead[0].output()}"
    assert ok and pred(), f"timed out waiting for {what}"


@pytest.fixture(scope="module")
def run(tmp_path_factory, config_dir):
    """One recorded run of the short scenario (module-scoped: ~10 s of processes). The nodes are
    known to be up from the ROS graph and their first messages (GraphWatch), not their logs."""
    d = tmp_path_factory.mktemp("e2e")
    scenario_path = d / "short.yaml"
    scenario_path.write_text(SHORT)
    wing = config_dir / "rrs_wing.yaml"
    cache = d / "cache"
    model = modal_model_for(load_wing_config(wing), cache_dir=cache)
    bag = d / "bag"
    watch = GraphWatch("efw_e2e_watch")
    watch.watch(topics.JOINT_STATES, JointState)
    watch.watch(topics.POINTS, PointCloud2)
    rec = NodeProcess("efw_ros.cli", args=["record", "--out", str(bag)])
    procs = [rec]
    try:
        _wait("the recorder's subscriptions", lambda: all(RECORDER_NODE in watch.subscribers(t) for t in EFW_TOPICS),
              procs)
        servo = NodeProcess("efw_ros.ros.servo_node", {"zeta_c": 0.5, "omega_c": 6.0, "initial_angle": 0.0})
        wingp = NodeProcess("efw_ros.ros.wing_node", {"wing_config": str(wing), "cache_dir": str(cache)})
        procs += [servo, wingp]
        _wait("servo_node", lambda: watch.count(topics.JOINT_STATES) > 0
              and all("servo_node" in watch.subscribers(t) for t in topics.COMMAND_TOPICS), procs)
        _wait("wing_node", lambda: watch.count(topics.POINTS) > 0, procs)
        for topic in (topics.SEGMENT, topics.JOINT_STATES, topics.POINTS):   # subscribed before the first command
            _wait(f"the recorder on {topic}", lambda t=topic: RECORDER_NODE in watch.subscribers(t)
                  and bool(watch.publishers(t)), procs)
        watch.unwatch(topics.JOINT_STATES)
        watch.unwatch(topics.POINTS)
        player = NodeProcess("efw_ros.ros.command_player", {"scenario": str(scenario_path), "min_subscribers": 2,
                                                        "wait_for_subscribers": 30.0})
        procs.append(player)
        assert player.wait(60) == 0, player.output()
        RosHarness.wait_for(lambda: False, 1.2)          # the run continues to t_end = 2 s
        assert rec.stop(signal.SIGINT, timeout=30) == 0, rec.output()
        rec_log = rec.output()
        for p in (servo, wingp):
            p.stop(signal.SIGINT)
    finally:
        watch.close()
        for p in procs:
            p.close()
    return dict(dir=d, bag=bag, model=model, cache=cache, scenario=load_scenario(scenario_path),
                recording=read_bag(bag), rec_log=rec_log)


def core_timeline(run):
    """The core's closed form for the scenario's commands, started at the servo's start from
    rest and switched at the times the servo took the commands (the recorded segment starts)."""
    rec, sc, model = run["recording"], run["scenario"], run["model"]
    t0s = sorted({s.t0_ns for _, s in rec.segments})
    assert len(t0s) == 1 + len(sc.commands)
    tl = Timeline.from_model(model, sc.servo, t0_ns=t0s[0], gamma0=sc.initial_angle)
    for t0, (_, cmd) in zip(t0s[1:], sc.commands):
        tl.command(t0, cmd)
    return tl, t0s


def test_message_counts_match_the_publish_rates(run):
    rec = run["recording"]
    assert rec.counts["/flap_sine_cmd"] == 1 and rec.counts["/flap_angle_cmd"] == 1
    assert rec.counts["/servo/segment"] == 3
    for topic, t_ns, rate in (("/joint_states", rec.joint_t_ns, 200.0), ("/wing/points", rec.points_t_ns, 100.0),
                              ("/wing/modal_state", rec.modal_t_ns, 100.0)):
        assert rec.counts[topic] == t_ns.size
        assert np.all(np.diff(t_ns) > 0)
        expected = rate * (t_ns[-1] - t_ns[0]) * 1e-9 + 1
        assert 0.8 * expected <= t_ns.size <= 1.02 * expected, (topic, t_ns.size, expected)
        assert f"{topic}" in run["rec_log"] and f"{t_ns.size} messages" in run["rec_log"]
    assert rec.n_nodes == 416 and rec.points_frame == "wing_hinge"
    # the run covers the scenario: clouds from before the first command to past t_end
    start = scenario_start_ns(unique_segments(rec))
    assert rec.points_t_ns[0] < start and (rec.points_t_ns[-1] - start) * 1e-9 > 2.0


def test_recorded_gamma_and_points_equal_the_closed_form(run):
    rec, model = run["recording"], run["model"]
    tl, t0s = core_timeline(run)
    st = tl.state(rec.joint_t_ns)
    assert np.max(np.abs(st.gamma - rec.gamma)) < 1e-9
    assert np.max(np.abs(st.gamma_dot - rec.gamma_dot)) < 1e-8
    sp = tl.state(rec.points_t_ns)
    w = elastic_displacement(model.shapes, sp.eta)
    xyz = deformed_positions(model.nodes, w, sp.gamma, frame="rep103")
    # a tick shortly after a command, before the segment reached the wing node, extrapolates the
    # previous segment: every cloud equals the final history's closed form or that extrapolation
    dx = np.abs(xyz - rec.points[:, :, :3]).max(axis=(1, 2))
    dw = np.abs(w - rec.points[:, :, 3]).max(axis=1)
    se = extrapolated_state(replay_timeline(unique_segments(rec), model).timeline, rec.points_t_ns)
    we = elastic_displacement(model.shapes, np.nan_to_num(se.eta))
    xe = deformed_positions(model.nodes, we, np.nan_to_num(se.gamma), frame="rep103")
    dxe = np.abs(xe - rec.points[:, :, :3]).max(axis=(1, 2))
    dwe = np.abs(we - rec.points[:, :, 3]).max(axis=1)
    # float32 fields: a few ulp. Both x, y, z and w are checked: within a ms of a command the stale
    # cloud's x, y, z are within ~1e-8 m of the new closed form, its w is not
    exact = (dx < 2e-7) & (dw < 5e-8)
    assert np.all(exact | ((dxe < 2e-7) & (dwe < 5e-8)))
    assert np.sum(~exact) <= 0.05 * exact.size                           # a few ticks per command at most
    assert np.max(np.abs(w)) > 5e-3                                      # the wing did bend
    r = reevaluate(rec, model)
    assert r.n_unexplained == 0 and r.n_extrapolated == np.sum(~exact) and r.points_xyz_settled < 2e-7
    assert r.points_w_settled < 5e-8
    assert r.eta_rel_settled < 1e-9

def test_recorded_gamma_matches_numerical_integration_of_the_servo(run):
    """Independent of the closed form: Eq. 17 integrated with DOP853 through the recorded
    command switches."""
    rec, sc = run["recording"], run["scenario"]
    t0s = sorted({s.t0_ns for _, s in rec.segments})
    z, w = sc.servo.zeta_c, sc.servo.omega_c
    cmds = [c for _, c in sc.commands]
    y = [sc.initial_angle, 0.0]
    t_rel = lambda t_ns: (t_ns - t0s[1]) * 1e-9  # noqa: E731
    bounds = [t_rel(t) for t in t0s[1:]] + [t_rel(int(rec.joint_t_ns[-1])) + 1e-3]
    sel_all = rec.joint_t_ns >= t0s[1]
    got = rec.gamma[sel_all]
    tt = t_rel(rec.joint_t_ns[sel_all])
    ref = np.empty_like(got)
    for i, cmd in enumerate(cmds):
        a, b = bounds[i], bounds[i + 1]
        sol = solve_ivp(lambda t, s, c=cmd, a=a: [s[1], w * w * (c.angle(t - a) - s[0]) - 2 * z * w * s[1]],
                        (a, b), y, method="DOP853", rtol=1e-11, atol=1e-13, dense_output=True)
        sel = (tt >= a) & (tt < b)
        ref[sel] = sol.sol(tt[sel])[0]
        y = sol.y[:, -1]
    assert np.max(np.abs(ref - got)) < 1e-7
    assert np.max(np.abs(got)) > math.radians(8.0)     # 20° at 2 Hz through a 0.95 Hz servo: ~9.5°


def test_analysis_outputs_and_report_numbers(run):
    out = run["dir"] / "analysis"
    r = subprocess.run([sys.executable, "-m", "efw_ros.cli", "analyze", str(run["bag"]), "--out", str(out),
                        "--cache-dir", str(run["cache"])], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    for name in ("demo_flap_angle.png", "demo_node_histories.png", "demo_first_cycle.png", "demo_wing.gif"):
        assert (out / name).stat().st_size > 10_000, name
    rep = (out / "report.md").read_text()
    rec, model = run["recording"], run["model"]
    tl, t0s = core_timeline(run)
    w = elastic_displacement(model.shapes, tl.state(rec.points_t_ns).eta)
    k, j = np.unravel_index(np.argmax(np.abs(w)), w.shape)
    m = re.search(r"peak elastic displacement: ([-+]\d+\.\d+) mm at .* \(node (\d+)\), t = (-?\d+\.\d+) s", rep)
    assert m, rep
    assert float(m.group(1)) == pytest.approx(1e3 * w[k, j], abs=1.5e-3)
    assert int(m.group(2)) == j
    assert float(m.group(3)) == pytest.approx((rec.points_t_ns[k] - t0s[1]) * 1e-9, abs=1.5e-3)
    m = re.search(r"residual deflection at the end \(t = (\d+\.\d+) s\): TE tip ([-+]\d+\.\d+) mm", rep)
    assert float(m.group(2)) == pytest.approx(1e3 * w[-1, 415], abs=1.5e-3)
    m = re.search(r"Without them: x, y, z (\S+) m", rep)
    assert m and float(m.group(1)) < 1e-6, rep
    assert "messages equal to neither: 0" in rep


def test_efw_demo_runs_the_nodes_and_cleans_up(tmp_path):
    """`efw demo` (what `make demo` runs) on the short scenario, without the GIF: exit 0, the
    results where it says, and none of its processes left (~15 s)."""
    scenario = tmp_path / "short.yaml"
    scenario.write_text(SHORT)
    out = tmp_path / "demo"
    r = subprocess.run([sys.executable, "-m", "efw_ros.cli", "demo", "--out", str(out), "--scenario", str(scenario),
                        "--no-gif"], capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stdout + r.stderr
    work = re.search(r"node logs in (\S+)", r.stdout).group(1)
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
    assert work not in ps and str(out / "bag") not in ps
    for name in ("demo_flap_angle.png", "demo_node_histories.png", "demo_first_cycle.png", "report.md"):
        assert (out / name).is_file()
    assert f"results in {out}/" in r.stdout and "recorder subscribed to servo and wing" in r.stdout
    rec = read_bag(out / "bag")
    assert rec.counts["/flap_sine_cmd"] == 1 and rec.counts["/flap_angle_cmd"] == 1
    assert "messages equal to neither: 0" in (out / "report.md").read_text()
