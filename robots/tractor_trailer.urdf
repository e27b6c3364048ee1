<?xml version="1.0"?>
<!--
  A differential-drive tractor towing one trailer (nhmf.systems "tractor-trailer").
  The root is the trailer: trailer_link sits at the middle of the trailer axle (x forward,
  towards the tractor).  The hitch (a revolute joint about z) is 1.0 m ahead
  (= nhmf.systems.TRAILER_HITCH), on the middle of the tractor's wheel axle ("on-axle
  hitching"), so q = [x, y, theta1, beta]: trailer axle position and heading, hitch angle
  beta = theta0 - theta1.  Wheels are massless visual links.
-->
<robot name="tractor_trailer">
  <link name="trailer_link">
    <inertial>
      <origin xyz="0.4 0 0.15" rpy="0 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="0.6" iyz="0" izz="0.7"/>
    </inertial>
    <visual>
      <origin xyz="0.35 0 0.2" rpy="0 0 0"/>
      <geometry><box size="0.9 0.5 0.25"/></geometry>
      <material name="tt_blue"><color rgba="0.2 0.35 0.8 1"/></material>
    </visual>
  </link>
  <link name="trailer_left_wheel">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.1" length="0.05"/></geometry>
      <material name="tt_black"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
  </link>
  <link name="trailer_right_wheel">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.1" length="0.05"/></geometry>
      <material name="tt_black"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
  </link>
  <link name="tractor_link">
    <inertial>
      <origin xyz="0.15 0 0.15" rpy="0 0 0"/>
      <mass value="12.0"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="0.3" iyz="0" izz="0.4"/>
    </inertial>
    <visual>
      <origin xyz="0.2 0 0.2" rpy="0 0 0"/>
      <geometry><box size="0.6 0.45 0.3"/></geometry>
      <material name="tt_yellow"><color rgba="0.95 0.8 0.1 1"/></material>
    </visual>
  </link>
  <link name="tractor_left_wheel">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.1" length="0.05"/></geometry>
      <material name="tt_black"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
  </link>
  <link name="tractor_right_wheel">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.1" length="0.05"/></geometry>
      <material name="tt_black"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
  </link>
  <joint name="trailer_left_mount" type="fixed">
    <parent link="trailer_link"/><child link="trailer_left_wheel"/>
    <origin xyz="0 0.28 0" rpy="0 0 0"/>
  </joint>
  <joint name="trailer_right_mount" type="fixed">
    <parent link="trailer_link"/><child link="trailer_right_wheel"/>
    <origin xyz="0 -0.28 0" rpy="0 0 0"/>
  </joint>
  <joint name="hitch_joint" type="continuous">
    <parent link="trailer_link"/><child link="tractor_link"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="tractor_left_mount" type="fixed">
    <parent link="tractor_link"/><child link="tractor_left_wheel"/>
    <origin xyz="0 0.25 0" rpy="0 0 0"/>
  </joint>
  <joint name="tractor_right_mount" type="fixed">
    <parent link="tractor_link"/><child link="tractor_right_wheel"/>
    <origin xyz="0 -0.25 0" rpy="0 0 0"/>
  </joint>
</robot>
