<?xml version="1.0"?>
<!--
  3-DOF planar arm of the paper "null-space prescribed performance control", Table I.
  Link lengths 1.6, 1.3, 0.7 m; masses 10, 8, 2 kg; Izz = 50 kg m^2 about each link's centre of mass;
  centres of mass at 0.8, 0.65, 0.35 m along each link's x axis. All joints turn about z, so the arm moves
  in the x-y plane of the base frame. Ixx = Iyy = 26 kg m^2 only make each link a physical body (see README.md).
-->
<robot name="planar3">

  <material name="grey">
    <color rgba="0.35 0.35 0.38 1.0"/>
  </material>
  <material name="blue">
    <color rgba="0.15 0.40 0.80 1.0"/>
  </material>
  <material name="orange">
    <color rgba="0.95 0.55 0.10 1.0"/>
  </material>
  <material name="green">
    <color rgba="0.20 0.70 0.30 1.0"/>
  </material>
  <material name="dark">
    <color rgba="0.10 0.10 0.10 1.0"/>
  </material>
  <material name="red">
    <color rgba="0.85 0.10 0.10 1.0"/>
  </material>

  <!-- Fixed base; joint1 sits at its origin. Massless. -->
  <link name="base">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.09" length="0.16"/>
      </geometry>
      <material name="dark"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="5000" velocity="10"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.8 0 0" rpy="0 0 0"/>
      <mass value="10"/>
      <inertia ixx="26" ixy="0" ixz="0" iyy="26" iyz="0" izz="50"/>
    </inertial>
    <visual>
      <origin xyz="0.8 0 0" rpy="0 0 0"/>
      <geometry>
        <box size="1.6 0.12 0.12"/>
      </geometry>
      <material name="blue"/>
    </visual>
    <!-- joint2 -->
    <visual>
      <origin xyz="1.6 0 0" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.09" length="0.16"/>
      </geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.6 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="5000" velocity="10"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.65 0 0" rpy="0 0 0"/>
      <mass value="8"/>
      <inertia ixx="26" ixy="0" ixz="0" iyy="26" iyz="0" izz="50"/>
    </inertial>
    <visual>
      <origin xyz="0.65 0 0" rpy="0 0 0"/>
      <geometry>
        <box size="1.3 0.12 0.12"/>
      </geometry>
      <material name="orange"/>
    </visual>
    <!-- joint3 -->
    <visual>
      <origin xyz="1.3 0 0" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.09" length="0.16"/>
      </geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="1.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="5000" velocity="10"/>
  </joint>

  <link name="link3">
    <inertial>
      <origin xyz="0.35 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="26" ixy="0" ixz="0" iyy="26" iyz="0" izz="50"/>
    </inertial>
    <visual>
      <origin xyz="0.35 0 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.7 0.12 0.12"/>
      </geometry>
      <material name="green"/>
    </visual>
  </link>

  <!-- Tip frame: 0.7 m along link3's x axis. -->
  <joint name="ee_joint" type="fixed">
    <parent link="link3"/>
    <child link="ee"/>
    <origin xyz="0.7 0 0" rpy="0 0 0"/>
  </joint>

  <link name="ee">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
      <material name="red"/>
    </visual>
  </link>

</robot>
