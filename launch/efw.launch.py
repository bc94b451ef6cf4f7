"""Start servo_node and wing_node with the installed parameter files.

    ros2 launch efw_ros efw.launch.py [use_sim_time:=true] [servo_params:=...] [wing_params:=...]
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from launch import LaunchDescription


def generate_launch_description():
    config = os.path.join(get_package_share_directory("efw_ros"), "config")
    use_sim_time = ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)
    servo_params = LaunchConfiguration("servo_params")
    wing_params = LaunchConfiguration("wing_params")
    return LaunchDescription([
        DeclareLaunchArgument("use_sim_time", default_value="false", description="follow /clock"),
        DeclareLaunchArgument("servo_params", default_value=os.path.join(config, "servo_node.yaml"),
                              description="servo_node parameter file"),
        DeclareLaunchArgument("wing_params", default_value=os.path.join(config, "wing_node.yaml"),
                              description="wing_node parameter file"),
        Node(package="efw_ros", executable="servo_node", name="servo_node", output="screen",
             parameters=[servo_params, {"use_sim_time": use_sim_time}]),
        Node(package="efw_ros", executable="wing_node", name="wing_node", output="screen",
             parameters=[wing_params, {"use_sim_time": use_sim_time}]),
    ])
