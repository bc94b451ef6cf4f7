"""What the nodes exchange, as plain Python: the topic table (topics) and what each message
carries, with the decoders of received messages (wire). The nodes publish by it, the recorder
records by it and the bag analysis reads by it, so it sits between them and the core. It may
import efw_ros.core only, and nothing of ROS (rclpy, any ``*_msgs``), rosbags or matplotlib.
"""
