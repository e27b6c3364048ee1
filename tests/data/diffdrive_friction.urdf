<?xml version="1.0"?>
<!--
  A small differential-drive base (nhmf's own test robot).

  REP-103 frame: x forward, y left, z up; base_link at the middle of the wheel axle.
  Wheel radius 0.08 m, track 0.40 m (wheel centres at y = +-0.20 m), continuous wheel
  joints with real inertia (0.4 kg each), a chassis whose centre of mass is 0.12 m ahead of
  the axle and 1 cm to the left, and a passive ball caster (fixed, for the inertia only).
  Test fixture of nhmf.friction: robots/diffdrive.urdf with <dynamics> on its wheels
  (different on the two, so that a swapped column shows).
-->
<robot name="diffdrive_friction">
  <link name="base_link">
    <inertial>
      <origin xyz="0.12 0.01 0.10" rpy="0 0 0"/>
      <mass value="6.0"/>
      <inertia ixx="0.09" ixy="0.002" ixz="0.001" iyy="0.12" iyz="0" izz="0.15"/>
    </inertial>
    <visual>
      <origin xyz="0.12 0 0.10" rpy="0 0 0"/>
      <geometry><box size="0.45 0.32 0.12"/></geometry>
      <material name="dd_orange"><color rgba="0.9 0.5 0.1 1"/></material>
    </visual>
    <collision>
      <origin xyz="0.12 0 0.10" rpy="0 0 0"/>
      <geometry><box size="0.45 0.32 0.12"/></geometry>
    </collision>
  </link>
  <link name="wheel_left_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.00067" ixy="0" ixz="0" iyy="0.00128" iyz="0" izz="0.00067"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.08" length="0.03"/></geometry>
      <material name="dd_black"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.08" length="0.03"/></geometry>
    </collision>
  </link>
  <link name="wheel_right_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.00067" ixy="0" ixz="0" iyy="0.00128" iyz="0" izz="0.00067"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.08" length="0.03"/></geometry>
      <material name="dd_black"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.08" length="0.03"/></geometry>
    </collision>
  </link>
  <link name="caster_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.00004" ixy="0" ixz="0" iyy="0.00004" iyz="0" izz="0.00004"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="dd_grey"><color rgba="0.6 0.6 0.6 1"/></material>
    </visual>
    <collision>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>
  <joint name="wheel_left_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_left_link"/>
    <origin xyz="0 0.20 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="5.0" velocity="20.0"/>
    <dynamics damping="0.8" friction="0.3"/>
  </joint>
  <joint name="wheel_right_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_right_link"/>
    <origin xyz="0 -0.20 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="5.0" velocity="20.0"/>
    <dynamics damping="0.5" friction="0.2"/>
  </joint>
  <joint name="caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_link"/>
    <origin xyz="0.30 0 -0.05" rpy="0 0 0"/>
  </joint>
</robot>
