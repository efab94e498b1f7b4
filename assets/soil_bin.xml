<!--
  Single-wheel soil bin (test bed): a carriage on a longitudinal and a vertical slide carries
  one rover wheel (R 0.25 m, b 0.15 m) with a total mass of 22.5 kg (220.7 N, the rover's rear
  wheel load). Velocity servos hold the carriage speed and the wheel spin rate, imposing the
  slip (stiff enough to hold 1 cm/s within 1 %); the carriage servo's force is minus the
  drawbar pull. Physics at 1 kHz.
-->
<mujoco model="terramj_soil_bin">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast"/>

  <default>
    <default class="bin">
      <geom contype="0" conaffinity="0" density="0"/>
    </default>
  </default>

  <worldbody>
    <light name="top" pos="0 0 5" dir="0 0 -1" directional="true"/>
    <geom name="bin_floor" type="plane" size="50 1 0.1" pos="48 0 0" rgba="0.76 0.66 0.48 1"
          contype="0" conaffinity="0"/>
    <body name="carriage" childclass="bin" pos="0 0 0.225">
      <joint name="carriage_x" type="slide" axis="1 0 0"/>
      <joint name="carriage_z" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0.2" mass="20.5" diaginertia="1 1 1"/>
      <geom name="carriage_frame" type="box" size="0.3 0.05 0.05" pos="0 0 0.4" rgba="0.5 0.5 0.5 1"/>
      <body name="wheel" pos="0 0 0">
        <inertial pos="0 0 0" mass="2" diaginertia="0.035 0.0625 0.035"/>
        <joint name="wheel_spin" type="hinge" axis="0 1 0" armature="0.1375"/>
        <geom name="wheel_visual" type="cylinder" size="0.25 0.075" zaxis="0 1 0"
              rgba="0.12 0.12 0.12 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <velocity name="carriage_speed" joint="carriage_x" kv="2000000"/>
    <velocity name="wheel_speed" joint="wheel_spin" kv="500000"/>
  </actuator>
</mujoco>
