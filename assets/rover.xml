<!--
  terramj rover: four wheels, two motor-driven rear wheels, two passive castering front wheels.

  docs/model.md (the rover data, E12-E25): total mass 60 kg, yaw inertia 6 kg m^2 about the C.G., wheel radius
  0.25 m, half track e = 0.2 m, rear axle d = 0.2 m behind the C.G., driven-wheel spin inertia
  0.2 kg m^2 (motor included: wheel 0.0625 + joint armature 0.1375), gear ratio 80, tracking
  site d_o = 0.3 m ahead of the C.G.

  Choices (terramj/rover.py): wheel width 0.15 m; front wheel centres 0.6 m ahead of the C.G.
  (wheelbase 0.8 m: the driven rear wheels carry 75 % of the weight, 220.7 N each, the towed
  front wheels 73.6 N; with equal loads the rover could not drive on seed_sand at all, see
  rover.py); casters: steering axis 0.65 m ahead of the C.G.,
  0.05 m trail, steering damping 0.2 N m s; front wheel spin inertia 0.1 kg m^2 (0.0625 +
  armature 0.0375); motors: DC torque-speed line, motor torque = 0.5 N m * action
  - 1.0417e-4 N m s * motor speed (gainprm, biasprm), action in [-1, 1]: stall torque 40 N m
  at each rear wheel through the 80:1 gear, no-load wheel speed 60 rad/s (rim 15 m/s).

  The chassis frame origin is the rover's C.G., at axle height. Wheels make no MuJoCo contact
  with the ground (contype/conaffinity bit 1 only: obstacles): terramj.coupling applies the soil
  forces through xfrc_applied. The chassis collides with obstacles (bit 1) and with the ground
  (bit 2) only if it bottoms out.
-->
<mujoco model="terramj_rover">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="rover">
      <geom contype="0" conaffinity="0"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0"/>
      </default>
      <default class="collision">
        <geom group="3" contype="1" conaffinity="3" density="0" rgba="0.5 0.5 0.9 0.3"/>
        <default class="wheel_collision">
          <geom type="cylinder" size="0.25 0.075" zaxis="0 1 0" contype="1" conaffinity="1"/>
        </default>
      </default>
      <default class="wheel_visual">
        <geom type="cylinder" size="0.25 0.075" zaxis="0 1 0" group="2" contype="0"
              conaffinity="0" density="0" material="tyre"/>
      </default>
      <default class="spin">
        <joint type="hinge" axis="0 1 0" damping="0.01"/>
      </default>
      <default class="steer">
        <joint type="hinge" axis="0 0 1" damping="0.2"/>
      </default>
      <default class="motor">
        <general gaintype="fixed" gainprm="0.5" biastype="affine" biasprm="0 0 -0.00010416667"
                 gear="80" ctrlrange="-1 1"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="body_paint" rgba="0.85 0.55 0.15 1"/>
    <material name="tyre" rgba="0.12 0.12 0.12 1"/>
    <material name="hub" rgba="0.7 0.7 0.72 1"/>
    <material name="fork" rgba="0.3 0.3 0.33 1"/>
  </asset>

  <worldbody>
    <body name="chassis" childclass="rover" pos="0 0 0.2293">
      <freejoint name="root"/>
      <inertial pos="-0.0441 0 0.1" mass="51" diaginertia="1.0 3.0 3.3743"/>
      <camera name="chase" mode="trackcom" pos="-4.5 -1.5 2.2" xyaxes="0.316 -0.949 0 0.401 0.134 0.906"/>
      <site name="imu" pos="0 0 0.1" size="0.02"/>
      <site name="tracking_point" pos="0.3 0 0" size="0.03" rgba="1 0 0 1"/>
      <geom name="chassis_visual" class="visual" type="box" size="0.5 0.12 0.07" pos="0.2 0 0.12"
            material="body_paint"/>
      <geom name="mast_visual" class="visual" type="cylinder" size="0.02 0.15" pos="0.1 0 0.34"
            material="hub"/>
      <geom name="chassis_collision" class="collision" type="box" size="0.5 0.12 0.07"
            pos="0.2 0 0.12"/>

      <body name="rear_left_wheel" pos="-0.2 0.2 0">
        <inertial pos="0 0 0" mass="2" diaginertia="0.035 0.0625 0.035"/>
        <joint name="rear_left_spin" class="spin" armature="0.1375"/>
        <geom name="rear_left_wheel_visual" class="wheel_visual"/>
        <geom name="rear_left_hub_visual" class="visual" type="box" size="0.2 0.078 0.03"
              material="hub"/>
        <geom name="rear_left_wheel_collision" class="wheel_collision"/>
      </body>
      <body name="rear_right_wheel" pos="-0.2 -0.2 0">
        <inertial pos="0 0 0" mass="2" diaginertia="0.035 0.0625 0.035"/>
        <joint name="rear_right_spin" class="spin" armature="0.1375"/>
        <geom name="rear_right_wheel_visual" class="wheel_visual"/>
        <geom name="rear_right_hub_visual" class="visual" type="box" size="0.2 0.078 0.03"
              material="hub"/>
        <geom name="rear_right_wheel_collision" class="wheel_collision"/>
      </body>

      <body name="front_left_caster" pos="0.65 0.2 0">
        <inertial pos="0 0 0.1" mass="0.5" diaginertia="0.004 0.004 0.002"/>
        <joint name="front_left_steer" class="steer"/>
        <geom name="front_left_fork_visual" class="visual" type="capsule" size="0.015"
              fromto="0 0 0.28 -0.05 0 0" material="fork"/>
        <body name="front_left_wheel" pos="-0.05 0 0">
          <inertial pos="0 0 0" mass="2" diaginertia="0.035 0.0625 0.035"/>
          <joint name="front_left_spin" class="spin" armature="0.0375"/>
          <geom name="front_left_wheel_visual" class="wheel_visual"/>
          <geom name="front_left_hub_visual" class="visual" type="box" size="0.2 0.078 0.03"
                material="hub"/>
          <geom name="front_left_wheel_collision" class="wheel_collision"/>
        </body>
      </body>
      <body name="front_right_caster" pos="0.65 -0.2 0">
        <inertial pos="0 0 0.1" mass="0.5" diaginertia="0.004 0.004 0.002"/>
        <joint name="front_right_steer" class="steer"/>
        <geom name="front_right_fork_visual" class="visual" type="capsule" size="0.015"
              fromto="0 0 0.28 -0.05 0 0" material="fork"/>
        <body name="front_right_wheel" pos="-0.05 0 0">
          <inertial pos="0 0 0" mass="2" diaginertia="0.035 0.0625 0.035"/>
          <joint name="front_right_spin" class="spin" armature="0.0375"/>
          <geom name="front_right_wheel_visual" class="wheel_visual"/>
          <geom name="front_right_hub_visual" class="visual" type="box" size="0.2 0.078 0.03"
                material="hub"/>
          <geom name="front_right_wheel_collision" class="wheel_collision"/>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude name="chassis_front_left_wheel" body1="chassis" body2="front_left_wheel"/>
    <exclude name="chassis_front_right_wheel" body1="chassis" body2="front_right_wheel"/>
  </contact>

  <actuator>
    <general name="rear_left_motor" class="motor" joint="rear_left_spin"/>
    <general name="rear_right_motor" class="motor" joint="rear_right_spin"/>
  </actuator>

  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
    <framepos name="chassis_pos" objtype="xbody" objname="chassis"/>
    <framequat name="chassis_quat" objtype="xbody" objname="chassis"/>
    <framepos name="tracking_point_pos" objtype="site" objname="tracking_point"/>
    <jointvel name="rear_left_spin_vel" joint="rear_left_spin"/>
    <jointvel name="rear_right_spin_vel" joint="rear_right_spin"/>
    <jointvel name="front_left_spin_vel" joint="front_left_spin"/>
    <jointvel name="front_right_spin_vel" joint="front_right_spin"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0.2293 1 0 0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
