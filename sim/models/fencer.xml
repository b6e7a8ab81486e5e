<!-- One fencer: a base on two slides (x across the piste, y along it) carrying a torso and an
     eight-hinge sword arm. The engine places it twice: the p placeholder becomes the fencer's name prefix
     ("left/" or "right/"), pos and quat its place on the piste. Every body, joint and geom is
     named; the rule files refer to these names without the prefix. -->
<body name="{p}x_slide_link" pos="{pos}" quat="{quat}">
  <geom name="{p}x_slide" type="capsule" fromto="-0.1 0 -0.4 0.1 0 -0.4" size="0.1" rgba="0.6 0.6 0.6 0"/>
  <joint name="{p}x_slide" type="slide" axis="1 0 0" pos="0 0 -0.4" range="-0.6 0.6"/>
  <body name="{p}y_slide_link">
    <geom name="{p}y_slide" type="capsule" fromto="0 -0.1 -0.4 0 0.1 -0.4" size="0.1" rgba="0.6 0.6 0.6 1"/>
    <joint name="{p}y_slide" type="slide" axis="0 1 0" pos="0 0 -0.4" range="-1.0 1.0"/>
    <body name="{p}torso">
      <geom name="{p}l_eye" type="sphere" pos="-0.06 0.05 0.2" size="0.05" rgba="0.6 0.6 0.6 1"/>
      <geom name="{p}r_eye" type="sphere" pos="0.06 0.05 0.2" size="0.05" rgba="0.6 0.6 0.6 1"/>
      <geom name="{p}l_eye_pin" type="sphere" pos="-0.06 0.09 0.2" size="0.03" rgba="0.1 0.1 0.1 1"/>
      <geom name="{p}r_eye_pin" type="sphere" pos="0.06 0.09 0.2" size="0.03" rgba="0.1 0.1 0.1 1"/>
      <!-- Reference points: target0 the stomach, target1 and target2 the shoulders. A valid foil touch
           lands between target0's and target1's heights; the shaped rewards measure distance to all three. -->
      <geom name="{p}target0" type="sphere" pos="0 0.1 -0.3" size="0.02" rgba="1 0 0 1"/>
      <geom name="{p}target1" type="sphere" pos="0.15 0 0.1" size="0.02" rgba="1 0 0 1"/>
      <geom name="{p}target2" type="sphere" pos="-0.15 0 0.1" size="0.02" rgba="1 0 0 1"/>
      <geom name="{p}hat" type="sphere" pos="0 0 0.265" size="0.05" rgba="{hat_rgba}"/>
      <geom name="{p}shoulder_pan" type="capsule" fromto="0 0 -0.4 0 0 0.2" size="0.1"/>
      <joint name="{p}shoulder_pan" axis="0 0 1" range="-2.2854 1.714602"/>
      <body name="{p}shoulder_lift_link" axisangle="1 0 0 -1.0">
        <geom name="{p}shoulder_lift" type="capsule" fromto="-0.15 0 0 0.15 0 0" size="0.1"/>
        <joint name="{p}shoulder_lift" axis="1 0 0" pos="0.3 0 0" range="-0.2 2.2"/>
        <body name="{p}shoulder_turn_link" pos="0.3 0 0" axisangle="0 0 1 1.57079">
          <geom name="{p}shoulder_turn" type="sphere" size="0.1"/>
          <joint name="{p}shoulder_turn" axis="0 0 1" range="-1.57079 0.4"/>
          <body name="{p}upper_arm_roll_link">
            <geom name="{p}upper_arm_roll" type="capsule" fromto="-0.1 0 0 0.1 0 0" size="0.02"/>
            <joint name="{p}upper_arm_roll" class="light" axis="1 0 0" range="-1.5 1.7"/>
            <body name="{p}upper_arm_link">
              <geom name="{p}upper_arm" type="capsule" fromto="0 0 0 0.4 0 0" size="0.06"/>
              <body name="{p}elbow_flex_link" pos="0.4 0 0" axisangle="0 1 0 -1.65">
                <geom name="{p}elbow_flex" type="capsule" fromto="0 -0.02 0 0 0.02 0" size="0.06"/>
                <joint name="{p}elbow_flex" class="light" axis="0 1 0" range="-0.6713 1.65"/>
                <body name="{p}forearm_roll_link">
                  <geom name="{p}forearm_roll" type="capsule" fromto="-0.1 0 0 0.1 0 0" size="0.02"/>
                  <joint name="{p}forearm_roll" class="light" axis="1 0 0" range="-1.5 1.5"/>
                  <body name="{p}forearm_link">
                    <geom name="{p}forearm" type="capsule" fromto="0 0 0 0.291 0 0" size="0.05"/>
                    <body name="{p}wrist_flex_link" pos="0.321 0 0">
                      <geom name="{p}wrist_flex" type="capsule" fromto="0 -0.02 0 0 0.02 0" size="0.01"/>
                      <joint name="{p}wrist_flex" class="light" axis="0 1 0" range="-1.094 0"/>
                      <body name="{p}wrist_roll_link">
                        <joint name="{p}wrist_roll" class="light" axis="1 0 0" range="-1.5 1.5"/>
                        <geom name="{p}sword_blade" class="weapon" type="box" pos="0.6 0.02 0.02" size="0.5 0.005 0.01" material="{blade_material}"/>
                        <geom name="{p}sword_tip" class="weapon" type="sphere" pos="1.1 0.02 0.02" size="0.008" rgba="0.6 0.6 0.6 1"/>
                        <geom name="{p}sword_handle" class="weapon" type="box" pos="0.1 0.02 0.02" size="0.1 0.02 0.02"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </body>
</body>
