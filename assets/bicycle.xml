<mujoco model="bicycle">
  <!-- The benchmark bicycle of Meijaard, Papadopoulos, Ruina & Schwab (2007), in MuJoCo's frame:
       x forward, y left, z up (the paper's frame has y right and z down, so its products of
       inertia Ixz change sign here). At the reference pose the rear contact is at the origin,
       the front contact at x = 1.02 m (wheelbase), and the steer axis, tilted back pi/10 from
       vertical, meets the ground at x = 1.10 m (trail 0.08 m).

       Bodies: rear frame with rider (85 kg, centre of mass (0.3, 0, 0.9) m) on a free joint; the
       rider is 60 kg of those 85 kg, on a lateral slide at the rear frame's centre of mass, with
       the same inertia per kilogram as the rest of the rear frame, so that centred the two add up
       to the benchmark's rear frame exactly. Front frame (fork and handlebar, 4 kg) on the steer
       hinge; two wheels on spin hinges. The joint axes point so that positive lean, steer, rider
       displacement and handlebar torque are all to the right, as in the benchmark.

       Contact: only the tyres touch the ground. Each tyre is a thin ellipsoid, close to the knife
       edge of the benchmark's wheels, rolling through frictional contact (elliptic cone). The
       floor and the tyres share one solref, at twice the timestep: MuJoCo averages the two geoms'
       solref, and a softer floor would let the tyres creep sideways like a real tyre, which the
       benchmark's rolling constraint does not. -->
  <include file="common/skybox.xml"/>
  <include file="common/visual.xml"/>
  <include file="common/materials.xml"/>

  <option timestep="0.005" integrator="implicitfast" cone="elliptic" impratio="10"
          solver="Newton" iterations="20" tolerance="1e-10"/>

  <statistic center="0.5 0 0.7" extent="2"/>

  <visual>
    <map zfar="400"/>
  </visual>

  <default>
    <geom contype="0" conaffinity="0" material="self"/>
    <default class="ground">
      <geom solref="0.01 1" solimp="0.95 0.99 0.001"/>
      <default class="tyre">
        <geom type="ellipsoid" contype="1" condim="3" friction="1.5 0 0" material="tyre"/>
      </default>
    </default>
    <default class="spoke">
      <geom type="box" material="decoration"/>
    </default>
    <default class="limb">
      <geom type="capsule" size="0.05" material="self_alt"/>
    </default>
  </default>

  <worldbody>
    <geom name="floor" class="ground" type="plane" size="0 0 0.05" material="grid"
          conaffinity="1"/>

    <body name="rear_frame">
      <freejoint name="bicycle"/>
      <!-- 25 of the 85 kg; the rider below carries the other 60 kg. -->
      <inertial pos="0.3 0 0.9" mass="25"
                fullinertia="2.705882 3.235294 0.823529 0 -0.705882 0"/>
      <light name="sun" mode="trackcom" directional="true" pos="0 0 6" dir="0.3 0.4 -1"/>
      <camera name="side" mode="trackcom" pos="0.5 -4.5 1.2" xyaxes="1 0 0 0 0.2 1"/>
      <camera name="chase" mode="targetbodycom" target="rear_frame" pos="-4 -1.2 2"/>
      <camera name="rider" pos="-0.4 0 2.2" xyaxes="0 -1 0 0.423 0 0.906"/>
      <site name="rear_hub" pos="0 0 0.3" size="0.01"/>
      <geom name="chainstay_left" type="capsule" fromto="0 0.04 0.3 0.4 0.01 0.27" size="0.012"/>
      <geom name="chainstay_right" type="capsule" fromto="0 -0.04 0.3 0.4 -0.01 0.27" size="0.012"/>
      <geom name="seatstay_left" type="capsule" fromto="0 0.04 0.3 0.23 0.01 0.82" size="0.01"/>
      <geom name="seatstay_right" type="capsule" fromto="0 -0.04 0.3 0.23 -0.01 0.82" size="0.01"/>
      <geom name="seat_tube" type="capsule" fromto="0.4 0 0.27 0.22 0 0.86" size="0.016"/>
      <geom name="top_tube" type="capsule" fromto="0.23 0 0.82 0.834 0 0.818" size="0.016"/>
      <geom name="down_tube" type="capsule" fromto="0.4 0 0.27 0.902 0 0.609" size="0.02"/>
      <geom name="head_tube" type="capsule" fromto="0.9084 0 0.5897 0.8342 0 0.8179" size="0.022"/>
      <geom name="saddle" type="box" pos="0.2 0 0.875" size="0.11 0.06 0.015"
            material="decoration"/>
      <geom name="cranks" type="cylinder" fromto="0.4 -0.09 0.27 0.4 0.09 0.27" size="0.05"
            material="decoration"/>

      <body name="rider" pos="0.3 0 0.9">
        <joint name="rider" type="slide" axis="0 -1 0"/>
        <inertial pos="0 0 0" mass="60" fullinertia="6.494118 7.764706 1.976471 0 -1.694118 0"/>
        <geom name="pelvis" type="ellipsoid" pos="-0.08 0 0.08" size="0.11 0.16 0.09"
              material="self_alt"/>
        <geom name="torso" type="capsule" fromto="-0.06 0 0.12 0.24 0 0.5" size="0.13"
              material="effector"/>
        <geom name="head" type="sphere" pos="0.35 0 0.69" size="0.11" material="self_alt"/>
        <geom name="arm_left" class="limb" fromto="0.24 0.17 0.48 0.5 0.26 0.07" size="0.04"/>
        <geom name="arm_right" class="limb" fromto="0.24 -0.17 0.48 0.5 -0.26 0.07" size="0.04"/>
        <geom name="thigh_left" class="limb" fromto="-0.06 0.1 0.05 0.22 0.12 -0.27"/>
        <geom name="thigh_right" class="limb" fromto="-0.06 -0.1 0.05 0.22 -0.12 -0.27"/>
        <geom name="shin_left" class="limb" fromto="0.22 0.12 -0.27 0.12 0.12 -0.68" size="0.04"/>
        <geom name="shin_right" class="limb" fromto="0.22 -0.12 -0.27 0.12 -0.12 -0.68"
              size="0.04"/>
      </body>

      <body name="rear_wheel" pos="0 0 0.3">
        <joint name="rear_wheel" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="2" diaginertia="0.0603 0.12 0.0603"/>
        <geom name="rear_tyre" class="tyre" size="0.3 0.015 0.3"/>
        <geom name="rear_axle" type="cylinder" fromto="0 -0.05 0 0 0.05 0" size="0.025"
              material="decoration"/>
        <geom name="rear_spoke_1" class="spoke" size="0.28 0.018 0.012"/>
        <geom name="rear_spoke_2" class="spoke" size="0.012 0.018 0.28"/>
      </body>

      <!-- The body frame sits on the steer axis at front-hub height. -->
      <body name="front_frame" pos="0.98628 0 0.35">
        <joint name="steer" type="hinge" axis="0.309017 0 -0.951057" range="-80 80"/>
        <inertial pos="-0.08628 0 0.35" mass="4"
                  fullinertia="0.05892 0.06 0.00708 0 0.00756 0"/>
        <geom name="fork_left" type="capsule" fromto="-0.081 0.045 0.2492 0.03372 0.045 0"
              size="0.012"/>
        <geom name="fork_right" type="capsule" fromto="-0.081 -0.045 0.2492 0.03372 -0.045 0"
              size="0.012"/>
        <geom name="crown" type="box" pos="-0.081 0 0.2492" size="0.025 0.05 0.012"/>
        <geom name="steerer" type="capsule" fromto="-0.152 0 0.4679 -0.186 0 0.5725" size="0.014"/>
        <geom name="handlebar" type="capsule" fromto="-0.186 -0.28 0.62 -0.186 0.28 0.62"
              size="0.013" material="decoration"/>
        <geom name="stem" type="capsule" fromto="-0.186 0 0.5725 -0.186 0 0.62" size="0.014"/>

        <body name="front_wheel" pos="0.03372 0 0">
          <joint name="front_wheel" type="hinge" axis="0 1 0"/>
          <inertial pos="0 0 0" mass="3" diaginertia="0.1405 0.28 0.1405"/>
          <geom name="front_tyre" class="tyre" size="0.35 0.015 0.35"/>
          <geom name="front_axle" type="cylinder" fromto="0 -0.05 0 0 0.05 0" size="0.025"
                material="decoration"/>
          <geom name="front_spoke_1" class="spoke" size="0.33 0.018 0.012"/>
          <geom name="front_spoke_2" class="spoke" size="0.012 0.018 0.33"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Agent: handlebar torque (N m) and the rider's lateral position (m, a stiff servo). -->
    <motor name="handlebar" joint="steer" ctrlrange="-2 2" group="0"/>
    <position name="rider" joint="rider" kp="60000" kv="3000" ctrlrange="-0.04 0.04" group="1"/>
    <!-- Task: rear-wheel drive holding the wheel's spin rate (rad/s) at the commanded speed. -->
    <velocity name="drive" joint="rear_wheel" kv="200" ctrlrange="0 40" group="2"/>
  </actuator>

  <sensor>
    <frameyaxis name="rear_frame_yaxis" objtype="xbody" objname="rear_frame"/>
    <frameangvel name="rear_frame_angvel" objtype="xbody" objname="rear_frame"/>
    <jointpos name="steer_angle" joint="steer"/>
    <jointvel name="steer_rate" joint="steer"/>
    <framelinvel name="rear_hub_velocity" objtype="site" objname="rear_hub"/>
    <jointpos name="rider_position" joint="rider"/>
    <jointvel name="rider_velocity" joint="rider"/>
  </sensor>
</mujoco>
