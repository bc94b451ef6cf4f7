"""The QoS profiles of the efw_ros topics: ``servo/segment`` (reliable, transient-local, a deep
history) on both sides, the periodic outputs (reliable, or best-effort sensor data), the mesh and
``/diagnostics``."""
from __future__ import annotations

from rclpy.event_handler import PublisherEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

from ..core.errors import InputError

#: keep-last depth of the servo/segment writer: a reader lagging by fewer segments loses none
#: (with depth 1 a reader that has not acknowledged a segment before the next one, 1 ms later
#: at 1 kHz commands, lost it); a late joiner receives the last SEGMENT_HISTORY segments
SEGMENT_HISTORY = 1000


def segment_qos() -> QoSProfile:
    """``servo/segment``: reliable, transient-local, keep last ``SEGMENT_HISTORY`` (late
    subscribers get the recent segments, the one in force last)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SEGMENT_HISTORY, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def segment_subscription_qos(depth: int = 50) -> QoSProfile:
    """Subscriber side of ``servo/segment``: compatible with ``segment_qos``, with a deeper
    reader queue so a burst of segments waits instead of being overwritten."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def output_qos(kind: str = "reliable") -> QoSProfile:
    """Periodic outputs: 'reliable' (reliable, volatile, keep last 100: a subscriber that lags
    for up to 100 samples loses none) or 'sensor_data' (best effort, keep last 5: rclpy's
    qos_profile_sensor_data)."""
    if kind == "reliable":
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    if kind == "sensor_data":
        return qos_profile_sensor_data
    raise InputError("points_qos", f"expected 'reliable' or 'sensor_data', got {kind!r}")


def sample_subscription_qos(depth: int = 1000) -> QoSProfile:
    """Subscriber side of measured samples (wing_node's ``joint_states``): reliable, volatile,
    keep last ``depth`` (a reliable publisher's burst waits; a best-effort publisher, e.g. a
    driver with ``sensor_data``, does not match)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


#: keep-last depth of ``wing/mesh``: a lagging viewer gets the newest surfaces (~90 kB each)
MESH_DEPTH = 5


def mesh_qos(kind: str = "reliable") -> QoSProfile:
    """``wing/mesh``: ``points_qos``'s reliability ('reliable' or 'sensor_data' = best effort),
    volatile, keep last ``MESH_DEPTH``."""
    base = output_qos(kind)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=MESH_DEPTH, reliability=base.reliability,
                      durability=DurabilityPolicy.VOLATILE)


def diagnostics_qos() -> QoSProfile:
    """``/diagnostics``: reliable, volatile, keep last 10 (as diagnostic_updater publishes)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def create_output_publisher(node, msg_type, topic: str, qos: QoSProfile):
    """A publisher of the nodes' outputs, without rclpy's default QoS-event handlers.

    rclpy gives every publisher two (incompatible QoS, incompatible type), each a waitable that
    its executor adds to the wait set and checks at every wake-up: ten of them cost a node
    publishing at 100 Hz ~3 % of a core, about as much as everything else it does beyond the
    publications (docs/nodes.md, Performance). Nothing is lost: the subscriber of an
    incompatible pair gets the same event (rclpy, rclcpp and RViz log it there). The nodes'
    subscriptions keep theirs (a servo/segment or command publisher that cannot match is
    reported by the node it would drive)."""
    return node.create_publisher(msg_type, topic, qos, event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
