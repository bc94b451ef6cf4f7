"""Clean shutdown under any signal pattern: SIGINT or SIGTERM, once or twice 0-100 ms apart, during
start-up or while spinning (a second signal then lands in the shut-down), for servo_node, wing_node
(3 times each), command_player and ``efw record``: the documented exit status (0; 130 for
command_player), no traceback, and the recorder's bag readable with rosbags.

"start-up" is the instant the executable's own SIGTERM handler is installed (seen in
/proc/<pid>/status SigCgt: ``runner.install_stop_handlers``, the first thing ``run_node`` and
``record`` do): rclpy.init and the node's construction still lie ahead. "spinning" is after the
node's first /diagnostics message (its 1 Hz timer has run), the player's first command, the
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

SIGNALS = (signal.SIGINT, signal.SIGTERM)
PATTERNS = (None, 0, 1, 5, 20, 50, 100)     # None: once; else twice, this many ms apart
PHASES = ("start-up", "spinning")
PARALLEL = 6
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

    def __str__(self):
        pattern = "once" if self.gap_ms is None else f"twice {self.gap_ms} ms apart"
        return f"{self.kind} {signal.Signals(self.sig).name} {pattern} during {self.phase} (#{self.k})"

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
        if self.kind == "record":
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
        print(f"{kind}: {len(cases)} signal patterns in {time.monotonic() - t0:.0f} s, {len(failures)} unclean")
    assert not failures, f"{len(failures)} of {len(cases)} unclean:\n" + "\n\n".join(failures[:3])
