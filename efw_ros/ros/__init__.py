"""The ROS 2 glue: the nodes (servo_node, wing_node, command_player), the recorder behind
``efw record``, and what they share: rclpy messages built from core values (messages), declared
parameters (parameters), QoS profiles (qos), the publication grid (publication) and the clean
start and exit (runner). A node holds a core object and translates: parameters in, messages
out, no physics. It may import efw_ros.core and efw_ros.interfaces (topic names, what messages
carry); not the analysis, the paper's studies, the CLI or matplotlib.
"""
