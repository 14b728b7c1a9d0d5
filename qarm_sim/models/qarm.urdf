<?xml version="1.0"?>
<!--
  Quanser QArm, URDF with primitive shapes, for robot_state_publisher, RViz and Foxglove.
  The same arm as qarm.xml (the MJCF the twin simulates): joint names as Quanser's driver
  publishes them, origins, axes and limits as in the MJCF, masses and inertias from the
  same table (DP table 1). Every link frame is parallel to the world at home (all joints 0).
  test_visuals.py checks that this file's kinematics give kinematics.forward to 1e-9 m.
  The gripper is one finger on gripper_joint, 0 (open) .. 1 (closed), as gripper_cmd.
-->
<robot name="qarm">
  <material name="dark"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="base"><color rgba="0.2 0.2 0.25 1"/></material>
  <material name="orange"><color rgba="0.85 0.45 0.1 1"/></material>
  <material name="grey"><color rgba="0.3 0.3 0.3 1"/></material>

  <link name="world"/>
  <joint name="world_joint" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.02"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <joint name="base_joint" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96706" upper="2.96706" effort="10.6" velocity="3.14"/>
    <dynamics damping="0.2119" friction="0.0838"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.1001" rpy="0 0 0"/>
      <mass value="0.7906"/>
      <inertia ixx="1.489e-3" ixy="0" ixz="0" iyy="1.489e-3" iyz="0" izz="1.489e-3"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.12"/></geometry>
      <material name="base"/>
    </visual>
  </link>

  <joint name="shoulder_joint" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.14" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.48353" upper="1.48353" effort="21.2" velocity="3.14"/>
    <dynamics damping="0.0457" friction="0.6701"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.034854 0 0.243976" rpy="0 0.1418968 0"/>
      <mass value="0.4591"/>
      <inertia ixx="9.610e-3" ixy="0" ixz="0" iyy="9.610e-3" iyz="0" izz="1.922e-4"/>
    </inertial>
    <visual>
      <origin xyz="0.025 0 0.175" rpy="0 0.1418971 0"/>
      <geometry><cylinder radius="0.025" length="0.3535534"/></geometry>
      <material name="orange"/>
    </visual>
  </link>

  <joint name="arm_joint" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.05 0 0.35" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.65806" upper="1.30900" effort="10.6" velocity="3.14"/>
    <dynamics damping="0.001" friction="0.6156"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.1561 0 0" rpy="0 1.5707963 0"/>
      <mass value="0.269"/>
      <inertia ixx="2.069e-3" ixy="0" ixz="0" iyy="2.069e-3" iyz="0" izz="2.679e-4"/>
    </inertial>
    <visual>
      <origin xyz="0.125 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.022" length="0.25"/></geometry>
      <material name="orange"/>
    </visual>
  </link>

  <joint name="wrist_joint" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.79253" upper="2.79253" effort="4.1" velocity="4.8"/>
    <dynamics damping="0.008" friction="0.0275"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0.0502 0 0" rpy="0 1.5707963 0"/>
      <mass value="0.257"/>
      <inertia ixx="1.120e-3" ixy="0" ixz="0" iyy="1.120e-3" iyz="0" izz="6.528e-4"/>
    </inertial>
    <visual>
      <origin xyz="0.07 0 0" rpy="0 0 0"/>
      <geometry><box size="0.12 0.06 0.06"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="link4"/>
    <child link="tool_link"/>
    <origin xyz="0.15 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool_link"/>

  <joint name="gripper_joint" type="revolute">
    <parent link="link4"/>
    <child link="gripper_finger"/>
    <origin xyz="0.13 0.02 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0" upper="1" effort="1.5" velocity="4.8"/>
  </joint>
  <link name="gripper_finger">
    <!-- nominal: the twin counts the gripper's mass in link4 -->
    <inertial>
      <origin xyz="0.025 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
    <visual>
      <origin xyz="0.025 0 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.008 0.02"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
</robot>
