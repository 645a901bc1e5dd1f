<?xml version="1.0"?>
<!--
planar2: the horizontal two-link arm of Arai, Tanie, Tachi (1994), Fig. 2.
The paper does not print the arm's numbers; these are pathtrack's choice:
link 1: 0.3 m, 1.0 kg; link 2: 0.3 m, 0.5 kg; each centre of mass at mid-link,
inertia of a thin rod (m L^2 / 12 about the centre of mass, about y and z).
Joints revolute about z (the arm moves in the horizontal xy plane, so gravity
along -z loads no joint). Effort limits 2 and 1 N m, as in the paper.
The tool frame "tool" sits at the end of link 2.
-->
<robot name="planar2">
  <material name="base_grey"><color rgba="0.35 0.35 0.35 1"/></material>
  <material name="link1_color"><color rgba="0.20 0.45 0.80 1"/></material>
  <material name="link2_color"><color rgba="0.90 0.55 0.15 1"/></material>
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
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="2" velocity="50"/>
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
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1" velocity="50"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.00375" iyz="0" izz="0.00375"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.012" length="0.3"/></geometry>
      <material name="link2_color"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.03"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>
</robot>
