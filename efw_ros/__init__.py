"""efw_ros: closed-form structural dynamics of an elastic flapping wing driven by a servo.

The physics core (no ROS import): ``wing_config``, ``fem``, ``modal_model``, ``calculix``,
``servo``, ``response``, ``timeline``, ``kinematics``, ``scenario``, ``paper_solution``,
``sensitivity``. The ROS 2 nodes (``servo_node``, ``wing_node``, ``command_player``) only
translate messages and parameters.
"""
__version__ = "0.1.0"
