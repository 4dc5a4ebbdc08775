<mujoco model="mountain_car">
  <!-- A car on a one-dimensional hill track, z = A sin(3x) with A = 0.25 m, x in [-1.2, 0.6].
       The car translates on two slide joints (x, z). A Scotch-yoke linkage keeps it on the track:
       a crank turning at phi = 3x (a joint equality) carries a pin at radius A, which a follower
       sliding in a horizontal slot of the car must meet (a connect equality), so z = A sin(3x)
       exactly, and MuJoCo's gravity pulls the car along the track. Crank and follower weigh
       next to nothing next to the car. Friction is viscous damping on both slides, set by the
       task from its `friction` kwarg. The joint limit at x = -1.2 is the inelastic wall. -->
  <include file="common/skybox.xml"/>
  <include file="common/visual.xml"/>
  <include file="common/materials.xml"/>

  <option timestep="0.005" integrator="Euler">
    <flag contact="disable" energy="enable"/>
  </option>

  <default>
    <geom contype="0" conaffinity="0"/>
    <joint limited="false" damping="0" armature="0"/>
  </default>

  <worldbody>
    <light name="light" pos="0 -1 3" dir="0 0.3 -1"/>
    <geom name="floor" type="plane" pos="0 0 -0.4" size="3 3 .2" material="grid"/>
    <camera name="fixed" pos="-0.3 -2.6 0.1" xyaxes="1 0 0 0 0 1" fovy="45"/>
      <geom name="track0" type="capsule" fromto="-1.2000 0 0.0606 -1.1600 0 0.0330" size="0.012" material="track"/>
      <geom name="track1" type="capsule" fromto="-1.1600 0 0.0330 -1.1200 0 0.0042" size="0.012" material="track"/>
      <geom name="track2" type="capsule" fromto="-1.1200 0 0.0042 -1.0800 0 -0.0254" size="0.012" material="track"/>
      <geom name="track3" type="capsule" fromto="-1.0800 0 -0.0254 -1.0400 0 -0.0554" size="0.012" material="track"/>
      <geom name="track4" type="capsule" fromto="-1.0400 0 -0.0554 -1.0000 0 -0.0853" size="0.012" material="track"/>
      <geom name="track5" type="capsule" fromto="-1.0000 0 -0.0853 -0.9600 0 -0.1147" size="0.012" material="track"/>
      <geom name="track6" type="capsule" fromto="-0.9600 0 -0.1147 -0.9200 0 -0.1431" size="0.012" material="track"/>
      <geom name="track7" type="capsule" fromto="-0.9200 0 -0.1431 -0.8800 0 -0.1702" size="0.012" material="track"/>
      <geom name="track8" type="capsule" fromto="-0.8800 0 -0.1702 -0.8400 0 -0.1956" size="0.012" material="track"/>
      <geom name="track9" type="capsule" fromto="-0.8400 0 -0.1956 -0.8000 0 -0.2189" size="0.012" material="track"/>
      <geom name="track10" type="capsule" fromto="-0.8000 0 -0.2189 -0.7600 0 -0.2397" size="0.012" material="track"/>
      <geom name="track11" type="capsule" fromto="-0.7600 0 -0.2397 -0.7200 0 -0.2578" size="0.012" material="track"/>
      <geom name="track12" type="capsule" fromto="-0.7200 0 -0.2578 -0.6800 0 -0.2730" size="0.012" material="track"/>
      <geom name="track13" type="capsule" fromto="-0.6800 0 -0.2730 -0.6400 0 -0.2849" size="0.012" material="track"/>
      <geom name="track14" type="capsule" fromto="-0.6400 0 -0.2849 -0.6000 0 -0.2935" size="0.012" material="track"/>
      <geom name="track15" type="capsule" fromto="-0.6000 0 -0.2935 -0.5600 0 -0.2985" size="0.012" material="track"/>
      <geom name="track16" type="capsule" fromto="-0.5600 0 -0.2985 -0.5200 0 -0.3000" size="0.012" material="track"/>
      <geom name="track17" type="capsule" fromto="-0.5200 0 -0.3000 -0.4800 0 -0.2979" size="0.012" material="track"/>
      <geom name="track18" type="capsule" fromto="-0.4800 0 -0.2979 -0.4400 0 -0.2922" size="0.012" material="track"/>
      <geom name="track19" type="capsule" fromto="-0.4400 0 -0.2922 -0.4000 0 -0.2830" size="0.012" material="track"/>
      <geom name="track20" type="capsule" fromto="-0.4000 0 -0.2830 -0.3600 0 -0.2705" size="0.012" material="track"/>
      <geom name="track21" type="capsule" fromto="-0.3600 0 -0.2705 -0.3200 0 -0.2548" size="0.012" material="track"/>
      <geom name="track22" type="capsule" fromto="-0.3200 0 -0.2548 -0.2800 0 -0.2362" size="0.012" material="track"/>
      <geom name="track23" type="capsule" fromto="-0.2800 0 -0.2362 -0.2400 0 -0.2148" size="0.012" material="track"/>
      <geom name="track24" type="capsule" fromto="-0.2400 0 -0.2148 -0.2000 0 -0.1912" size="0.012" material="track"/>
      <geom name="track25" type="capsule" fromto="-0.2000 0 -0.1912 -0.1600 0 -0.1654" size="0.012" material="track"/>
      <geom name="track26" type="capsule" fromto="-0.1600 0 -0.1654 -0.1200 0 -0.1381" size="0.012" material="track"/>
      <geom name="track27" type="capsule" fromto="-0.1200 0 -0.1381 -0.0800 0 -0.1094" size="0.012" material="track"/>
      <geom name="track28" type="capsule" fromto="-0.0800 0 -0.1094 -0.0400 0 -0.0799" size="0.012" material="track"/>
      <geom name="track29" type="capsule" fromto="-0.0400 0 -0.0799 -0.0000 0 -0.0500" size="0.012" material="track"/>
      <geom name="track30" type="capsule" fromto="-0.0000 0 -0.0500 0.0400 0 -0.0201" size="0.012" material="track"/>
      <geom name="track31" type="capsule" fromto="0.0400 0 -0.0201 0.0800 0 0.0094" size="0.012" material="track"/>
      <geom name="track32" type="capsule" fromto="0.0800 0 0.0094 0.1200 0 0.0381" size="0.012" material="track"/>
      <geom name="track33" type="capsule" fromto="0.1200 0 0.0381 0.1600 0 0.0654" size="0.012" material="track"/>
      <geom name="track34" type="capsule" fromto="0.1600 0 0.0654 0.2000 0 0.0912" size="0.012" material="track"/>
      <geom name="track35" type="capsule" fromto="0.2000 0 0.0912 0.2400 0 0.1148" size="0.012" material="track"/>
      <geom name="track36" type="capsule" fromto="0.2400 0 0.1148 0.2800 0 0.1362" size="0.012" material="track"/>
      <geom name="track37" type="capsule" fromto="0.2800 0 0.1362 0.3200 0 0.1548" size="0.012" material="track"/>
      <geom name="track38" type="capsule" fromto="0.3200 0 0.1548 0.3600 0 0.1705" size="0.012" material="track"/>
      <geom name="track39" type="capsule" fromto="0.3600 0 0.1705 0.4000 0 0.1830" size="0.012" material="track"/>
      <geom name="track40" type="capsule" fromto="0.4000 0 0.1830 0.4400 0 0.1922" size="0.012" material="track"/>
      <geom name="track41" type="capsule" fromto="0.4400 0 0.1922 0.4800 0 0.1979" size="0.012" material="track"/>
      <geom name="track42" type="capsule" fromto="0.4800 0 0.1979 0.5200 0 0.2000" size="0.012" material="track"/>
      <geom name="track43" type="capsule" fromto="0.5200 0 0.2000 0.5600 0 0.1985" size="0.012" material="track"/>
      <geom name="track44" type="capsule" fromto="0.5600 0 0.1985 0.6000 0 0.1935" size="0.012" material="track"/>
    <geom name="goal_post" type="cylinder" fromto="0.5 0 0.25 0.5 0 0.45" size="0.008" material="goal"/>
    <geom name="goal_flag" type="box" pos="0.54 0 0.42" size="0.04 0.002 0.025" material="goal"/>
    <geom name="wall" type="box" pos="-1.24 0 -0.1" size="0.02 0.08 0.15" material="decoration"/>

    <body name="carriage">
      <joint name="x" type="slide" axis="1 0 0" limited="true" range="-1.2 0.6"
             solreflimit="0.01 4" solimplimit="0.95 0.99 0.001"/>
      <inertial pos="0 0 0" mass="1e-3" diaginertia="1e-4 1e-4 1e-4"/>
      <body name="car">
        <joint name="z" type="slide" axis="0 0 1"/>
        <camera name="follow" mode="trackcom" pos="0 -1.2 0.2" xyaxes="1 0 0 0 0.2 1"/>
        <geom name="body" type="box" pos="0 0 0.035" size="0.07 0.03 0.025" mass="1" material="self"/>
        <geom name="cabin" type="box" pos="-0.01 0 0.07" size="0.035 0.025 0.015" mass="0" material="self_alt"/>
        <geom name="wheel_rear" type="cylinder" pos="-0.045 -0.032 0.01" zaxis="0 1 0" size="0.02 0.006"
              mass="0" material="tyre"/>
        <geom name="wheel_front" type="cylinder" pos="0.045 -0.032 0.01" zaxis="0 1 0" size="0.02 0.006"
              mass="0" material="tyre"/>
        <body name="follower" pos="0.25 0.3 0">
          <joint name="slot" type="slide" axis="1 0 0"/>
          <inertial pos="0 0 0" mass="1e-3" diaginertia="1e-4 1e-4 1e-4"/>
        </body>
      </body>
    </body>

    <body name="crank" pos="0 0.3 0">
      <joint name="crank" type="hinge" axis="0 -1 0"/>
      <inertial pos="0 0 0" mass="1e-3" diaginertia="1e-4 1e-4 1e-4"/>
      <body name="pin" pos="0.25 0 0"/>
    </body>
  </worldbody>

  <equality>
    <joint name="crank_turns_with_x" joint1="crank" joint2="x" polycoef="0 3 0 0 0"
           solref="0.01 1" solimp="0.99 0.999 0.001"/>
    <connect name="pin_in_slot" body1="pin" body2="follower" anchor="0 0 0"
             solref="0.01 1" solimp="0.99 0.999 0.001"/>
  </equality>

  <actuator>
    <motor name="engine" joint="x" gear="2.5" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>

  <sensor>
    <jointpos name="position" joint="x"/>
    <jointvel name="velocity" joint="x"/>
  </sensor>
</mujoco>
