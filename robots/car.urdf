<?xml version="1.0"?>
<!--
  A car-like robot: rear-wheel drive, front steering (nhmf.systems "car").
  REP-103: x forward.  base_link sits at the middle of the rear axle; the steering joint
  (a revolute joint about z) at the middle of the front axle, wheelbase 0.5 m
  (= nhmf.systems.CAR_WHEELBASE).  q = [x, y, theta, phi].
  The wheels are massless visual links (their rolling is the constraint, not a coordinate);
  the chassis (10 kg, COM 0.2 m ahead of the rear axle) and the steered front axle
  (1 kg) carry the inertia.
-->
<robot name="car">
  <link name="base_link">
    <inertial>
      <origin xyz="0.2 0 0.1" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0.08" ixy="0" ixz="0" iyy="0.3" iyz="0" izz="0.35"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0.12" rpy="0 0 0"/>
      <geometry><box size="0.75 0.36 0.1"/></geometry>
      <material name="car_red"><color rgba="0.8 0.15 0.15 1"/></material>
    </visual>
  </link>
  <link name="rear_left_wheel">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.04"/></geometry>
      <material name="car_black"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
  </link>
  <link name="rear_right_wheel">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.04"/></geometry>
      <material name="car_black"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
  </link>
  <link name="front_axle">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.012"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.015" length="0.3"/></geometry>
      <material name="car_grey"><color rgba="0.5 0.5 0.5 1"/></material>
    </visual>
  </link>
  <link name="front_left_wheel">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.04"/></geometry>
      <material name="car_black"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
  </link>
  <link name="front_right_wheel">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.04"/></geometry>
      <material name="car_black"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
  </link>
  <joint name="rear_left_mount" type="fixed">
    <parent link="base_link"/><child link="rear_left_wheel"/>
    <origin xyz="0 0.18 0" rpy="0 0 0"/>
  </joint>
  <joint name="rear_right_mount" type="fixed">
    <parent link="base_link"/><child link="rear_right_wheel"/>
    <origin xyz="0 -0.18 0" rpy="0 0 0"/>
  </joint>
  <joint name="steering_joint" type="revolute">
    <parent link="base_link"/><child link="front_axle"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.2" upper="1.2" effort="20" velocity="5"/>
  </joint>
  <joint name="front_left_mount" type="fixed">
    <parent link="front_axle"/><child link="front_left_wheel"/>
    <origin xyz="0 0.18 0" rpy="0 0 0"/>
  </joint>
  <joint name="front_right_mount" type="fixed">
    <parent link="front_axle"/><child link="front_right_wheel"/>
    <origin xyz="0 -0.18 0" rpy="0 0 0"/>
  </joint>
</robot>
