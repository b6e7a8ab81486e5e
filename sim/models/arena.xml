<!-- The fencing arena: a piste 1.4 m wide (x from -0.7 to 0.7) with a rail along each side, and two
     fencers facing each other along y. The engine fills in the fencers, their motors and the contact pairs. Gravity is
     off: fencers stand on their slides and move only by their motors and by contact. -->
<mujoco model="piste-{sport}">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option timestep="0.01" integrator="Euler" iterations="20" gravity="0 0 0"/>
  <default>
    <joint armature="0.04" damping="1" limited="true"/>
    <geom contype="0" conaffinity="0" condim="1" density="300" friction="0.8 0.1 0.1" margin="0.002"/>
    <default class="light">
      <joint damping="0.1"/>
    </default>
    <default class="weapon">
      <geom conaffinity="1"/>
    </default>
    <default class="fencer">
      <motor ctrllimited="true" ctrlrange="-2 2"/>
    </default>
  </default>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.059 0.620 0.961" rgb2="0.212 0.251 0.643" width="32" height="512"/>
    <material name="floor" reflectance="0.3" rgba="1 1 1 0.3" shininess="0.7"/>
    <material name="blade_left" rgba="0 0.2 0.8 1" emission="2"/>
    <material name="blade_right" rgba="0.8 0.2 0 1" emission="2"/>
  </asset>
  <worldbody>
    <light name="top" pos="0 0 3" dir="0 0 -1" diffuse="0.5 0.5 0.5" castshadow="false"/>
    <camera name="side" pos="2.6 0 0.2" xyaxes="0 1 0 -0.1 0 1" fovy="60"/>
    <camera name="top" pos="0 0 3.2" xyaxes="1 0 0 0 1 0" fovy="60"/>
    <geom name="floor" type="plane" pos="0 0 -0.5" size="0.7 2.5 0.1" contype="1" conaffinity="1" material="floor"/>
    <geom name="rail_left" type="box" pos="-0.7 0 -0.49" size="0.03 2.5 0.03" contype="1" conaffinity="1"/>
    <geom name="rail_right" type="box" pos="0.7 0 -0.49" size="0.03 2.5 0.03" contype="1" conaffinity="1"/>
{fencers}
  </worldbody>
  <actuator>
{motors}
  </actuator>
  <contact>
{contacts}
  </contact>
</mujoco>
