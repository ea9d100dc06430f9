<?xml version="1.0"?>
<!--
  The two-link arm of Section 4 of the paper as link parameters: l1 = l2 = 0.8 m,
  m = (4, 8) kg, lc = (0.4, 0.5) m, I = (0.64, 1.2) kg m^2 about the centres of mass.
  These reproduce the printed M(q) exactly, M11 = 4(0.4)^2 + 0.64 + 8(0.8)^2 = 6.4,
  M12 = 8(0.8)(0.5) = 3.2, M22 = 8(0.5)^2 + 1.2 = 3.2, and with g = 9.8 m/s^2 they give
  g1 = (4(0.4) + 8(0.8)) 9.8 sin q1 = 78.4 sin q1 as printed, but g2 = 8(0.5) 9.8 sin q2 =
  39.2 sin q2, not the printed 4 sin q2 (no planar arm has both; see the README).
  Here q are the URDF's relative joint angles: q1 and q2 - q1 of the paper.

  World frame: z up. The base frame is turned by +90 degrees about y, so that its x axis
  points down: with arm.base_link = "base", the task frame is (base x, base y) = (down,
  horizontal), both links lie along base x at q = 0 (the arm hangs, as in the paper) and
  the arm reduces to the planar arm with zero angle offsets and gravity (9.8, 0). With the
  root "world" as the base, the same arm is measured in (world y, world z) instead.
  The paper gives no joint limits: both joints are continuous.
-->
<robot name="paper_section4">
  <link name="world"/>

  <joint name="mount" type="fixed">
    <parent link="world"/>
    <child link="base"/>
    <origin xyz="0 0 1.0" rpy="0 1.5707963267948966 0"/>
  </joint>

  <link name="base"/>

  <joint name="joint1" type="continuous">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.64" iyz="0" izz="0.64"/>
    </inertial>
  </link>

  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="8"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="1.2" iyz="0" izz="1.2"/>
    </inertial>
  </link>

  <joint name="tool" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tip"/>
</robot>
