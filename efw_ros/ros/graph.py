"""Knowing from ROS itself that other processes are ready: ``GraphWatch`` is a node of its own (its
own Context, an executor in a background thread) that reads the ROS graph (which node subscribes
or publishes a topic) and counts the messages that reach it. ``efw demo`` and the end-to-end test
start the nodes as separate processes and wait on it, instead of on their log text.
"""
from __future__ import annotations

import threading
from typing import Dict, List, Optional, Set

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions


def full_name(namespace: str, name: str) -> str:
    """The fully qualified node name of ``name`` in ``namespace`` ('/' or '' is the root)."""
    return f"{namespace.rstrip('/')}/{name}"


def subscriptions_by(node, topic: str, node_name: str) -> list:
    """The subscriptions (rclpy TopicEndpointInfo) that the node ``node_name`` (fully qualified,
    e.g. '/left_wing/servo_node') has on ``topic`` (resolved by ``node``), as ``node`` sees the
    graph."""
    return [i for i in node.get_subscriptions_info_by_topic(node.resolve_topic_name(topic))
            if full_name(i.node_namespace, i.node_name) == node_name]


class GraphWatch:
    """The graph and first messages, seen from a node of its own.

    ``watch(topic, msg_type)`` subscribes (best effort, which matches reliable and best-effort
    publishers alike, unless ``qos`` says otherwise, e.g. transient-local for a latched topic) and
    counts what arrives; ``keep=True`` also keeps the messages. ``subscribers(topic)`` and
    ``publishers(topic)`` are the names of the nodes the graph shows on a topic."""

    def __init__(self, name: str = "efw_graph_watch", domain_id: Optional[int] = None):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context)
        self._lock = threading.Lock()
        self._counts: Dict[str, int] = {}
        self._kept: Dict[str, List[object]] = {}
        self._subs: Dict[str, object] = {}
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while self.context.ok():
                self._executor.spin_once(timeout_sec=0.05)
        except ExternalShutdownException:
            pass
        except Exception:
            if self.context.ok():  # not the shutdown of close(): a real failure
                raise

    def _name(self, topic: str) -> str:
        return self.node.resolve_topic_name(topic)

    # -- messages -------------------------------------------------------------------------------
    def watch(self, topic: str, msg_type, qos: Optional[QoSProfile] = None, keep: bool = False) -> None:
        """Count (and with ``keep`` keep) the messages on ``topic``."""
        name = self._name(topic)

        def on_message(msg, name=name):
            with self._lock:
                self._counts[name] += 1
                if keep:
                    self._kept[name].append(msg)

        with self._lock:
            self._counts[name] = 0
            self._kept[name] = []
        self._subs[name] = self.node.create_subscription(msg_type, name, on_message,
                                                         qos if qos is not None else qos_profile_sensor_data)

    def unwatch(self, topic: str) -> None:
        """Stop receiving ``topic`` (the counts stay)."""
        sub = self._subs.pop(self._name(topic), None)
        if sub is not None:
            self.node.destroy_subscription(sub)

    def count(self, topic: str) -> int:
        with self._lock:
            return self._counts.get(self._name(topic), 0)

    def messages(self, topic: str) -> list:
        with self._lock:
            return list(self._kept.get(self._name(topic), ()))

    # -- the graph ------------------------------------------------------------------------------
    def subscribers(self, topic: str) -> Set[str]:
        """Names of the nodes subscribed to ``topic`` (this node's own watch included)."""
        return {i.node_name for i in self.node.get_subscriptions_info_by_topic(self._name(topic))}

    def publishers(self, topic: str) -> Set[str]:
        """Names of the nodes publishing ``topic``."""
        return {i.node_name for i in self.node.get_publishers_info_by_topic(self._name(topic))}

    def close(self) -> None:
        try:
            self._executor.shutdown(timeout_sec=1.0)
        except Exception:
            pass  # closing down: nothing left to report to
        try:
            self.node.destroy_node()
        finally:
            rclpy.try_shutdown(context=self.context)
            self._thread.join(timeout=5)

    def __enter__(self) -> "GraphWatch":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
