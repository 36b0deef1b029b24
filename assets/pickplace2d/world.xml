<!--
  Static part of the 2D pick-place world (tamprl.domains.pickplace2d).

  Everything whose size or position is a domain constant (walls, targets, robot,
  fingers, LIDAR, objects, camera) is added by tamprl/domains/pickplace2d/mjcf.py
  from geometry.py, so the planner and the simulator read the same numbers. This
  file holds what is not geometry: physics options, contact defaults, materials.

  The world is a top-down plane: zero gravity, no floor contact; everything moves on
  planar joints (slide x, slide y, hinge z) and touches only in the plane. Heights
  (z) only separate the LIDAR plane from the fingers.
-->
<mujoco model="pickplace2d">
  <compiler angle="radian" autolimits="true"/>
  <!-- timestep is overwritten by mjcf.py from geometry.SIM_TIMESTEP; impratio 10
       stiffens friction against normal forces (the usual setting for grasping) -->
  <option timestep="0.005" gravity="0 0 0" integrator="implicitfast" cone="elliptic"
          impratio="10"/>
  <size memory="2M"/>

  <visual>
    <global offwidth="80" offheight="80"/>
    <quality shadowsize="0"/>
  </visual>

  <asset>
    <material name="floor" rgba="0.92 0.92 0.92 1"/>
    <material name="wall" rgba="0.35 0.35 0.4 1"/>
    <material name="robot" rgba="0.2 0.4 0.9 1"/>
    <material name="finger" rgba="0.1 0.1 0.1 1"/>
    <material name="object" rgba="0.9 0.3 0.2 1"/>
    <material name="target" rgba="0.2 0.8 0.3 0.5"/>
  </asset>

  <default>
    <!-- Solid things collide with each other; visual-only geoms use class "visual". -->
    <geom contype="1" conaffinity="1" condim="3" friction="1 0.005 0.0001"
          solref="0.01 1" solimp="0.95 0.99 0.001"/>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1"/>
    </default>
    <default class="finger">
      <!-- friction is set by mjcf.py from geometry.FINGER_FRICTION -->
      <geom material="finger"/>
    </default>
  </default>

  <worldbody>
    <light name="top" pos="0 -3 30" dir="0 0 -1" directional="true"/>
  </worldbody>
</mujoco>
