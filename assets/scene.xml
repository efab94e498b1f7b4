<!--
  terramj scene: a 105 m x 105 m field with its origin at the south-west corner (x east,
  y north, z up), lights, a skybox, the rover's chase camera (in rover.xml) and an overhead
  camera. Physics at 500 Hz (2 ms: as close to 0.25 ms as 1 ms is, docs/model.md C6). The
  ground plane is visual and catches a bottomed-out chassis (contype 2); the soil under the
  wheels is terramj.coupling's.
-->
<mujoco model="terramj_scene">
  <include file="rover.xml"/>

  <option timestep="0.002" integrator="implicitfast"/>

  <statistic center="52.5 52.5 0" extent="60"/>

  <visual>
    <headlight diffuse="0.4 0.4 0.4" ambient="0.25 0.25 0.25" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="120" elevation="-25" offwidth="1280" offheight="960"/>
    <map znear="0.01" zfar="500"/>
    <!-- the shadow map at 2048 x 2048, not MuJoCo's 4096: with a software renderer its pass
         was two thirds of a frame (an 84 x 84 pixel observation 53 -> 16 ms) -->
    <quality shadowsize="2048"/>
  </visual>

  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.4 0.6 0.8" rgb2="0 0 0"
             width="512" height="3072"/>
    <texture name="soil" type="2d" builtin="checker" mark="edge" rgb1="0.76 0.66 0.48"
             rgb2="0.72 0.62 0.44" markrgb="0.6 0.5 0.35" width="300" height="300"/>
    <material name="soil" texture="soil" texuniform="true" texrepeat="1 1" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="sun" pos="52.5 52.5 80" dir="0.3 0.2 -1" directional="true" castshadow="true"
           diffuse="0.55 0.55 0.55"/>
    <!-- the third size is the grid MuJoCo draws the plane with: 2.5 m, not 0.1 (200 x 200
         quads, a third of a frame with a software renderer, for no visible difference) -->
    <geom name="ground" type="plane" size="52.5 52.5 2.5" pos="52.5 52.5 0" material="soil"
          contype="2" conaffinity="0"/>
    <camera name="overhead" pos="52.5 52.5 135" xyaxes="1 0 0 0 1 0" fovy="45"/>
  </worldbody>
</mujoco>
