"""Test helpers for ROS nodes run as separate processes, and rclpy in the test process.

- ``NodeProcess`` / ``start_node``: ``[sys.executable, -m, <module>, --ros-args, -p k:=v ...]`` from
  the repository root (the working tree's efw_ros), environment inherited (test/conftest.py sets
  discovery, domain and log directory), stdout+stderr into a file (``output()``), ``stop(signal)``,
  RSS and CPU time from /proc, always killed on ``close()``/context exit.
- ``RosHarness``: its own rclpy Context, one node, an executor spinning in a background thread;
  ``subscribe`` collects messages into an ``Inbox``, ``publisher``, ``wait_for``,
  ``set_parameters`` / ``get_parameters`` of another node, ``ClockDriver`` for /clock.
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Optional, Sequence

from efw_ros.cli.child import ChildProcess

ROOT = Path(__file__).resolve().parents[1]
CLK_TCK = os.sysconf("SC_CLK_TCK")
PAGE = os.sysconf("SC_PAGE_SIZE")


# -- node processes ----------------------------------------------------------------------------
def param_arg(name: str, value) -> str:
    """``name:=value`` in the ROS argument syntax (YAML values)."""
    if isinstance(value, bool):
        v = "true" if value else "false"
    elif isinstance(value, (list, tuple)):
        v = "[" + ",".join(_scalar(x) for x in value) + "]"
    else:
        v = _scalar(value)
    return f"{name}:={v}"


def _scalar(x) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float):
        return repr(x) if ("." in repr(x) or "e" in repr(x) or "n" in repr(x)) else repr(x) + ".0"
    if isinstance(x, str):
        return "'" + x.replace("'", "''") + "'" if x == "" or _looks_typed(x) else x
    return str(x)


def _looks_typed(s: str) -> bool:
    import yaml
    try:
        return not isinstance(yaml.safe_load(s), str)
    except yaml.YAMLError:
        return True


def ros_args(params: Optional[Dict[str, object]] = None, params_files: Sequence = (),
             remap: Optional[Dict[str, str]] = None, extra: Sequence[str] = ()) -> List[str]:
    args: List[str] = ["--ros-args"]
    for f in params_files:
        args += ["--params-file", str(f)]
    for k, v in (params or {}).items():
        args += ["-p", param_arg(k, v)]
    for a, b in (remap or {}).items():
        args += ["-r", f"{a}:={b}"]
    args += list(extra)
    return args


class NodeProcess(ChildProcess):
    """A node started as ``python -m module --ros-args ...`` in its own process (group), output in
    a log file (``efw_ros.cli.child.ChildProcess``: output, wait, stop, kill, close);
    ``prefix``: a command it runs under (``ip netns exec <ns>``: test/netns.py), ``name``: its
    name in the log file's name (default the module's last part)."""

    def __init__(self, module: str, params: Optional[Dict[str, object]] = None, *, params_files: Sequence = (),
                 remap: Optional[Dict[str, str]] = None, extra_args: Sequence[str] = (),
                 args: Optional[Sequence[str]] = None, env: Optional[Dict[str, str]] = None, cwd=ROOT,
                 log_dir=None, prefix: Sequence[str] = (), name: Optional[str] = None):
        self.module = module
        name = name or module.rsplit('.', 1)[-1]
        argv = list(args) if args is not None else ros_args(params, params_files, remap, extra_args)
        log_dir = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix="efw_node_"))
        e = dict(os.environ)
        e["PYTHONUNBUFFERED"] = "1"
        e.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")
        if env:
            e.update(env)
        super().__init__(name, list(prefix) + [sys.executable, "-m", module] + argv,
                         log_dir / f"{name}_{time.monotonic_ns()}.log", env=e, cwd=cwd)

    # -- /proc -----------------------------------------------------------------------------
    def rss_bytes(self) -> int:
        """Resident set size from /proc/<pid>/statm."""
        with open(f"/proc/{self.pid}/statm") as f:
            return int(f.read().split()[1]) * PAGE

    def cpu_seconds(self) -> float:
        """User + system CPU time from /proc/<pid>/stat."""
        with open(f"/proc/{self.pid}/stat") as f:
            s = f.read()
        fields = s[s.rindex(")") + 2:].split()
        return (int(fields[11]) + int(fields[12])) / CLK_TCK


def start_node(module: str, params: Optional[Dict[str, object]] = None, **kwargs) -> NodeProcess:
    """Start ``module`` (e.g. 'efw_ros.ros.servo_node') as a node process."""
    return NodeProcess(module, params, **kwargs)


def run_to_exit(module: str, params: Optional[Dict[str, object]] = None, timeout: float = 60.0, **kwargs):
    """Start a node expected to exit on its own: (exit status, output)."""
    with NodeProcess(module, params, **kwargs) as p:
        try:
            rc = p.wait(timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            raise AssertionError(f"{module} still running after {timeout} s:\n{p.output()}") from None
        return rc, p.output()


# -- rclpy in the test process -----------------------------------------------------------------
class Inbox:
    """Messages received on one subscription: ``items`` is a list of (monotonic receipt ns, msg)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._items: list = []

    def _add(self, msg):
        with self._lock:
            self._items.append((time.monotonic_ns(), msg))

    @property
    def items(self) -> list:
        with self._lock:
            return list(self._items)

    @property
    def messages(self) -> list:
        return [m for _, m in self.items]

    def decoded(self, msg_type) -> list:
        """The messages of a raw subscription, deserialised."""
        from rclpy.serialization import deserialize_message
        return [deserialize_message(m, msg_type) for m in self.messages]

    def __len__(self):
        with self._lock:
            return len(self._items)

    def clear(self):
        with self._lock:
            self._items.clear()


class RosHarness:
    """rclpy for the test: own Context and node, executor spinning in a background thread."""

    def __init__(self, name: str = "efw_test", parameter_overrides: Sequence = ()):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context, parameter_overrides=list(parameter_overrides))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        from rclpy.executors import ExternalShutdownException
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except (ExternalShutdownException, Exception):
            pass

    def subscribe(self, topic: str, msg_type, qos=10, raw: bool = False) -> Inbox:
        """Collect ``topic`` into an Inbox; ``raw`` keeps the CDR bytes (cheap under load; decode
        later with ``Inbox.decoded(msg_type)``)."""
        box = Inbox()
        self.node.create_subscription(msg_type, topic, box._add, qos, raw=raw)
        return box

    def publisher(self, topic: str, msg_type, qos=10):
        return self.node.create_publisher(msg_type, topic, qos)

    @staticmethod
    def wait_for(predicate: Callable[[], bool], timeout: float = 10.0, interval: float = 0.01) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            time.sleep(interval)
        return bool(predicate())

    def wait_for_subscribers(self, pub, n: int = 1, timeout: float = 10.0) -> bool:
        return self.wait_for(lambda: pub.get_subscription_count() >= n, timeout)

    def _call(self, future, timeout: float):
        if not self.wait_for(future.done, timeout):
            raise TimeoutError("parameter service did not answer")
        return future.result()

    def parameter_client(self, node_name: str, timeout: float = 10.0):
        """rclpy's AsyncParameterClient for ``node_name`` (made once per name, services waited for)."""
        from rclpy.parameter_client import AsyncParameterClient
        clients = self.__dict__.setdefault("_param_clients", {})
        if node_name not in clients:
            clients[node_name] = AsyncParameterClient(self.node, node_name)
        client = clients[node_name]
        if not client.wait_for_services(timeout_sec=timeout):
            raise TimeoutError(f"no parameter services for {node_name}")
        return client

    def set_parameters(self, node_name: str, params: Dict[str, object], timeout: float = 10.0):
        """Set parameters of another node through its services; the list of SetParametersResult."""
        from rclpy.parameter import Parameter
        client = self.parameter_client(node_name, timeout)
        plist = [Parameter(k, value=v) for k, v in params.items()]
        return list(self._call(client.set_parameters(plist), timeout).results)

    def get_parameters(self, node_name: str, names: Iterable[str], timeout: float = 10.0) -> dict:
        """Values of parameters of another node, as Python values."""
        from rclpy.parameter import parameter_value_to_python
        names = list(names)
        client = self.parameter_client(node_name, timeout)
        values = self._call(client.get_parameters(names), timeout).values
        return {n: parameter_value_to_python(v) for n, v in zip(names, values)}

    def close(self):
        import rclpy
        try:
            self.executor.shutdown(timeout_sec=1.0)
        except Exception:
            pass
        try:
            self.node.destroy_node()
        finally:
            rclpy.try_shutdown(context=self.context)
            self._thread.join(timeout=5)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class ClockDriver:
    """Publishes rosgraph_msgs/Clock on /clock (for nodes with use_sim_time)."""

    def __init__(self, harness: RosHarness):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        self._Clock = Clock
        self.pub = harness.node.create_publisher(Clock, "/clock", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.t_ns = 0

    def set(self, t_ns: int):
        from efw_ros.ros.messages import time_msg
        self.t_ns = int(t_ns)
        self.pub.publish(self._Clock(clock=time_msg(self.t_ns)))


# -- references built from what the nodes published --------------------------------------------
def reference_timeline(segments: Sequence, model=None, check_tol: float = 1e-12, max_segments=None):
    """A core Timeline chained from decoded ``servo/segment`` messages (efw_ros.interfaces.wire.ServoSegment),
    the servo only (``model`` None) or with a ModalModel's modes from rest at the first segment.
    Checks each later segment's (γ0, γ̇0) against the chain's own state at its t0 (a segment
    missing from ``segments`` fails the check)."""
    import numpy as np

    from efw_ros.core.timeline import Timeline
    first = segments[0]
    e = np.zeros(0)
    omega, zeta, gim = (e, e, e) if model is None else (model.omega, model.zeta, model.gim)
    tl = Timeline(first.servo, omega, zeta, gim, t0_ns=first.t0_ns, gamma0=first.gamma0,
                  gamma_dot0=first.gamma_dot0, initial_command=first.command, max_segments=max_segments)
    for s in segments[1:]:
        seg = tl.command(s.t0_ns, s.command, s.servo)
        if abs(seg.gamma0 - s.gamma0) > check_tol * (1 + abs(s.gamma0)) or \
                abs(seg.gamma_dot0 - s.gamma_dot0) > check_tol * (1 + abs(s.gamma_dot0)) * 100:
            raise AssertionError(f"segment at {s.t0_ns} starts at γ0={s.gamma0}, γ̇0={s.gamma_dot0}; "
                                 f"the chain has {seg.gamma0}, {seg.gamma_dot0}")
    return tl
