"""The efw_ros topics (relative names) and their message types: what the nodes publish and
subscribe, what `efw record` records by default and what `efw analyze` reads (docs/nodes.md).
Every node, the recorder and the analysis take the names from here.

Relative names live in the node's namespace: the pair launch file runs one servo/wing pair in
``left_wing`` and one in ``right_wing``, so their topics are ``/left_wing/wing/points`` etc.
(``namespaced``, ``efw_name``). ``/diagnostics`` is absolute: one topic for every node."""
from typing import Dict, Optional

JOINT_STATES = "joint_states"        # servo_node ->: γ, γ̇ of the flap joint
SEGMENT = "servo/segment"            # servo_node ->: one per command (efw_ros.interfaces.wire)
POINTS = "wing/points"               # wing_node ->: the deformed wing (PointCloud2 x, y, z, w)
MODAL_STATE = "wing/modal_state"     # wing_node ->: η_r, η̇_r (JointState mode_1..mode_n)
HINGE_WRENCH = "wing/hinge_wrench"   # wing_node ->: the hinge's wrench on the wing (WrenchStamped)
MESH = "wing/mesh"                   # wing_node ->: the deformed surface (Marker TRIANGLE_LIST)
ANGLE_CMD = "flap_angle_cmd"         # -> servo_node: hold at this flap angle [rad]
SINE_CMD = "flap_sine_cmd"           # -> servo_node: [amplitude_rad, frequency_hz(, offset_rad)]
JOINT_TRAJECTORY = "joint_trajectory"  # -> servo_node: trajectory_msgs/JointTrajectory of the flap joint
DIAGNOSTICS = "/diagnostics"         # both nodes ->: DiagnosticArray at 1 Hz (absolute name)

EFW_TOPICS: Dict[str, str] = {
    JOINT_STATES: "sensor_msgs/msg/JointState",
    SEGMENT: "std_msgs/msg/Float64MultiArray",
    POINTS: "sensor_msgs/msg/PointCloud2",
    MODAL_STATE: "sensor_msgs/msg/JointState",
    HINGE_WRENCH: "geometry_msgs/msg/WrenchStamped",
    MESH: "visualization_msgs/msg/Marker",
    ANGLE_CMD: "std_msgs/msg/Float64",
    SINE_CMD: "std_msgs/msg/Float64MultiArray",
    JOINT_TRAJECTORY: "trajectory_msgs/msg/JointTrajectory",
}
DIAGNOSTICS_TYPE = "diagnostic_msgs/msg/DiagnosticArray"

#: the servo's command topics
COMMAND_TOPICS = (ANGLE_CMD, SINE_CMD, JOINT_TRAJECTORY)
#: latched topics (reliable + transient-local): late subscribers get the current sample
TRANSIENT_LOCAL_TOPICS = (SEGMENT,)


def namespaced(namespace: str, topic: str) -> str:
    """The fully qualified name of the relative ``topic`` in ``namespace`` ('' or '/' is the root)."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return topic if topic.startswith("/") else f"{ns}/{topic}"


def efw_name(topic: str) -> Optional[str]:
    """The efw_ros topic (an ``EFW_TOPICS`` key) that ``topic`` is in some namespace, or None:
    '/left_wing/wing/points' -> 'wing/points'."""
    fq = "/" + topic.lstrip("/")
    for name in EFW_TOPICS:
        if fq == "/" + name or fq.endswith("/" + name):
            return name
    return None


def topic_namespace(topic: str) -> Optional[str]:
    """The namespace of an efw_ros topic ('/left_wing/wing/points' -> '/left_wing', '/joint_states'
    -> '/'), None for other topics."""
    name = efw_name(topic)
    if name is None:
        return None
    fq = "/" + topic.lstrip("/")
    return fq[:-len(name) - 1] or "/"
