"""Several "hosts" on one machine for the tests: Linux network namespaces joined by veth pairs to a
bridge in a namespace of its own, nothing attached to the root namespace (no packet can leave:
no link to it, no default route). Needs root and iproute2 (``ip``).

``Hosts(n)`` (a context manager) makes ``n`` host namespaces ``efwnet_<pid>_h<i>`` with
10.200.0.<i+1>/24 and a switch namespace ``efwnet_<pid>_sw``; ``close()`` kills what runs in them
and deletes them, also after a failed test (use it in ``with`` or try/finally).
``clean_stale()`` deletes the namespaces left by a process that no longer exists (a killed run).
``Hosts.start(i, module, name, args)`` runs ``python -m module args`` in host i (``ip netns exec``)
as a ``nodetools.NodeProcess``.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence

from nodetools import NodeProcess

PREFIX = "efwnet_"
SUBNET = "10.200.0"


def ip(*args: str, check: bool = True) -> str:
    r = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30)
    if check and r.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {r.stderr.strip()}")
    return r.stdout


def namespaces() -> List[str]:
    """Names of the network namespaces that exist (``ip netns list``)."""
    return [line.split()[0] for line in ip("netns", "list").splitlines() if line.strip()]


def delete(ns: str) -> None:
    """Kill every process in ``ns``, then delete it."""
    for pid in ip("netns", "pids", ns, check=False).split():
        try:
            os.kill(int(pid), signal.SIGKILL)
        except (ProcessLookupError, ValueError):
            pass
    ip("netns", "delete", ns, check=False)


def clean_stale() -> List[str]:
    """Delete this helper's namespaces whose creating process is gone; their names."""
    gone = []
    for ns in namespaces():
        m = re.fullmatch(PREFIX + r"(\d+)_\w+", ns)
        if m and not Path(f"/proc/{m.group(1)}").exists():
            delete(ns)
            gone.append(ns)
    return gone


class Hosts:
    """``n`` host namespaces on one bridge (module docstring)."""

    def __init__(self, n: int):
        self.tag = f"{PREFIX}{os.getpid()}"
        self.switch = f"{self.tag}_sw"
        self.names = [f"{self.tag}_h{i}" for i in range(n)]
        self.addresses = [f"{SUBNET}.{i + 1}" for i in range(n)]
        self.log_dir = Path(tempfile.mkdtemp(prefix="efw_netns_"))
        self._procs: List[NodeProcess] = []
        try:
            self._build()
        except BaseException:
            self.close()
            raise

    def _build(self) -> None:
        sw = self.switch
        ip("netns", "add", sw)
        ip("-n", sw, "link", "add", "br0", "type", "bridge")
        ip("-n", sw, "link", "set", "br0", "up")
        for i, (ns, addr) in enumerate(zip(self.names, self.addresses)):
            ip("netns", "add", ns)
            # both ends are created inside the namespaces: the root namespace never holds them
            ip("-n", ns, "link", "add", "eth0", "type", "veth", "peer", "name", f"p{i}", "netns", sw)
            ip("-n", sw, "link", "set", f"p{i}", "master", "br0")
            ip("-n", sw, "link", "set", f"p{i}", "up")
            ip("-n", ns, "addr", "add", f"{addr}/24", "dev", "eth0")
            ip("-n", ns, "link", "set", "lo", "up")
            ip("-n", ns, "link", "set", "eth0", "up")

    def all_namespaces(self) -> List[str]:
        return [self.switch] + self.names

    def links(self, i: int) -> List[str]:
        """Interface names in host ``i``."""
        return [line.split(":")[1].strip().split("@")[0]
                for line in ip("-n", self.names[i], "-o", "link", "show").splitlines()]

    def routes(self, i: int) -> str:
        return ip("-n", self.names[i], "route", "show")

    def counters(self, i: int) -> Dict[str, int]:
        """rx/tx bytes and packets of host ``i``'s eth0."""
        base = "/sys/class/net/eth0/statistics/"
        out = subprocess.run(["ip", "netns", "exec", self.names[i], "cat", base + "rx_bytes", base + "tx_bytes",
                              base + "rx_packets", base + "tx_packets"], capture_output=True, text=True, check=True)
        return dict(zip(("rx_bytes", "tx_bytes", "rx_packets", "tx_packets"), map(int, out.stdout.split())))

    def ros_env(self, i: int, base: Optional[Dict[str, str]] = None) -> Dict[str, str]:
        """Environment of a ROS process in host ``i``: discovery on loopback plus the other hosts'
        addresses as static peers (no multicast), UDP only (Fast DDS would otherwise use shared
        memory, which network namespaces do not separate)."""
        env = dict(os.environ if base is None else base)
        env.update({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                    "ROS_STATIC_PEERS": ";".join(a for k, a in enumerate(self.addresses) if k != i),
                    "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4",
                    "PYTHONUNBUFFERED": "1", "RCUTILS_LOGGING_BUFFERED_STREAM": "0"})
        return env

    def start(self, i: int, module: str, name: str, args: Sequence[str] = (),
              env: Optional[Dict[str, str]] = None) -> NodeProcess:
        """``python -m module args`` in host ``i`` with its ROS environment (``ros_env``)."""
        p = NodeProcess(module, args=list(args), env=env if env is not None else self.ros_env(i),
                        log_dir=self.log_dir, prefix=["ip", "netns", "exec", self.names[i]], name=name)
        self._procs.append(p)
        return p

    def close(self) -> None:
        for p in self._procs:
            try:
                p.close()
            except Exception:
                pass
        for ns in [self.switch] + self.names:
            if ns in namespaces():
                delete(ns)
        end = time.monotonic() + 5
        while time.monotonic() < end and any(n in namespaces() for n in self.all_namespaces()):
            time.sleep(0.05)

    def __enter__(self) -> "Hosts":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
