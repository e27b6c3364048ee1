<?xml version="1.0"?>
<!--
  The rigid trolley of Oya, Su & Katoh (2003), Sec. IV, Fig. 2 (from Campion et al.).

  Frame: the base frame sits at the reference point Q, the middle of the wheel axle.
  The paper's convention (eqs. (33)-(35)) makes the body +y axis the forward direction and
  puts the axle along body x: the no-slip constraint is  x' cos(theta) + y' sin(theta) = 0.
  (This is not ROS REP-103's x-forward; nhmf.constraints knows it.)

  m = 0.5 kg at Q, I_o = 0.5 kg m^2 about the vertical axis through Q, wheel radius P = 1 m,
  half axle length L = 1 m.  The wheels are massless and have no joints: they are fixed,
  inertia-free links that only carry the geometry (radius, axle), so the loaded model is
  exactly eq. (33):  D = diag(m, m, I_o), C = 0, G = 0 in q = [x, y, theta].
  ixx and iyy do not enter planar motion; they are set to make the inertia physical.
-->
<robot name="trolley">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.25" ixy="0" ixz="0" iyy="0.25" iyz="0" izz="0.5"/>
    </inertial>
    <visual>
      <origin xyz="0 0.6 0" rpy="0 0 0"/>
      <geometry><box size="1.6 1.6 0.3"/></geometry>
      <material name="trolley_blue"><color rgba="0.2 0.4 0.8 1"/></material>
    </visual>
  </link>
  <link name="wheel_1_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="1.0" length="0.15"/></geometry>
      <material name="wheel_grey"><color rgba="0.2 0.2 0.2 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="1.0" length="0.15"/></geometry>
    </collision>
  </link>
  <link name="wheel_2_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="1.0" length="0.15"/></geometry>
      <material name="wheel_grey"><color rgba="0.2 0.2 0.2 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="1.0" length="0.15"/></geometry>
    </collision>
  </link>
  <!-- wheel 1 (torque tau_1) at +L along the axle, wheel 2 (tau_2) at -L: eq. (33) -->
  <joint name="wheel_1_mount" type="fixed">
    <parent link="base_link"/>
    <child link="wheel_1_link"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="wheel_2_mount" type="fixed">
    <parent link="base_link"/>
    <child link="wheel_2_link"/>
    <origin xyz="-1.0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
