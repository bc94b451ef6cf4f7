"""Clean shutdown under any signal pattern: SIGINT or SIGTERM, once or twice 0-100 ms apart, during
start-up or while spinning (a second signal then lands in the shut-down), for servo_node, wing_node
(3 times each), command_player and ``efw record``: the documented exit status (0; 130 for
command_player), no traceback, and the recorder's bag readable with rosbags.

"start-up" is a moment after the executable's first SIGTERM handler is installed (seen in
/proc/<pid>/status SigCgt; efw_ros.stopping.install_early, when efw_ros is imported): run k waits
a further START_SPREAD_S * frac(0.618 k), so the runs spread over the imports, rclpy.init and the
node's construction (and, for the latest, its first spin); at least one of them must come before
rclpy is even loaded (/proc/<pid>/maps). "spinning" is after the node's first
/diagnostics message (its 1 Hz timer has run), the player's first command, the
recorder's "recording into". Processes run several at a time, each in its own namespace."""
import itertools
import signal
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

sys.path.insert(0, str(Path(__file__).resolve().parent))
from nodetools import NodeProcess  # noqa: E402

from efw_ros.core.model_sources import wing_modal_model  # noqa: E402
from efw_ros.ros.graph import GraphWatch  # noqa: E402
from efw_ros.stopping import executable_status  # noqa: E402

SIGNALS = (signal.SIGINT, signal.SIGTERM)
PATTERNS = (None, 0, 1, 5, 20, 50, 100)     # None: once; else twice, this many ms apart
PHASES = ("start-up", "spinning")
PARALLEL = 6
START_SPREAD_S = 1.5
LONG_SCENARIO = ("servo: {zeta_c: 0.5, omega_c: 6.0}\ncommands:\n  - {t: 0.0, hold: {angle_deg: 1.0}}\n"
                 "  - {t: 600.0, hold: {angle_deg: 2.0}}\n")


def term_handler_installed(pid: int) -> bool:
    """SIGTERM is caught (Python leaves it at the default: only our handler catches it)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("SigCgt:"):
                    return bool(int(line.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
    except FileNotFoundError:
        pass
    return False


def rcl_loaded(pid: int) -> bool:
    """rclpy's C library is mapped: the process is past ``import rclpy``."""
    try:
        with open(f"/proc/{pid}/maps") as f:
            return "librcl.so" in f.read()
    except (FileNotFoundError, ProcessLookupError):
        return True


def wait(pred, p, timeout=60.0, period=0.0005):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        if not p.alive():
            return False
        time.sleep(period)
    return False


class Case:
    def __init__(self, kind, sig, gap_ms, phase, k, tmp, cache_dir, watch):
        self.kind, self.sig, self.gap_ms, self.phase, self.k = kind, sig, gap_ms, phase, k
        self.ns = f"sig_{kind}_{k}"
        self.tmp, self.cache_dir, self.watch = tmp, cache_dir, watch
        self.bag = tmp / f"bag_{k}"
        self.in_imports = False   # the signal came before rclpy was even imported
        self.offset_s = START_SPREAD_S * ((0.618034 * k) % 1.0) if phase == "start-up" else 0.0

    def __str__(self):
        pattern = "once" if self.gap_ms is None else f"twice {self.gap_ms} ms apart"
        at = f" +{self.offset_s:.3f} s" if self.phase == "start-up" else ""
        return f"{self.kind} {signal.Signals(self.sig).name} {pattern} during {self.phase}{at} (#{self.k})"

    def start(self) -> NodeProcess:
        ns = ["-r", f"__ns:=/{self.ns}"]
        if self.kind == "servo_node":
            return NodeProcess("efw_ros.ros.servo_node", extra_args=ns)
        if self.kind == "wing_node":
            return NodeProcess("efw_ros.ros.wing_node", {"cache_dir": self.cache_dir}, extra_args=ns)
        if self.kind == "command_player":
            scenario = self.tmp / "long.yaml"
            return NodeProcess("efw_ros.ros.command_player", {"scenario": str(scenario), "wait_for_subscribers": 0.0},
                               extra_args=ns)
        return NodeProcess("efw_ros.cli", args=["record", "--out", str(self.bag), "-n", self.ns])

    def running(self, p) -> bool:
        if self.kind in ("servo_node", "wing_node"):
            return any(f"/{self.ns}/" in s.name for m in self.watch.messages("/diagnostics") for s in m.status)
        if self.kind == "command_player":
            return "t = 0.000 s" in p.output()
        return "recording into" in p.output()

    def run(self):
        """(failure text or None)."""
        with self.start() as p:
            ready = (lambda: term_handler_installed(p.pid)) if self.phase == "start-up" else (lambda: self.running(p))
            if not wait(ready, p, period=0.0005 if self.phase == "start-up" else 0.02):
                return f"{self}: never reached {self.phase}:\n{p.output()}"
            time.sleep(self.offset_s)
            self.in_imports = self.phase == "start-up" and not rcl_loaded(p.pid)
            p.proc.send_signal(self.sig)
            if self.gap_ms is not None:
                time.sleep(self.gap_ms * 1e-3)
                if p.alive():
                    p.proc.send_signal(self.sig)
            try:
                rc = p.wait(30)
            except Exception:
                return f"{self}: still running 30 s after the signal:\n{p.output()}"
            out = p.output()
        expected = 130 if self.kind == "command_player" else 0
        if rc != expected or "Traceback" in out:
            return f"{self}: exit {rc} (expected {expected}):\n{out}"
        if self.kind == "record" and (self.bag.exists() or "recording into" in out):
            # (a signal during the imports ends efw record before it has created the bag)
            try:
                with AnyReader([self.bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
                    sum(1 for _ in r.messages())
            except Exception as exc:
                return f"{self}: the bag does not read back: {exc!r}\n{out}"
        return None


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    d = str(tmp_path_factory.mktemp("modes_cache"))
    wing_modal_model(cache_dir=d)   # solved once: each wing_node then loads it
    return d


@pytest.mark.parametrize("kind, repeats", [("servo_node", 3), ("wing_node", 3), ("command_player", 1),
                                           ("record", 1)])
def test_every_signal_pattern_exits_cleanly(kind, repeats, tmp_path, cache_dir):
    (tmp_path / "long.yaml").write_text(LONG_SCENARIO)
    with GraphWatch("signal_test_watch") as watch:
        watch.watch("/diagnostics", DiagnosticArray, keep=True)
        cases = [Case(kind, s, g, ph, k, tmp_path, cache_dir, watch)
                 for k, (s, g, ph, _) in enumerate(itertools.product(SIGNALS, PATTERNS, PHASES, range(repeats)))]
        t0 = time.monotonic()
        with ThreadPoolExecutor(PARALLEL) as pool:
            failures = [f for f in pool.map(Case.run, cases) if f]
        early = sum(c.in_imports for c in cases)
        print(f"{kind}: {len(cases)} signal patterns in {time.monotonic() - t0:.0f} s, {len(failures)} unclean; "
              f"{early} of {len(cases) // 2} start-up signals came during the imports (before rclpy)")
    assert not failures, f"{len(failures)} of {len(cases)} unclean:\n" + "\n\n".join(failures[:3])
    assert early >= 1   # the start-up runs reach back into the imports


@pytest.mark.parametrize("argv, status", [
    (["python", "-m", "efw_ros.ros.servo_node", "--ros-args", "-p", "zeta_c:=0.5"], 0),
    (["python", "/opt/ros/lib/efw_ros/wing_node", "--ros-args"], 0),
    (["python", "-u", "-m", "efw_ros.ros.command_player"], 130),
    (["python", "/venv/bin/efw", "record", "--out", "bag"], 0),
    (["python", "-m", "efw_ros.cli", "record", "-o", "bag"], 0),
    (["python", "/venv/bin/efw", "demo"], None),        # the demo and the other commands keep Ctrl-C -> 130
    (["python", "-m", "pytest", "test"], None),
    (["python", "-c", "import efw_ros"], None),
    (["python"], None),
])
def test_the_first_stage_is_only_for_the_executables(argv, status):
    assert executable_status(argv) == status


STORM_CHILD = """
import sys, time
from efw_ros.stopping import install_stop_handlers, stop_requested
install_stop_handlers()
print("ready", flush=True)
t_end = time.monotonic() + 3.0
while time.monotonic() < t_end:     # Python bytecode running: handlers run, and nest, between any two
    stop_requested()
print("alive", stop_requested(), flush=True)
"""


def test_the_stop_handler_survives_a_signal_storm():
    """Signals arriving while the handler runs make it run again inside itself. With a
    threading.Event the nested ``set`` waited on the lock the outer one held (servo_node hung
    after two SIGTERMs 0 ms apart, 1 in 84 in CI) or, under this storm, recursed until
    RecursionError killed the process (−2 after ~1e5 signals). The plain flag survives
    200,000 signals from another process and the loop keeps running."""
    import os
    import subprocess
    child = subprocess.Popen([sys.executable, "-c", STORM_CHILD], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
        sent = 0
        while child.poll() is None and sent < 200_000:
            try:
                os.kill(child.pid, signal.SIGTERM)
                os.kill(child.pid, signal.SIGINT)
            except ProcessLookupError:
                break
            sent += 2
        out = child.communicate(timeout=30)[0]
    finally:
        child.kill()
    assert child.returncode == 0, (child.returncode, sent, out[-2000:])
    assert "alive True" in out and "Traceback" not in out, out[-2000:]


def test_signal_wake_calls_wake_from_its_thread_at_once():
    """stopping.SignalWake: a signal (with a Python handler installed) reaches ``wake`` through
    the wakeup pipe and the helper thread even while the main thread is blocked in C (here:
    waiting on a lock), which is where a spinning node sleeps; closing restores the previous
    wakeup fd and ends the thread."""
    import os
    import threading

    from efw_ros.stopping import SignalWake
    woke = threading.Event()
    old = signal.signal(signal.SIGUSR1, lambda *_: None)
    try:
        with SignalWake(woke.set) as sw:
            os.kill(os.getpid(), signal.SIGUSR1)
            assert woke.wait(2.0)                      # blocked in C, as in rcl_wait
            thread = sw._thread
        assert not thread.is_alive()
        assert signal.set_wakeup_fd(-1) == -1          # the previous (none) was restored
    finally:
        signal.signal(signal.SIGUSR1, old)
