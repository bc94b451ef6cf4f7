"""The physics core: the wing (wing_config, fem, calculix), its modal model and where a model comes
from (modal_model at the bottom; fem, modal_tables and calculix_results build one; model_sources picks
one), the servo (Eq. 17), the exact closed-form response and its segment timeline, the
kinematics of Eq. 58–62, scenarios, the installed files (resources) and the one error type for
bad input. Everything here is plain numpy/scipy/PyYAML and testable with plain pytest; the nodes,
the analysis, the paper's studies and the CLI all call it. It imports nothing else of efw_ros
(only the package version) and no ROS (rclpy, ament, any ``*_msgs``), no rosbags and no
matplotlib.
"""
