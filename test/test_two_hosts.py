"""Two (three) hosts: servo_node, wing_node and the recorder with command_player each in a network
namespace of its own (test/netns.py: veth pairs to a bridge, 10.200.0.0/24, no link to the root
namespace, no default route), discovery by ROS_STATIC_PEERS between the namespaces' addresses
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: no multicast), UDP only. The recorded run is the
one-host one: the scenario's commands as the servo's segments, each chained from the state the
previous left (nodetools.reference_timeline), and every cloud equal to the closed form at its
stamp (test_wing_node.check_clouds). The namespaces are deleted even when the test fails."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import netns
import pytest
from nodetools import RosHarness
from test_wing_node import check_clouds

from efw_ros.analysis.bag import read_bag
from efw_ros.core.model_sources import wing_modal_model
from efw_ros.core.scenario import load_scenario
from efw_ros.interfaces.topics import POINTS
from efw_ros.ros.command_player import command_messages

SCENARIO = """servo: {zeta_c: 0.5, omega_c: 6.0}
initial_angle_deg: 0.0
commands:
  - {t: 0.0, sine: {amplitude_deg: 30.0, frequency_hz: 2.0}}
  - {t: 0.8, hold: {angle_deg: 5.0}}
"""
CLOUD_BYTES = 416 * 16   # one default cloud's payload


class Clouds:
    """What check_clouds reads: [(stamp ns, cloud (n, 4) float64, message)]."""

    def __init__(self, rec):
        self._c = [(int(t), c.astype(float), None) for t, c in zip(rec.points_t_ns, rec.points)]

    def clouds(self):
        return self._c


def wait_for(pred, procs, timeout, what):
    if not RosHarness.wait_for(lambda: pred() or any(not p.alive() for p in procs), timeout) or not pred():
        raise AssertionError(f"{what}:\n" + "\n".join(f"--- {p.name}\n{p.output()}" for p in procs))


def run_two_hosts(tmp_path, cache):
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(SCENARIO)
    bag = tmp_path / "bag"
    with netns.Hosts(3) as hosts:
        servo_ns, wing_ns, rec_ns = 0, 1, 2
        # no way out of any host: loopback and its veth only, no route beyond 10.200.0.0/24
        for i in range(3):
            assert hosts.links(i) == ["lo", "eth0"], hosts.links(i)
            r = subprocess.run(["ip", "-n", hosts.names[i], "route", "get", "1.1.1.1"], capture_output=True, text=True)
            assert r.returncode != 0 and "unreachable" in r.stderr, (r.stdout, r.stderr)
        rec = hosts.start(rec_ns, "efw_ros.cli", "recorder", ["record", "--out", str(bag)])
        wait_for(lambda: "recording into" in rec.output(), [rec], 60, "the recorder did not start")
        servo = hosts.start(servo_ns, "efw_ros.ros.servo_node", "servo")
        wing = hosts.start(wing_ns, "efw_ros.ros.wing_node", "wing", ["--ros-args", "-p", f"cache_dir:={cache}"])
        procs = [rec, servo, wing]
        wait_for(lambda: f"first message on /{POINTS}" in rec.output(), procs, 90,
                 "no cloud reached the recorder across the hosts")
        player = hosts.start(rec_ns, "efw_ros.ros.command_player", "player",
                             ["--ros-args", "-p", f"scenario:={scenario}", "-p", "min_subscribers:=2"])
        procs.append(player)
        assert player.wait(60) == 0, player.output()
        time.sleep(0.5)
        assert rec.stop(signal.SIGINT) == 0, rec.output()
        assert wing.stop(signal.SIGINT) == 0, wing.output()
        assert servo.stop(signal.SIGINT) == 0, servo.output()
        traffic = [hosts.counters(i) for i in range(3)]
        outputs = {p.name: p.output() for p in procs}
        made = hosts.all_namespaces()
    assert not set(made) & set(netns.namespaces()), "namespaces left behind"
    return bag, traffic, outputs


def test_servo_wing_and_recorder_on_three_hosts_record_the_one_host_run(tmp_path):
    netns.clean_stale()
    cache = str(tmp_path / "cache")
    model = wing_modal_model(cache_dir=cache)   # what wing_node loads (default wing, cached)
    bag, traffic, outputs = run_two_hosts(tmp_path, cache)
    rec = read_bag(bag)
    segs = [s for _, s in rec.segments]
    # the scenario's commands, after the servo's initial hold, each once and in order
    played = command_messages(load_scenario(tmp_path / "scenario.yaml"))
    assert segs[0].command.is_constant and segs[0].command.constant_value == 0.0
    got = [([s.command.constant_value] if s.command.is_constant else
            [s.command.amplitude, s.command.frequency_hz, s.command.offset]) for s in segs[1:]]
    assert got == [v for _, _, v in played], got
    assert len(rec.angle_cmds) == 1 and len(rec.sine_cmds) == 1
    # every cloud equals the closed form of the chained segments at its stamp (float32)
    n = check_clouds(model, Clouds(rec), segs)
    assert n >= 100 and rec.points_t_ns[-1] > segs[-1].t0_ns + 300_000_000, (n, outputs["wing"])
    # the clouds crossed the wire: the wing host sent at least their payload over its veth
    assert traffic[1]["tx_bytes"] > n * CLOUD_BYTES, traffic
    print(f"{n} clouds, {len(segs)} segments; wing host sent {traffic[1]['tx_bytes']} B "
          f"in {traffic[1]['tx_packets']} packets")


if __name__ == "__main__":   # a run by hand: python test/test_two_hosts.py
    sys.exit(pytest.main([str(Path(__file__)), "-q", "-s"]))


def test_stale_namespaces_of_a_dead_run_are_cleaned():
    """A namespace named for a process that no longer exists (a killed run) is deleted by
    clean_stale; one of a live process is not touched."""
    dead = subprocess.Popen(["true"])
    dead.wait()
    stale, live = f"{netns.PREFIX}{dead.pid}_h0", f"{netns.PREFIX}{os.getpid()}_keep"
    for ns in (stale, live):
        netns.ip("netns", "add", ns)
    try:
        assert stale in netns.clean_stale()
        assert stale not in netns.namespaces() and live in netns.namespaces()
    finally:
        for ns in (stale, live):
            netns.delete(ns)
