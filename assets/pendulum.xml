<mujoco model="pendulum">
  <!-- A pole on a hinge, theta = 0 upright, theta > 0 leaning towards +x. A 1 kg ball at 0.5 m
       carries the mass, so the gravity torque is m g l sin(theta) with m g l = 4.905 N m; the motor
       gives at most 0.98 N m (0.2 m g l), so a swing-up takes several swings. The hinge damping
       drains the energy of a neutral pendulum within a few dozen seconds. -->
  <include file="common/skybox.xml"/>
  <include file="common/visual.xml"/>
  <include file="common/materials.xml"/>

  <option timestep="0.01" integrator="Euler">
    <flag contact="disable" energy="enable"/>
  </option>

  <default>
    <geom contype="0" conaffinity="0"/>
  </default>

  <worldbody>
    <light name="light" pos="0 -1 3" dir="0 0.3 -1"/>
    <geom name="floor" type="plane" pos="0 0 -0.75" size="2 2 .2" material="grid"/>
    <camera name="fixed" pos="0 -2.2 0" xyaxes="1 0 0 0 0 1" fovy="45"/>
    <geom name="mount" type="cylinder" fromto="0 0.04 -0.75 0 0.04 0" size="0.02" material="decoration"/>
    <geom name="up_marker" type="box" pos="0 0.06 0.62" size="0.01 0.001 0.03" material="goal"/>
    <body name="pole">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.05"/>
      <camera name="follow" mode="track" pos="0 -1.4 0" xyaxes="1 0 0 0 0 1"/>
      <geom name="pole" type="capsule" fromto="0 0 0 0 0 0.5" size="0.015" mass="0" material="self"/>
      <geom name="bob" type="sphere" pos="0 0 0.5" size="0.05" mass="1" material="effector"/>
      <site name="tip" pos="0 0 0.5" size="0.01"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="torque" joint="hinge" gear="0.981" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>

  <sensor>
    <framezaxis name="pole_axis" objtype="body" objname="pole"/>
    <jointvel name="angular_velocity" joint="hinge"/>
    <jointpos name="angle" joint="hinge"/>
  </sensor>
</mujoco>
