"""``efw demo``: the paper's scenario end to end through the real nodes.

servo_node, wing_node, the recorder (``efw record``) and command_player run as separate processes
on this machine only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, a random ROS_DOMAIN_ID unless one
is set, logs in a temporary ROS_LOG_DIR unless one is set). The player plays the scenario, the
recorder writes the bag, and ``efw analyze`` turns it into figures, a GIF and report.md in the
output directory. Every process is stopped on success, failure and Ctrl-C.
"""
from __future__ import annotations

import os
import random
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List

import yaml
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64MultiArray

from ..analysis.report import analyze, sizing_line
from ..core.errors import InputError
from ..core.model_sources import default_cache_dir, modal_model_for, wing_modal_model
from ..core.resources import installed_config, writable_dir
from ..core.scenario import load_scenario
from ..core.wing_config import load_wing_config
from ..interfaces import topics
from ..interfaces.topics import EFW_TOPICS
from ..interfaces.wire import decode_segment
from ..ros.graph import GraphWatch
from ..ros.qos import segment_subscription_qos
from ..ros.recorder import NODE_NAME as RECORDER_NODE
from ..ros.servo_node import NODE_NAME as SERVO_NODE
from .child import ChildProcess

HELP = "the paper's scenario through servo_node, wing_node, recorder and command_player, analysed into out/demo/"


def add_arguments(p) -> None:
    p.add_argument("--out", "-o", default="out/demo", help="output directory (default out/demo)")
    p.add_argument("--scenario", default=None, help="scenario YAML (default: the installed scenario_paper.yaml)")
    p.add_argument("--config", default=None, help="wing YAML (default: the installed rrs_wing.yaml)")
    p.add_argument("--duration", type=float, default=None,
                   help="seconds recorded after the first command (default: the scenario's t_end, else 10)")
    p.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="bag storage (default mcap)")
    p.add_argument("--no-gif", action="store_true", help="skip the animated GIF")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds allowed for the nodes to come up")


def demo_environment() -> Dict[str, str]:
    """os.environ with discovery on loopback, a ROS_DOMAIN_ID (random in 1-101 unless set) and a
    ROS_LOG_DIR (a new temporary directory unless set)."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_STATIC_PEERS", None)
    if not env.get("ROS_DOMAIN_ID"):
        env["ROS_DOMAIN_ID"] = str(random.randint(1, 101))
    if not env.get("ROS_LOG_DIR"):
        env["ROS_LOG_DIR"] = tempfile.mkdtemp(prefix="efw_demo_log_")
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")
    return env


def _wait_for(pred, timeout: float, procs: List[ChildProcess], what: str) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return
        for p in procs:
            if not p.alive():
                raise RuntimeError(f"{p.name} exited with status {p.proc.returncode} while waiting for {what}:\n{p.tail()}")
        time.sleep(0.05)
    raise RuntimeError(f"timed out after {timeout:.0f} s waiting for {what}")


def _params_file(path: Path, scenario, wing_config: Path, scenario_path: Path, cache_dir: str,
                 damping: List[float]) -> Path:
    data = {
        "servo_node": {"ros__parameters": {"zeta_c": float(scenario.servo.zeta_c),
                                           "omega_c": float(scenario.servo.omega_c),
                                           "initial_angle": float(scenario.initial_angle)}},
        "wing_node": {"ros__parameters": {"wing_config": str(wing_config), "cache_dir": cache_dir,
                                          "modal_damping": [float(z) for z in damping]}},
        "command_player": {"ros__parameters": {"scenario": str(scenario_path), "min_subscribers": 2,
                                               "wait_for_subscribers": 30.0}},
    }
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def run(args) -> int:
    t_start = time.monotonic()

    def say(msg: str) -> None:
        print(f"[{time.monotonic() - t_start:6.1f} s] {msg}", flush=True)

    scenario_path = Path(args.scenario) if args.scenario else installed_config("scenario_paper.yaml")
    scenario = load_scenario(scenario_path)
    wing_path = Path(args.config) if args.config else installed_config("rrs_wing.yaml")
    cfg = load_wing_config(wing_path)
    duration = args.duration if args.duration is not None else float(scenario.t_end or 10.0)
    if not duration > 0:
        raise InputError("duration", f"must be > 0 s, got {duration}")
    out = writable_dir(args.out)
    bag = out / "bag"
    if bag.exists():
        if not (bag / "metadata.yaml").is_file() and any(bag.iterdir()):
            raise InputError("out", f"{bag} exists and is not a bag from an earlier demo; move it away")
        shutil.rmtree(bag)
    cache_dir = str(default_cache_dir())
    say(f"modal model of {wing_path.name} (cached in {cache_dir})")
    modal_model_for(cfg, cache_dir)   # warm the cache the wing node reads

    env = demo_environment()
    work = Path(tempfile.mkdtemp(prefix="efw_demo_"))
    damping = [scenario.modal_damping] if scenario.modal_damping is not None else list(cfg.modes.damping)
    params = _params_file(work / "params.yaml", scenario, wing_path, scenario_path, cache_dir, damping)
    py = sys.executable
    ros = ["--ros-args", "--params-file", str(params)]
    say(f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, discovery on localhost, node logs in {work}")
    procs: List[ChildProcess] = []

    def start(name, cmd):
        p = ChildProcess(name, cmd, work / f"{name}.log", env)
        procs.append(p)
        return p

    def on_term(signum, frame):
        raise KeyboardInterrupt

    previous_term = signal.signal(signal.SIGTERM, on_term)
    status = 1
    watch = None
    try:
        # readiness from ROS itself: the graph (who subscribes to what) and the messages that
        # reach a watching node of this process, never the children's log text
        os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID", "ROS_LOG_DIR")})
        os.environ.pop("ROS_STATIC_PEERS", None)
        watch = GraphWatch("efw_demo_watch")
        watch.watch(topics.SEGMENT, Float64MultiArray, segment_subscription_qos(), keep=True)
        watch.watch(topics.JOINT_STATES, JointState)
        watch.watch(topics.POINTS, PointCloud2)
        rec = start("recorder", [py, "-m", "efw_ros.cli", "record", "--out", str(bag), "--storage", args.storage])
        _wait_for(lambda: all(RECORDER_NODE in watch.subscribers(t) for t in EFW_TOPICS), args.timeout, [rec],
                  "the recorder's subscriptions")
        say("recorder up")
        servo = start("servo_node", [py, "-m", "efw_ros.ros.servo_node"] + ros)
        wing = start("wing_node", [py, "-m", "efw_ros.ros.wing_node"] + ros)
        _wait_for(lambda: (watch.count(topics.JOINT_STATES) > 0 and watch.count(topics.SEGMENT) > 0
                           and all(SERVO_NODE in watch.subscribers(t) for t in topics.COMMAND_TOPICS)),
                  args.timeout, [rec, servo, wing], "servo_node (its command subscriptions, joint_states)")
        say("servo_node up")
        _wait_for(lambda: watch.count(topics.POINTS) > 0, args.timeout, [rec, servo, wing],
                  "wing_node (wing/points)")
        say("wing_node up")
        # the bag holds the servo's initial segment and the wing's clouds from before the first
        # command: the recorder subscribes to each topic the nodes publish (and they reach this
        # process, so they are delivered)
        for topic in (topics.SEGMENT, topics.JOINT_STATES, topics.POINTS):
            _wait_for(lambda t=topic: RECORDER_NODE in watch.subscribers(t) and bool(watch.publishers(t)),
                      args.timeout, [rec, servo, wing], f"the recorder to subscribe to {topic}")
        watch.unwatch(topics.JOINT_STATES)
        watch.unwatch(topics.POINTS)
        say("recorder subscribed to servo and wing")
        player = start("command_player", [py, "-m", "efw_ros.ros.command_player"] + ros)
        # the first command has started when the servo publishes a segment after its initial one
        _wait_for(lambda: len({decode_segment(m).t0_ns for m in watch.messages(topics.SEGMENT)}) > 1, args.timeout,
                  [rec, servo, wing, player], "the servo's first commanded segment")
        t0 = time.monotonic()
        say(f"scenario {scenario_path.name} started: recording {duration:g} s")
        next_tick = 1.0
        tty = sys.stdout.isatty()
        while True:
            el = time.monotonic() - t0
            if el >= duration:
                break
            for p in (rec, servo, wing):
                if not p.alive():
                    raise RuntimeError(f"{p.name} exited with status {p.proc.returncode}:\n{p.tail()}")
            if player.proc.poll() not in (None, 0):
                raise RuntimeError(f"command_player failed with status {player.proc.returncode}:\n{player.tail()}")
            if el >= next_tick:
                if tty:
                    print(f"\r  t = {el:4.1f} / {duration:g} s", end="", flush=True)
                    next_tick += 0.5
                else:
                    print(f"  t = {el:4.1f} / {duration:g} s", flush=True)
                    next_tick += 2.0
            time.sleep(0.05)
        if tty:
            print(f"\r  t = {duration:4.1f} / {duration:g} s", flush=True)
        if player.alive():
            player.proc.wait(timeout=10)
        if player.proc.returncode != 0:
            raise RuntimeError(f"command_player exited with status {player.proc.returncode}:\n{player.tail()}")
        code = rec.stop(timeout=20)
        if code != 0:
            raise RuntimeError(f"the recorder exited with status {code}:\n{rec.tail()}")
        say("bag closed:\n" + "\n".join(line for line in rec.output().splitlines() if "messages" in line))
        for p in (servo, wing):
            p.stop()
        say("nodes stopped; analysing the bag")
        n_modes = cfg.modes.count
        model = wing_modal_model(str(wing_path), "", n_modes, damping, cache_dir)
        result = analyze(bag, out, model, gif=not args.no_gif, model_label=wing_path.name)
        k, r = result.key, result.reevaluation
        say("done")
        print(f"\nresults in {out}/:")
        for f in result.files + [bag]:
            print(f"  {f}")
        if k is not None:
            print(f"peak elastic displacement {1e3 * k.peak_w:+.2f} mm at node {k.peak_node}, t = {k.peak_t:.2f} s; "
                  f"residual TE tip deflection {1e3 * k.residual_tip_w:+.4f} mm at t = {k.end_t:.2f} s")
        if result.hinge is not None:
            print(sizing_line(result.hinge))
        wrench = f", hinge M_x {r.hinge_moment_settled:.1e} N·m" if r.n_wrench else ""
        print(f"recorded vs closed form: gamma {r.gamma:.1e} rad, points {r.points_xyz_settled:.1e} m{wrench}, "
              f"{r.n_unexplained} message(s) unexplained")
        print(f"report: {out / 'report.md'}")
        status = 0
    except KeyboardInterrupt:
        print("\ninterrupted: stopping the processes", file=sys.stderr)
        status = 130
    except RuntimeError as exc:
        print(f"efw demo: error: {exc}", file=sys.stderr)
        status = 1
    finally:
        if watch is not None:
            watch.close()
        for p in reversed(procs):
            try:
                p.stop(timeout=5)
            except Exception:
                pass
            p.close()
        signal.signal(signal.SIGTERM, previous_term)
        if status == 0:
            shutil.rmtree(work, ignore_errors=True)
        else:
            print(f"node logs kept in {work}", file=sys.stderr)
    return status
