<?xml version="1.0"?>
<!-- The Slotine-Li benchmark arm (Applied Nonlinear Control, 1991, Example 9.2) with the exact
     parameters of docs/robots.md §3: two links in the horizontal plane, joint axes along z so
     that gravity (-z) does not act in the plane.  Inertias about the centre of mass; ixx = iyy
     = izz/2 keeps MuJoCo's triangle inequality and does not change the planar dynamics.  The centre of mass of link 2 sits at
     lce (cos delta_e, -sin delta_e): the textbook's delta_e is measured clockwise, which gives
     its H12 = a2 + a3 cos q2 + a4 sin q2. -->
<robot name="slotine_li_arm">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.06" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.12"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.5196152422706632 -0.29999999999999993 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.125" ixy="0" ixz="0" iyy="0.125" iyz="0" izz="0.25"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000" velocity="100"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000" velocity="100"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
</robot>
