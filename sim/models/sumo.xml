<!-- piste's sumo: two quadruped ants on a raised square tatami. The numbers and where each comes from are in
     docs/sumo_model.md; tests/oracle/sumo.py builds the same bodies independently and tests/test_sumo_model.py
     checks the two against each other.

     This file is a model file: it follows the naming scheme that every sport's model file follows, written
     once in docs/sports.md (players' elements under `left/` and `right/`, each player's root body `<prefix>torso`,
     player 1 the mirror of player 0, each player's actuators its action); `piste rules check` and
     piste.model_file check it.

     Sumo's own facts (the rules' and the engine's job, written here only so the model reads whole): a player
     is out when max(|x|, |y|) of its torso >= 2.1, and has fallen when its torso's height is below 0.29,
     which on this raised tatami (its top at z = 0.5) means off the platform. At a bout's start the engine
     places the torsos at radius 1.15 and height 1.25 on a line through the centre at a random angle (this
     file's start, on the x axis, is that line at angle 0), then adds U(-0.1, 0.1) to every qpos and
     N(0, 0.1) to every qvel. 5 physics steps per env step. -->
<mujoco model="piste-sumo">
  <compiler angle="degree" inertiafromgeom="true"/>
  <option timestep="0.01" integrator="RK4"/>
  <default>
    <joint armature="1" damping="1" limited="true"/>
    <default class="arena">
      <geom contype="1" conaffinity="1" condim="3" friction="1 0.1 0.1"/>
    </default>
    <default class="ant">
      <geom contype="1" conaffinity="1" condim="3" density="10" friction="1 0.5 0.5" margin="0.01"/>
      <motor ctrllimited="true" ctrlrange="-1 1" gear="150"/>
      <default class="left">
        <geom rgba="0.25 0.4 0.85 1"/>
      </default>
      <default class="right">
        <geom rgba="0.85 0.3 0.2 1"/>
      </default>
    </default>
  </default>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.8 0.8 1" rgb2="0 0 0" width="32" height="512"/>
    <material name="floor" rgba="0.2 0.2 0.2 1" reflectance="0.1"/>
    <material name="tatami" rgba="0.65 0.57 0.31 1" reflectance="0.25"/>
    <material name="border" rgba="0.18 0.23 0.38 1"/>
  </asset>
  <worldbody>
    <light name="top" pos="0 0 4" dir="0 0 -1" directional="true" diffuse="0.8 0.8 0.8" castshadow="false"/>
    <camera name="side" pos="0 -6.5 4.25" xyaxes="1 0 0 0 0.5 0.866" fovy="45"/>
    <camera name="top" pos="0 0 7" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <geom name="floor" class="arena" type="plane" pos="0 0 -0.025" size="6 6 0.125" material="floor"/>
    <!-- The tatami: a box 4.6 wide and 0.5 high, its top at z = 0.5; the ring is the square |x|, |y| <= 2 drawn
         by four border cylinders lying on its top (they collide, standing 0.03 proud). -->
    <geom name="tatami" class="arena" type="box" pos="0 0 0.25" size="2.3 2.3 0.25" material="tatami"/>
    <geom name="border_north" class="arena" type="cylinder" fromto="-2 2 0.5 2 2 0.5" size="0.03" material="border"/>
    <geom name="border_east" class="arena" type="cylinder" fromto="2 -2 0.5 2 2 0.5" size="0.03" material="border"/>
    <geom name="border_south" class="arena" type="cylinder" fromto="-2 -2 0.5 2 -2 0.5" size="0.03" material="border"/>
    <geom name="border_west" class="arena" type="cylinder" fromto="-2 -2 0.5 -2 2 0.5" size="0.03" material="border"/>

    <!-- The ant: a sphere torso of radius 0.25 on a free joint, facing +x in its own frame; four legs on the
         diagonals, each an upper segment (hip hinge about the vertical) and a lower one (ankle hinge about the
         horizontal axis across the leg, its range bending the leg downward). Capsules of radius 0.08. -->
    <body name="left/torso" childclass="left" pos="-1.15 0 1.25">
      <joint name="left/root" type="free" armature="0" damping="0" limited="false"/>
      <geom name="left/torso" type="sphere" size="0.25"/>
      <geom name="left/front_left_aux" type="capsule" fromto="0 0 0 0.2 0.2 0" size="0.08"/>
      <geom name="left/front_right_aux" type="capsule" fromto="0 0 0 0.2 -0.2 0" size="0.08"/>
      <geom name="left/back_left_aux" type="capsule" fromto="0 0 0 -0.2 0.2 0" size="0.08"/>
      <geom name="left/back_right_aux" type="capsule" fromto="0 0 0 -0.2 -0.2 0" size="0.08"/>
      <body name="left/front_left_thigh" pos="0.2 0.2 0">
        <joint name="left/front_left_hip" type="hinge" axis="0 0 1" range="-30 30"/>
        <geom name="left/front_left_thigh" type="capsule" fromto="0 0 0 0.2 0.2 0" size="0.08"/>
        <body name="left/front_left_shin" pos="0.2 0.2 0">
          <joint name="left/front_left_ankle" type="hinge" axis="1 -1 0" range="-70 -30"/>
          <geom name="left/front_left_shin" type="capsule" fromto="0 0 0 0.4 0.4 0" size="0.08"/>
        </body>
      </body>
      <body name="left/front_right_thigh" pos="0.2 -0.2 0">
        <joint name="left/front_right_hip" type="hinge" axis="0 0 1" range="-30 30"/>
        <geom name="left/front_right_thigh" type="capsule" fromto="0 0 0 0.2 -0.2 0" size="0.08"/>
        <body name="left/front_right_shin" pos="0.2 -0.2 0">
          <joint name="left/front_right_ankle" type="hinge" axis="1 1 0" range="30 70"/>
          <geom name="left/front_right_shin" type="capsule" fromto="0 0 0 0.4 -0.4 0" size="0.08"/>
        </body>
      </body>
      <body name="left/back_left_thigh" pos="-0.2 0.2 0">
        <joint name="left/back_left_hip" type="hinge" axis="0 0 1" range="-30 30"/>
        <geom name="left/back_left_thigh" type="capsule" fromto="0 0 0 -0.2 0.2 0" size="0.08"/>
        <body name="left/back_left_shin" pos="-0.2 0.2 0">
          <joint name="left/back_left_ankle" type="hinge" axis="1 1 0" range="-70 -30"/>
          <geom name="left/back_left_shin" type="capsule" fromto="0 0 0 -0.4 0.4 0" size="0.08"/>
        </body>
      </body>
      <body name="left/back_right_thigh" pos="-0.2 -0.2 0">
        <joint name="left/back_right_hip" type="hinge" axis="0 0 1" range="-30 30"/>
        <geom name="left/back_right_thigh" type="capsule" fromto="0 0 0 -0.2 -0.2 0" size="0.08"/>
        <body name="left/back_right_shin" pos="-0.2 -0.2 0">
          <joint name="left/back_right_ankle" type="hinge" axis="1 -1 0" range="30 70"/>
          <geom name="left/back_right_shin" type="capsule" fromto="0 0 0 -0.4 -0.4 0" size="0.08"/>
        </body>
      </body>
    </body>

    <!-- The same ant, turned 180 degrees about the vertical (quat 0 0 0 1): it faces -x, toward the left ant. -->
    <body name="right/torso" childclass="right" pos="1.15 0 1.25" quat="0 0 0 1">
      <joint name="right/root" type="free" armature="0" damping="0" limited="false"/>
      <geom name="right/torso" type="sphere" size="0.25"/>
      <geom name="right/front_left_aux" type="capsule" fromto="0 0 0 0.2 0.2 0" size="0.08"/>
      <geom name="right/front_right_aux" type="capsule" fromto="0 0 0 0.2 -0.2 0" size="0.08"/>
      <geom name="right/back_left_aux" type="capsule" fromto="0 0 0 -0.2 0.2 0" size="0.08"/>
      <geom name="right/back_right_aux" type="capsule" fromto="0 0 0 -0.2 -0.2 0" size="0.08"/>
      <body name="right/front_left_thigh" pos="0.2 0.2 0">
        <joint name="right/front_left_hip" type="hinge" axis="0 0 1" range="-30 30"/>
        <geom name="right/front_left_thigh" type="capsule" fromto="0 0 0 0.2 0.2 0" size="0.08"/>
        <body name="right/front_left_shin" pos="0.2 0.2 0">
          <joint name="right/front_left_ankle" type="hinge" axis="1 -1 0" range="-70 -30"/>
          <geom name="right/front_left_shin" type="capsule" fromto="0 0 0 0.4 0.4 0" size="0.08"/>
        </body>
      </body>
      <body name="right/front_right_thigh" pos="0.2 -0.2 0">
        <joint name="right/front_right_hip" type="hinge" axis="0 0 1" range="-30 30"/>
        <geom name="right/front_right_thigh" type="capsule" fromto="0 0 0 0.2 -0.2 0" size="0.08"/>
        <body name="right/front_right_shin" pos="0.2 -0.2 0">
          <joint name="right/front_right_ankle" type="hinge" axis="1 1 0" range="30 70"/>
          <geom name="right/front_right_shin" type="capsule" fromto="0 0 0 0.4 -0.4 0" size="0.08"/>
        </body>
      </body>
      <body name="right/back_left_thigh" pos="-0.2 0.2 0">
        <joint name="right/back_left_hip" type="hinge" axis="0 0 1" range="-30 30"/>
        <geom name="right/back_left_thigh" type="capsule" fromto="0 0 0 -0.2 0.2 0" size="0.08"/>
        <body name="right/back_left_shin" pos="-0.2 0.2 0">
          <joint name="right/back_left_ankle" type="hinge" axis="1 1 0" range="-70 -30"/>
          <geom name="right/back_left_shin" type="capsule" fromto="0 0 0 -0.4 0.4 0" size="0.08"/>
        </body>
      </body>
      <body name="right/back_right_thigh" pos="-0.2 -0.2 0">
        <joint name="right/back_right_hip" type="hinge" axis="0 0 1" range="-30 30"/>
        <geom name="right/back_right_thigh" type="capsule" fromto="0 0 0 -0.2 -0.2 0" size="0.08"/>
        <body name="right/back_right_shin" pos="-0.2 -0.2 0">
          <joint name="right/back_right_ankle" type="hinge" axis="1 -1 0" range="30 70"/>
          <geom name="right/back_right_shin" type="capsule" fromto="0 0 0 -0.4 -0.4 0" size="0.08"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="left/front_left_hip" class="ant" joint="left/front_left_hip"/>
    <motor name="left/front_left_ankle" class="ant" joint="left/front_left_ankle"/>
    <motor name="left/front_right_hip" class="ant" joint="left/front_right_hip"/>
    <motor name="left/front_right_ankle" class="ant" joint="left/front_right_ankle"/>
    <motor name="left/back_left_hip" class="ant" joint="left/back_left_hip"/>
    <motor name="left/back_left_ankle" class="ant" joint="left/back_left_ankle"/>
    <motor name="left/back_right_hip" class="ant" joint="left/back_right_hip"/>
    <motor name="left/back_right_ankle" class="ant" joint="left/back_right_ankle"/>
    <motor name="right/front_left_hip" class="ant" joint="right/front_left_hip"/>
    <motor name="right/front_left_ankle" class="ant" joint="right/front_left_ankle"/>
    <motor name="right/front_right_hip" class="ant" joint="right/front_right_hip"/>
    <motor name="right/front_right_ankle" class="ant" joint="right/front_right_ankle"/>
    <motor name="right/back_left_hip" class="ant" joint="right/back_left_hip"/>
    <motor name="right/back_left_ankle" class="ant" joint="right/back_left_ankle"/>
    <motor name="right/back_right_hip" class="ant" joint="right/back_right_hip"/>
    <motor name="right/back_right_ankle" class="ant" joint="right/back_right_ankle"/>
  </actuator>
</mujoco>
