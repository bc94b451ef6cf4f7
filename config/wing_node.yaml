# wing_node parameters (ros2 run efw_ros wing_node --ros-args --params-file config/wing_node.yaml).
# All need a restart (the modal model is built at start).
wing_node:
  ros__parameters:
    wing_config: ""           # wing YAML for the FEM solve; "" = the installed config/rrs_wing.yaml
    modes_file: ""            # or a modal model file: .npz (efw modes --out) or a CalculiX .frd/.dat
    n_modes: 10               # modes kept
    modal_damping: [0.07]     # ζ_r: one value or one per mode
    publish_rate_hz: 100.0    # wing/points and wing/modal_state rate [Hz] (a double)
    frame_id: wing_hinge      # frame of wing/points (REP 103 at the hinge)
    points_qos: reliable      # reliable | sensor_data (best effort)
    segment_topic: servo/segment
    cache_dir: ""             # modal-solve cache; "" = $EFW_CACHE_DIR or ~/.cache/efw_ros
