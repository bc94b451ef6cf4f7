<?xml version="1.0"?>
<!--
  efw_ros: the body and the two rigid wings, for robot_state_publisher (docs/nodes.md "RViz").

  Frames (REP 103: x forward, y left, z up):
  - base_link: the body, on its plane of symmetry.
  - right_wing_hinge, left_wing_hinge: fixed to the body at the hinges, 0.05 m to either side of
    base_link (the half-body width), axes parallel to base_link. They are the frames of each
    wing's wing/points, wing/mesh and wing/hinge_wrench (wing_node frame_id, efw_pair.launch.py);
    their origin is the wing's hinge point (the root leading-edge point, node 0).
  - right_wing, left_wing: the rigid wings, turned by the flap angle γ of the servo's joint_states
    (right_flap, left_flap). At γ = 0 each coincides with its hinge frame.

  Joints: a positive angle moves the rigid link as a positive γ moves the cloud, the downstroke:
  right_flap turns about +x (the right wing lies along -y, its tip goes down), left_flap about -x
  (the left wing lies along +y, its tip goes down). Limits: servo_node's default max_angle, 1.5 rad;
  effort and velocity are nominal (nothing enforces them; the paper's scenario needs 0.94 N·m and
  3.1 rad/s).

  Visual: the undeformed plate, 0.3 m chord x 0.5 m span x 1 mm (config/rrs_wing.yaml), its
  leading edge on the hinge axis: in the hinge frame x from 0 (leading edge) to -0.3 m (trailing
  edge, aft), y from 0 to -0.5 m (right) or +0.5 m (left), the mid-plane at z = 0: where wing/points
  puts the undeformed nodes, (x, y, z) = (-x_aft, -y_span, 0) (right) and (-x_aft, +y_span, 0) (left).
-->
<robot name="efw_wings">
  <material name="rigid_wing">
    <color rgba="0.75 0.75 0.8 0.35"/>
  </material>

  <link name="base_link"/>
  <link name="right_wing_hinge"/>
  <link name="left_wing_hinge"/>

  <joint name="right_wing_hinge_mount" type="fixed">
    <parent link="base_link"/>
    <child link="right_wing_hinge"/>
    <origin xyz="0 -0.05 0" rpy="0 0 0"/>
  </joint>
  <joint name="left_wing_hinge_mount" type="fixed">
    <parent link="base_link"/>
    <child link="left_wing_hinge"/>
    <origin xyz="0 0.05 0" rpy="0 0 0"/>
  </joint>

  <link name="right_wing">
    <visual>
      <origin xyz="-0.15 -0.25 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.3 0.5 0.001"/>
      </geometry>
      <material name="rigid_wing"/>
    </visual>
  </link>
  <link name="left_wing">
    <visual>
      <origin xyz="-0.15 0.25 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.3 0.5 0.001"/>
      </geometry>
      <material name="rigid_wing"/>
    </visual>
  </link>

  <joint name="right_flap" type="revolute">
    <parent link="right_wing_hinge"/>
    <child link="right_wing"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5" upper="1.5" effort="5.0" velocity="20.0"/>
  </joint>
  <joint name="left_flap" type="revolute">
    <parent link="left_wing_hinge"/>
    <child link="left_wing"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-1.5" upper="1.5" effort="5.0" velocity="20.0"/>
  </joint>
</robot>
