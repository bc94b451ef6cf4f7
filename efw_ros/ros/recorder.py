"""The recorder behind ``efw record``: raw (CDR) subscriptions written into a real rosbag2 bag with
``rosbags`` (Stores.ROS2_JAZZY), without rosbag2 itself.

Every message goes into the bag byte for byte as it arrived (``raw=True``), stamped with the node
clock at reception, the way ``ros2 bag record`` does. Subscriptions use the QoS of the publishers
found in the graph (reliable only if every publisher is reliable, transient-local only if every
publisher is transient-local: rosbag2's rule); before a publisher is seen, the efw_ros topics use
their documented profiles (``servo/segment`` reliable + transient-local, the others reliable +
volatile) and a subscription found incompatible with a later publisher is re-created. Each topic's
connection carries the publishers' offered QoS (``offered_qos``), so ``ros2 bag play`` republishes
``servo/segment`` reliable + transient-local; a topic's messages that arrive before the graph
shows their publisher (its update can lag on a loaded machine) wait for it and are written,
with their receipt stamps, once the connection is made. The bag is
closed properly (metadata.yaml, mcap summary) on ``--duration``, SIGINT or SIGTERM (any number of
them, at any moment: ``stopping``, the nodes' own mechanism).
"""
from __future__ import annotations

import importlib
import threading
import time
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Sequence

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from ..core.errors import InputError
from ..interfaces import topics as T
from ..interfaces.topics import EFW_TOPICS, TRANSIENT_LOCAL_TOPICS, efw_name
from ..stopping import ignore_signals, install_stop_handlers, stop_requested
from .qos import mesh_qos, output_qos, segment_qos

NODE_NAME = "efw_recorder"
STORAGES = ("mcap", "sqlite3")
SUBSCRIPTION_DEPTH = 1000   # keep-last depth of every subscription: room for bursts at 1 kHz
#: messages of a topic kept while the graph does not show its publisher yet (a message can arrive
#: before the graph's update); beyond that the topic's connection is made without the offered QoS
WAITING_MAX = 10_000


def _fq(topic: str) -> str:
    """Fully qualified name in the root namespace (what rosbag2 stores)."""
    return topic if topic.startswith("/") else "/" + topic


class BagWriter:
    """A rosbag2 bag being written: one connection per topic, messages as raw CDR bytes."""

    def __init__(self, path, storage: str = "mcap"):
        if storage not in STORAGES:
            raise InputError("storage", f"expected one of {STORAGES}, got {storage!r}")
        p = Path(path)
        if p.exists():
            raise InputError("out", f"{p} exists already (a bag is a new directory)")
        if not p.parent.is_dir():
            raise InputError("out", f"parent directory {p.parent} does not exist")
        self.path = p
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        self._writer = Writer(p, version=Writer.VERSION_LATEST, storage_plugin=plugin)
        try:
            self._writer.open()
        except Exception as exc:
            raise InputError("out", f"cannot create bag {p}: {exc}") from None
        self._connections: Dict[str, object] = {}
        self.counts: Dict[str, int] = {}
        self._lock = threading.Lock()
        self._closed = False
        self.last_write = time.monotonic()

    def add_topic(self, topic: str, msgtype: str, qos=None):
        """Add (once) the connection of ``topic``; ``qos`` a list of rosbags Qos offered profiles."""
        topic = _fq(topic)
        with self._lock:
            if topic not in self._connections:
                if msgtype not in self.typestore.types:
                    raise InputError("topic", f"{topic}: message type {msgtype} unknown to the Jazzy typestore")
                self._connections[topic] = self._writer.add_connection(
                    topic, msgtype, typestore=self.typestore, offered_qos_profiles=list(qos or ()))
                self.counts[topic] = 0
            return self._connections[topic]

    def has_topic(self, topic: str) -> bool:
        return _fq(topic) in self._connections

    def write(self, topic: str, t_ns: int, raw: bytes) -> None:
        topic = _fq(topic)
        with self._lock:
            if self._closed:
                return
            self._writer.write(self._connections[topic], int(t_ns), raw)
            self.counts[topic] += 1
            self.last_write = time.monotonic()

    def set_custom_data(self, key: str, value: str) -> None:
        self._writer.set_custom_data(key, value)

    def close(self) -> None:
        with self._lock:
            if not self._closed:
                self._closed = True
                self._writer.close()


def _qos_time(d) -> QosTime:
    ns = int(d.nanoseconds)
    return QosTime(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _bag_qos(profile, history=None, depth=None) -> Qos:
    """rclpy QoSProfile (as the graph reports a publisher's) -> rosbags Qos, the bag's
    offered_qos_profiles entry as ``ros2 bag record`` writes it; ``history``/``depth`` replace
    the profile's (the graph reports history UNKNOWN, depth 0: DDS does not announce them)."""
    return Qos(
        history=QosHistory(int(profile.history if history is None else history)),
        depth=int(profile.depth if depth is None else depth),
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=_qos_time(profile.deadline), lifespan=_qos_time(profile.lifespan),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def _efw_publishers() -> Dict[str, tuple]:
    """efw_ros topic -> (the node that publishes it, the profiles it may offer: ros/qos.py)."""
    reliable = output_qos("reliable")
    return {T.SEGMENT: ("servo_node", [segment_qos()]), T.JOINT_STATES: ("servo_node", [reliable]),
            T.POINTS: ("wing_node", [reliable, output_qos("sensor_data")]), T.MODAL_STATE: ("wing_node", [reliable]),
            T.HINGE_WRENCH: ("wing_node", [reliable]),
            T.MESH: ("wing_node", [mesh_qos("reliable"), mesh_qos("sensor_data")]),
            T.ANGLE_CMD: ("command_player", [reliable]), T.SINE_CMD: ("command_player", [reliable]),
            T.JOINT_TRAJECTORY: ("command_player", [reliable])}


def offered_qos(topic: str, publishers) -> List[Qos]:
    """The offered_qos_profiles of ``topic``: one per publisher (rclpy TopicEndpointInfo), its
    reliability, durability, deadline, lifespan and liveliness as the graph reports them. The
    graph has no history depth (UNKNOWN, 0); an efw_ros node's publisher (by name, or not yet
    named by the graph) offering an efw_ros profile's reliability and durability gets that
    profile's history and depth (ros/qos.py), any other publisher UNKNOWN, 0 as in ``ros2 bag
    record``'s bags."""
    known = _efw_publishers().get(efw_name(topic) or "")
    out = []
    for p in publishers:
        q = p.qos_profile
        history = depth = None
        if known is not None and p.node_name in (known[0], "_NODE_NAME_UNKNOWN_"):
            for cand in known[1]:
                if cand.reliability == q.reliability and cand.durability == q.durability:
                    history, depth = cand.history, cand.depth
                    break
        out.append(_bag_qos(q, history, depth))
    return out


def _profile(reliable: bool, transient_local: bool):
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIPTION_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local else DurabilityPolicy.VOLATILE)


def make_recorder_node(bag: BagWriter, topics: Sequence[str], node_name: str = NODE_NAME, context=None,
                       on_first_message=None):
    """The recorder node: raw subscriptions on ``topics`` writing into ``bag``;
    ``on_first_message(topic)`` is called when a topic's first message has been written."""
    class RecorderNode(Node):
        def __init__(self):
            super().__init__(node_name, context=context)
            self.bag = bag
            self._efw_subs: Dict[str, object] = {}
            self._efw_qos: Dict[str, tuple] = {}     # topic -> (reliable, transient_local) subscribed with
            self._efw_types: Dict[str, str] = {}
            #: topic -> [(receipt ns, raw)]: arrived before the graph showed a publisher of it
            self._waiting: Dict[str, list] = {}
            self._wanted = [_fq(t) for t in topics]
            for t in self._wanted:
                if efw_name(t) is not None:      # an efw_ros topic in any namespace
                    self._efw_types[t] = EFW_TOPICS[efw_name(t)]
            self._check_graph()
            self.create_timer(0.2, self._check_graph)

        def _subscribe(self, topic: str, msgtype: str, reliable: bool, transient_local: bool):
            pkg, _, name = msgtype.split("/")
            cls = getattr(importlib.import_module(f"{pkg}.msg"), name)
            profile = _profile(reliable, transient_local)
            old = self._efw_subs.pop(topic, None)
            if old is not None:
                self.destroy_subscription(old)
            clock = self.get_clock()

            def on_message(raw, topic=topic, msgtype=msgtype):
                t_ns = clock.now().nanoseconds
                if not self.bag.has_topic(topic):
                    waiting = self._waiting.setdefault(topic, [])
                    waiting.append((t_ns, raw))
                    pubs = self.get_publishers_info_by_topic(topic)
                    if pubs or len(waiting) >= WAITING_MAX:
                        self.add_connection(topic, msgtype, pubs)
                    return
                self._write(topic, t_ns, raw)

            self._efw_subs[topic] = self.create_subscription(cls, topic, on_message, profile, raw=True)
            self._efw_qos[topic] = (reliable, transient_local)

        def _write(self, topic: str, t_ns: int, raw: bytes) -> None:
            self.bag.write(topic, t_ns, raw)
            if on_first_message is not None and self.bag.counts[_fq(topic)] == 1:
                on_first_message(topic)

        def add_connection(self, topic: str, msgtype: str, pubs=None) -> None:
            """The bag's connection of ``topic``, with the offered QoS of the publishers ``pubs``
            (default: what the graph shows now), then the messages that arrived before it. Made
            when the graph first shows a publisher; messages that arrive before that wait for it
            (``WAITING_MAX`` at most); for a topic never published, at the end with none."""
            if pubs is None:
                pubs = self.get_publishers_info_by_topic(topic)
            self.bag.add_topic(topic, msgtype, offered_qos(topic, pubs))
            for t_ns, raw in self._waiting.pop(topic, ()):
                self._write(topic, t_ns, raw)

        def finish(self) -> None:
            """Connections for the subscribed topics that have none yet (messages still waiting
            for the graph included)."""
            for topic in self._wanted:
                if topic in self._efw_types and not self.bag.has_topic(topic):
                    self.add_connection(topic, self._efw_types[topic])

        def _check_graph(self):
            for topic in self._wanted:
                pubs = self.get_publishers_info_by_topic(topic)
                msgtype = self._efw_types.get(topic)
                if pubs and msgtype is not None and topic in self._efw_qos and not self.bag.has_topic(topic) \
                        and (topic in self._waiting or all(p.node_name != "_NODE_NAME_UNKNOWN_" for p in pubs)):
                    self.add_connection(topic, msgtype, pubs)
                if pubs:
                    found = {p.topic_type for p in pubs}
                    if msgtype is None:
                        msgtype = sorted(found)[0]
                        self._efw_types[topic] = msgtype
                    reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs)
                    transient = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs)
                    current = self._efw_qos.get(topic)
                    if current is None:
                        self._subscribe(topic, msgtype, reliable, transient)
                    elif (current[0] and not reliable) or (current[1] and not transient):
                        # incompatible with a publisher: subscribe again with what every one offers
                        self._subscribe(topic, msgtype, reliable and current[0], transient and current[1])
                elif topic not in self._efw_qos and msgtype is not None:
                    self._subscribe(topic, msgtype, True, efw_name(topic) in TRANSIENT_LOCAL_TOPICS)

    return RecorderNode()


def record(out, topics: Optional[Iterable[str]] = None, storage: str = "mcap",
           duration: Optional[float] = None, ready=None, on_first_message=None) -> Dict[str, int]:
    """Record ``topics`` (default: every efw_ros topic) into a new bag at ``out`` until
    ``duration`` seconds have passed or SIGINT/SIGTERM arrives; close the bag and return the
    message count per topic. ``ready()`` is called once the subscriptions exist,
    ``on_first_message(topic)`` after each topic's first message."""
    topic_list: List[str] = list(topics) if topics else list(EFW_TOPICS)
    for t in topic_list:
        if not t or any(c.isspace() for c in t):
            raise InputError("topic", f"not a topic name: {t!r}")
    if duration is not None and not duration > 0:
        raise InputError("duration", f"must be > 0 seconds, got {duration}")
    install_stop_handlers()   # signals only set the stop flag, from here until the process exits
    bag = BagWriter(out, storage)
    context = rclpy.Context()
    try:
        rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
        node = None
        try:
            node = make_recorder_node(bag, topic_list, context=context, on_first_message=on_first_message)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            bag.set_custom_data("efw_ros.ros.recorder", "efw record")
            if ready is not None:
                ready()
            t_end = None if duration is None else time.monotonic() + duration
            while not stop_requested() and (t_end is None or time.monotonic() < t_end):
                executor.spin_once(timeout_sec=0.05)
            # take what the middleware already holds before closing: until 0.1 s without a
            # message (at most 1 s)
            t_stop = time.monotonic()
            while time.monotonic() < t_stop + 1.0 and time.monotonic() < max(bag.last_write, t_stop) + 0.1:
                executor.spin_once(timeout_sec=0.01)
            node.finish()
            executor.shutdown(timeout_sec=0.5)
        finally:
            if node is not None:
                node.destroy_node()
            if context.ok():
                rclpy.shutdown(context=context)
    finally:
        bag.close()
        ignore_signals()   # shutting down: a further signal changes nothing
    return dict(bag.counts)

