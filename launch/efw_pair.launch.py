"""Two wings: a servo_node/wing_node pair in the namespace left_wing and one in right_wing.

    ros2 launch efw_ros efw_pair.launch.py [namespace:=NS] [use_sim_time:=true] [servo_params:=...] [wing_params:=...]

Per wing (docs/nodes.md "Two wings"): the servo's joint_name and the wing's joint_name are
left_flap / right_flap (the joints of urdf/efw_wings.urdf), the wing's side is left / right and its
frame_id left_wing_hinge / right_wing_hinge (the URDF's hinge frames). The topics are relative, so
they live under /[NS/]left_wing/ and /[NS/]right_wing/ (e.g. /left_wing/wing/points,
/left_wing/flap_sine_cmd); /diagnostics is shared. Both pairs read the same parameter files (their
`/**/servo_node`, `/**/wing_node` blocks match any namespace; a block named by the full name, e.g.
`/left_wing/wing_node`, applies to one wing only); the per-wing values above come last and win.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from launch import LaunchDescription

#: (side, namespace, joint, frame) of each wing
WINGS = (("left", "left_wing", "left_flap", "left_wing_hinge"),
         ("right", "right_wing", "right_flap", "right_wing_hinge"))


def generate_launch_description():
    config = os.path.join(get_package_share_directory("efw_ros"), "config")
    use_sim_time = ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)
    prefix = LaunchConfiguration("namespace")
    servo_params = LaunchConfiguration("servo_params")
    wing_params = LaunchConfiguration("wing_params")
    actions = [
        DeclareLaunchArgument("namespace", default_value="",
                              description="prefix of the two wings' namespaces (default: none: /left_wing, /right_wing)"),
        DeclareLaunchArgument("use_sim_time", default_value="false", description="follow /clock"),
        DeclareLaunchArgument("servo_params", default_value=os.path.join(config, "servo_node.yaml"),
                              description="parameter file of both servo_node"),
        DeclareLaunchArgument("wing_params", default_value=os.path.join(config, "wing_node.yaml"),
                              description="parameter file of both wing_node"),
    ]
    for side, ns, joint, frame in WINGS:
        namespace = [prefix, "/" + ns]
        actions.append(Node(package="efw_ros", executable="servo_node", name="servo_node", namespace=namespace,
                            output="screen",
                            parameters=[servo_params, {"use_sim_time": use_sim_time, "joint_name": joint}]))
        actions.append(Node(package="efw_ros", executable="wing_node", name="wing_node", namespace=namespace,
                            output="screen",
                            parameters=[wing_params, {"use_sim_time": use_sim_time, "side": side, "frame_id": frame,
                                                      "joint_name": joint}]))
    return LaunchDescription(actions)
