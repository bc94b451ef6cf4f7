"""Offline analysis of a recorded run, one module per job: reading the bag (bag), re-evaluating
the closed form at the recorded stamps (reevaluation), the key numbers (key_numbers), the
figures and the GIF (figures) and the report that ties them together (report: ``analyze``).
It may import efw_ros.core, efw_ros.interfaces (topic names, message decoding), the figure
helpers in efw_ros.plotting, rosbags and matplotlib; not rclpy or any ``*_msgs``, not the nodes,
the paper's studies or the CLI. A bag is analysed on a machine without ROS.
"""
