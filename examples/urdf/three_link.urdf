<?xml version="1.0"?>
<!--
  A light three-link planar arm in a vertical plane: l = (0.4, 0.3, 0.2) m,
  m = (1.2, 0.8, 0.4) kg, lc = (0.2, 0.15, 0.1) m, I = (0.016, 0.006, 0.0013) kg m^2 about
  the centres of mass, g = 9.81 m/s^2.

  World frame: z up. The joints turn about -y, so the arm moves in the x-z plane with
  positive angles from +x towards +z, and at q = 0 it lies along +x: it reduces to the
  planar arm with relative angles in the standard convention, zero angle offsets and
  gravity (0, -9.81) in the task frame (x, z). Each link's frame sits at its joint; a
  fixed "flange" link marks the tip. The joint limits are this file's choice.
-->
<robot name="three_link">
  <link name="base_link"/>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5" upper="2.5" effort="40" velocity="3"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.016" iyz="0" izz="0.016"/>
    </inertial>
    <visual>
      <origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.4"/></geometry>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.5" upper="2.5" effort="25" velocity="3"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.006" iyz="0" izz="0.006"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.015" length="0.3"/></geometry>
    </visual>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.5" upper="2.5" effort="10" velocity="3"/>
  </joint>

  <link name="link3">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0013" iyz="0" izz="0.0013"/>
    </inertial>
    <visual>
      <origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.01" length="0.2"/></geometry>
    </visual>
  </link>

  <joint name="flange_joint" type="fixed">
    <parent link="link3"/>
    <child link="flange"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>

  <link name="flange"/>
</robot>
