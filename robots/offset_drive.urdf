<?xml version="1.0"?>
<!--
  nhmf's asymmetric test base: forward is the base +y axis (the wheel axle lies along x,
  as in the paper's trolley), the axle middle Q = (0.05, 0.15) is off the base origin,
  the wheels have different radii (0.07 m left, 0.09 m right) and opposite joint axes,
  and the chassis centre of mass sits 0.1 m behind the axle.
-->
<robot name="offset_drive">
  <link name="chassis">
    <inertial>
      <origin xyz="0.05 0.05 0.1" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.07"/>
    </inertial>
    <visual>
      <origin xyz="0.05 0.1 0.1" rpy="0 0 0"/>
      <geometry><box size="0.45 0.35 0.1"/></geometry>
      <material name="od_green"><color rgba="0.2 0.7 0.3 1"/></material>
    </visual>
  </link>
  <link name="left_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0007" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0004"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.07" length="0.03"/></geometry>
    </collision>
  </link>
  <link name="right_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.0016" ixy="0" ixz="0" iyy="0.0009" iyz="0" izz="0.0009"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.09" length="0.03"/></geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="chassis"/><child link="left_wheel"/>
    <origin xyz="-0.2 0.15 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit effort="3.0" velocity="20"/>
  </joint>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="chassis"/><child link="right_wheel"/>
    <origin xyz="0.3 0.15 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="3.0" velocity="20"/>
  </joint>
</robot>
