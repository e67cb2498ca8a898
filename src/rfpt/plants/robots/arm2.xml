<!-- The Slotine-Li benchmark arm (Applied Nonlinear Control, 1991, Example 9.2) with the exact
     parameters of docs/robots.md §3, the same robot as arm2.urdf.  Joint axes along z: the arm
     moves in the horizontal plane, gravity (-z) does not act on it.  Inertias about the centre
     of mass, ixx = iyy = izz/2 (MuJoCo's triangle inequality; no effect in the plane).  Joint
     damping is the viscous friction fv; no contacts.  Link 2's centre of mass at lce (cos delta_e, -sin delta_e) (the textbook's
     delta_e is measured clockwise). -->
<mujoco model="slotine_li_arm">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.00025" integrator="RK4">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="link1" pos="0 0 0">
      <joint name="joint1" type="hinge" axis="0 0 1" damping="0.5"/>
      <inertial pos="0.5 0 0" mass="1" diaginertia="0.06 0.06 0.12"/>
      <geom type="capsule" fromto="0 0 0 1 0 0" size="0.03" mass="0" contype="0" conaffinity="0"/>
      <body name="link2" pos="1 0 0">
        <joint name="joint2" type="hinge" axis="0 0 1" damping="0.5"/>
        <inertial pos="0.5196152422706632 -0.29999999999999993 0" mass="2" diaginertia="0.125 0.125 0.25"/>
        <geom type="capsule" fromto="0 0 0 0.5196152422706632 -0.29999999999999993 0" size="0.03" mass="0" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="joint1" joint="joint1" gear="1"/>
    <motor name="joint2" joint="joint2" gear="1"/>
  </actuator>
</mujoco>
