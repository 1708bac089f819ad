<?xml version="1.0"?>
<!--
  The paper's planar 3R arm (Section II, Table 1) as a URDF:
  masses m = [1.2, 1.5, 3.0] kg, lengths a = [0.5, 0.4, 0.3] m, moments of inertia about the
  centre of mass I = [43.33e-3, 25.08e-3, 32.67e-3] kg m^2, centre of mass at the middle of
  each link. Every link lies along its own +x; every joint turns about -y, which rotates +x
  toward +z, so that with gravity along -z the joint angles are measured from the horizontal
  and G1 is proportional to +cos q1, as in src/model/robot.rs's closed form. Only iyy enters
  the planar motion; ixx and izz are set to the same value. "tool" is a massless frame at the
  tip of link 3 (where the closed form puts its payload).
-->
<robot name="paper_arm">
  <link name="base"/>

  <joint name="joint1" type="continuous">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="1000" velocity="100"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.04333" ixy="0" ixz="0" iyy="0.04333" iyz="0" izz="0.04333"/>
    </inertial>
  </link>

  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="1000" velocity="100"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.02508" ixy="0" ixz="0" iyy="0.02508" iyz="0" izz="0.02508"/>
    </inertial>
  </link>

  <joint name="joint3" type="continuous">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="1000" velocity="100"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.03267" ixy="0" ixz="0" iyy="0.03267" iyz="0" izz="0.03267"/>
    </inertial>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="link3"/>
    <child link="tool"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
