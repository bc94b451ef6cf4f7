"""The efw_ros topics (relative names) and their message types: what the nodes publish and
subscribe, what `efw record` records by default and what `efw analyze` reads (docs/nodes.md)."""
from typing import Dict

EFW_TOPICS: Dict[str, str] = {
    "joint_states": "sensor_msgs/msg/JointState",
    "servo/segment": "std_msgs/msg/Float64MultiArray",
    "wing/points": "sensor_msgs/msg/PointCloud2",
    "wing/modal_state": "sensor_msgs/msg/JointState",
    "flap_angle_cmd": "std_msgs/msg/Float64",
    "flap_sine_cmd": "std_msgs/msg/Float64MultiArray",
}
#: latched topics (reliable + transient-local): late subscribers get the current sample
TRANSIENT_LOCAL_TOPICS = ("servo/segment",)
