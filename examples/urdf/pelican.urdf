<?xml version="1.0"?>
<!--
  The Pelican prototype arm of CICESE: a two-link direct-drive arm in a vertical plane.
  Parameters from R. Kelly, V. Santibáñez and A. Loría, "Control of Robot Manipulators in
  Joint Space" (Springer, 2005), Table 5.1: l1 = l2 = 0.26 m, lc1 = 0.0983 m,
  lc2 = 0.0229 m, m1 = 6.5225 kg, m2 = 2.0458 kg, I1 = 0.1213 kg m^2, I2 = 0.0116 kg m^2
  (about the centres of mass), g = 9.81 m/s^2.

  World frame: z up. The arm moves in the x-z plane and hangs straight down at q = 0, as in
  the book: both joints turn about -y, so a positive angle swings the arm from -z towards +x
  (the book's x = l1 sin q1 + l2 sin(q1 + q2), y = -l1 cos q1 - l2 cos(q1 + q2), y up).
  rnpid-verify measures the task position in (x, z) from the shoulder axis.

  The book gives the inertia about the joint axes only (iyy here); ixx and izz are those of
  slender links and do not enter planar motion. The joint limits are this file's choice
  (the book states none); the torque limits are the book's 150 and 15 N m.
-->
<robot name="pelican">
  <link name="base_link"/>

  <joint name="shoulder" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.6" upper="2.6" effort="150" velocity="6.5"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0 0 -0.0983" rpy="0 0 0"/>
      <mass value="6.5225"/>
      <inertia ixx="0.1213" ixy="0" ixz="0" iyy="0.1213" iyz="0" izz="0.005"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.13" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.26"/></geometry>
    </visual>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 -0.26" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.6" upper="2.6" effort="15" velocity="6.5"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0 0 -0.0229" rpy="0 0 0"/>
      <mass value="2.0458"/>
      <inertia ixx="0.0116" ixy="0" ixz="0" iyy="0.0116" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.13" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.26"/></geometry>
    </visual>
  </link>

  <joint name="tool" type="fixed">
    <parent link="link2"/>
    <child link="end_effector"/>
    <origin xyz="0 0 -0.26" rpy="0 0 0"/>
  </joint>

  <link name="end_effector"/>
</robot>
