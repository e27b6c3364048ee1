<?xml version="1.0"?>
<!--
  A knife edge (blade) sliding on the plane: it can move along its edge (body x) and turn
  about the vertical axis, but not sideways.  One rigid body, 2 kg, centre of mass on the
  edge's contact point (so D = diag(m, m, I) in q = [x, y, theta]: the small analytic
  cross-check of nhmf.systems "knife-edge").
-->
<robot name="knife_edge">
  <link name="blade">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><box size="0.5 0.02 0.2"/></geometry>
      <material name="blade_steel"><color rgba="0.7 0.7 0.75 1"/></material>
    </visual>
  </link>
</robot>
