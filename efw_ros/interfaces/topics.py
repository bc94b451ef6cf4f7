"""The efw_ros topics (relative names) and their message types: what the nodes publish and
subscribe, what `efw record` records by default and what `efw analyze` reads (docs/nodes.md).
Every node, the recorder and the analysis take the names from here."""
from typing import Dict

JOINT_STATES = "joint_states"        # servo_node ->: γ, γ̇ of the flap joint
SEGMENT = "servo/segment"            # servo_node ->: one per command (efw_ros.interfaces.wire)
POINTS = "wing/points"               # wing_node ->: the deformed wing (PointCloud2 x, y, z, w)
MODAL_STATE = "wing/modal_state"     # wing_node ->: η_r, η̇_r (JointState mode_1..mode_n)
ANGLE_CMD = "flap_angle_cmd"         # -> servo_node: hold at this flap angle [rad]
SINE_CMD = "flap_sine_cmd"           # -> servo_node: [amplitude_rad, frequency_hz(, offset_rad)]

EFW_TOPICS: Dict[str, str] = {
    JOINT_STATES: "sensor_msgs/msg/JointState",
    SEGMENT: "std_msgs/msg/Float64MultiArray",
    POINTS: "sensor_msgs/msg/PointCloud2",
    MODAL_STATE: "sensor_msgs/msg/JointState",
    ANGLE_CMD: "std_msgs/msg/Float64",
    SINE_CMD: "std_msgs/msg/Float64MultiArray",
}
#: the servo's command topics
COMMAND_TOPICS = (ANGLE_CMD, SINE_CMD)
#: latched topics (reliable + transient-local): late subscribers get the current sample
TRANSIENT_LOCAL_TOPICS = (SEGMENT,)
