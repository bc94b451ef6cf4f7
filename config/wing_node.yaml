# wing_node parameters (ros2 run efw_ros wing_node --ros-args --params-file config/wing_node.yaml).
# All need a restart (the modal model is built at start).
/**/wing_node:        # any namespace (efw_pair.launch.py puts one in each wing's)
  ros__parameters:
    wing_config: ""           # wing YAML for the FEM solve; "" = the installed config/rrs_wing.yaml
    modes_file: ""            # or a modal model file: .npz (efw modes --out) or a CalculiX .frd/.dat
    n_modes: 10               # modes kept
    modal_damping: [0.07]     # ζ_r: one value or one per mode
    publish_rate_hz: 100.0    # wing/points, wing/modal_state and wing/hinge_wrench rate [Hz] (a double)
    frame_id: wing_hinge      # frame of wing/points, wing/mesh, wing/hinge_wrench (REP 103 at the hinge)
    side: right               # right (the model's wing, along -y) | left (its mirror image, along +y)
    joint_name: flap          # the servo's flap joint (the diagnostics' hardware_id)
    mesh_rate_hz: 20.0        # wing/mesh rate [Hz] (every k-th sample, k = round(publish_rate_hz / this)); 0: off
    mesh_color_range_m: 0.0   # |w| at the ends of the mesh's colour map [m]; 0: 10 % of the span
    points_qos: reliable      # reliable | sensor_data (best effort); wing/mesh follows it
    input: segments           # segments (servo_node's servo/segment) | joint_states (a measured flap angle, entry joint_name)
    max_sample_gap_s: 0.1     # input joint_states: a longer gap between samples restarts the modes at rest [s]
    segment_topic: servo/segment
    publish_delay_ms: 5.0     # a sample stamped t is evaluated at t + this [ms]: segments arriving within it are in it
    cache_dir: ""             # modal-solve cache; "" = $EFW_CACHE_DIR or ~/.cache/efw_ros
