<?xml version="1.0" encoding="utf-8"?>
<!-- The two-link arm of Rodriguez and Yu (2012), Section 4, before its change at t_change: links
     of m = 1.53 kg, l = 0.365 m as solid cylinders of radius 0.1 m along x (centre of mass at
     l/2), viscous friction v = 0.4 N.m.s/rad and Coulomb friction k = 0.8 N.m. The arm moves in
     the vertical x-z plane: the joints turn about -y, so a positive angle lifts the link from
     the horizontal, as the paper's theta1 (gravity along -z here, -y in the paper). The same
     robot as the hand-written TwoLinkRobot.fmu. Written for this project (MIT). -->
<robot name="two_link">
  <link name="base"/>
  <joint name="joint1" type="continuous">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="50.0" velocity="10.0"/>
    <dynamics damping="0.4" friction="0.8"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.1825 0 0" rpy="0 0 0"/>
      <mass value="1.53"/>
      <inertia ixx="0.007650000000000001" ixy="0" ixz="0" iyy="0.020811187499999998" iyz="0" izz="0.020811187499999998"/>
    </inertial>
  </link>
  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.365 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="50.0" velocity="10.0"/>
    <dynamics damping="0.4" friction="0.8"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.1825 0 0" rpy="0 0 0"/>
      <mass value="1.53"/>
      <inertia ixx="0.007650000000000001" ixy="0" ixz="0" iyy="0.020811187499999998" iyz="0" izz="0.020811187499999998"/>
    </inertial>
  </link>
</robot>
