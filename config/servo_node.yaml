# servo_node parameters (ros2 run efw_ros servo_node --ros-args --params-file config/servo_node.yaml).
# Live: zeta_c, omega_c, max_angle, max_frequency_hz, max_trajectory_points, trajectory_lead_ms (ros2 param set);
# the others need a restart.
/**/servo_node:       # any namespace (efw_pair.launch.py puts one in each wing's)
  ros__parameters:
    zeta_c: 0.5             # servo damping ratio ζ_c (Eq. 17) [-], in [0, 10]
    omega_c: 6.0            # servo natural frequency ω_c (Eq. 17) [rad/s]
    initial_angle: 0.0      # flap angle held at rest at start [rad]
    joint_name: flap        # JointState name
    publish_rate_hz: 200.0  # joint_states rate [Hz] (a double: write 200.0)
    max_angle: 1.5          # commands with |angle| (or |offset| + amplitude) above this are rejected [rad]
    max_frequency_hz: 20.0  # sine commands faster than this are rejected [Hz]
    max_trajectory_points: 1000  # joint_trajectory messages with more points are rejected, in [1, 1000]
    trajectory_lead_ms: 0.0      # a trajectory's later pieces are published at least this long before they start
                                 # (at most one joint_states period more) [ms], in [0, 60000]
