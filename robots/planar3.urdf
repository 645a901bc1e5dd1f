<?xml version="1.0"?>
<!--
planar3: a three-link horizontal arm, pathtrack's square n = 3 case for the
operational space (x, y, phi). Links of 0.3, 0.25, 0.15 m with masses 1.0, 0.6,
0.3 kg; centres of mass at mid-link, thin-rod inertia (m L^2 / 12).
Joints revolute about z; effort limits 3, 1.5, 0.5 N m.
The tool frame "tool" sits at the end of link 3.
-->
<robot name="planar3">
  <material name="base_grey"><color rgba="0.35 0.35 0.35 1"/></material>
  <material name="link1_color"><color rgba="0.20 0.45 0.80 1"/></material>
  <material name="link2_color"><color rgba="0.90 0.55 0.15 1"/></material>
  <material name="link3_color"><color rgba="0.30 0.70 0.35 1"/></material>
  <link name="base_link">
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.04"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="3" velocity="50"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.0075" iyz="0" izz="0.0075"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.012" length="0.3"/></geometry>
      <material name="link1_color"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.03"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1.5" velocity="50"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.125 0 0" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.003125" iyz="0" izz="0.003125"/>
    </inertial>
    <visual>
      <origin xyz="0.125 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.012" length="0.25"/></geometry>
      <material name="link2_color"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.03"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="0.5" velocity="50"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.075 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.0005625" iyz="0" izz="0.0005625"/>
    </inertial>
    <visual>
      <origin xyz="0.075 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.012" length="0.15"/></geometry>
      <material name="link3_color"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.03"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link3"/>
    <child link="tool"/>
    <origin xyz="0.15 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>
</robot>
