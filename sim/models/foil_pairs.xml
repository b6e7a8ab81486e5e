<!-- Contact pairs of the foil arena. Fencer geoms collide only through these explicit pairs: the
     attacking tip with the torso (the valid target), blades with each other and with the opponent's
     body and arm, forearms and shoulders with the opponent's body and arm. Kept exactly as in the
     arena the paper measured, including its duplicates (blade on blade and forearm on forearm are each
     listed from both sides, which doubles those contacts) and its two one-sided pairs, so that the
     physics matches the published trajectories. -->
  <pair geom1="left/sword_tip" geom2="right/shoulder_pan"/>
  <pair geom1="left/sword_tip" geom2="right/shoulder_lift"/>
  <pair geom1="right/sword_tip" geom2="left/shoulder_pan"/>
  <pair geom1="right/sword_tip" geom2="left/shoulder_lift"/>
  <pair geom1="left/sword_blade" geom2="right/sword_blade"/>
  <pair geom1="left/sword_blade" geom2="right/y_slide"/>
  <pair geom1="left/sword_blade" geom2="right/shoulder_pan"/>
  <pair geom1="left/sword_blade" geom2="right/shoulder_lift"/>
  <pair geom1="left/sword_blade" geom2="right/upper_arm_roll"/>
  <pair geom1="left/sword_blade" geom2="right/upper_arm"/>
  <pair geom1="left/sword_blade" geom2="right/elbow_flex"/>
  <pair geom1="left/sword_blade" geom2="right/forearm_roll"/>
  <pair geom1="left/sword_blade" geom2="right/forearm"/>
  <pair geom1="left/sword_blade" geom2="right/wrist_flex"/>
  <pair geom1="left/sword_blade" geom2="right/sword_handle"/>
  <pair geom1="right/sword_blade" geom2="left/sword_blade"/>
  <pair geom1="right/sword_blade" geom2="left/y_slide"/>
  <pair geom1="right/sword_blade" geom2="left/shoulder_pan"/>
  <pair geom1="right/sword_blade" geom2="left/shoulder_lift"/>
  <pair geom1="right/sword_blade" geom2="left/upper_arm_roll"/>
  <pair geom1="right/sword_blade" geom2="left/upper_arm"/>
  <pair geom1="right/sword_blade" geom2="left/elbow_flex"/>
  <pair geom1="right/sword_blade" geom2="left/forearm_roll"/>
  <pair geom1="right/sword_blade" geom2="left/forearm"/>
  <pair geom1="right/sword_blade" geom2="left/wrist_flex"/>
  <pair geom1="right/sword_blade" geom2="left/sword_handle"/>
  <pair geom1="left/forearm" geom2="right/y_slide"/>
  <pair geom1="left/forearm" geom2="right/shoulder_pan"/>
  <pair geom1="left/forearm" geom2="right/shoulder_lift"/>
  <pair geom1="left/forearm" geom2="right/upper_arm_roll"/>
  <pair geom1="left/forearm" geom2="right/upper_arm"/>
  <pair geom1="left/forearm" geom2="right/elbow_flex"/>
  <pair geom1="left/forearm" geom2="right/forearm_roll"/>
  <pair geom1="left/forearm" geom2="right/forearm"/>
  <pair geom1="left/forearm" geom2="right/wrist_flex"/>
  <pair geom1="left/forearm" geom2="right/sword_handle"/>
  <pair geom1="right/forearm" geom2="left/y_slide"/>
  <pair geom1="right/forearm" geom2="left/shoulder_pan"/>
  <pair geom1="right/forearm" geom2="left/shoulder_lift"/>
  <pair geom1="right/forearm" geom2="left/upper_arm_roll"/>
  <pair geom1="right/forearm" geom2="left/upper_arm"/>
  <pair geom1="right/forearm" geom2="left/elbow_flex"/>
  <pair geom1="right/forearm" geom2="left/forearm_roll"/>
  <pair geom1="right/forearm" geom2="left/forearm"/>
  <pair geom1="right/forearm" geom2="left/wrist_flex"/>
  <pair geom1="left/shoulder_lift" geom2="right/y_slide"/>
  <pair geom1="left/shoulder_lift" geom2="right/shoulder_pan"/>
  <pair geom1="left/shoulder_lift" geom2="right/shoulder_lift"/>
  <pair geom1="left/shoulder_lift" geom2="right/upper_arm_roll"/>
  <pair geom1="left/shoulder_lift" geom2="right/upper_arm"/>
  <pair geom1="left/shoulder_lift" geom2="right/elbow_flex"/>
  <pair geom1="left/shoulder_lift" geom2="right/forearm_roll"/>
  <pair geom1="left/shoulder_lift" geom2="right/wrist_flex"/>
  <pair geom1="left/shoulder_lift" geom2="right/sword_handle"/>
  <pair geom1="right/shoulder_lift" geom2="left/y_slide"/>
  <pair geom1="right/shoulder_lift" geom2="left/shoulder_pan"/>
  <pair geom1="right/shoulder_lift" geom2="left/upper_arm_roll"/>
  <pair geom1="right/shoulder_lift" geom2="left/upper_arm"/>
  <pair geom1="right/shoulder_lift" geom2="left/elbow_flex"/>
  <pair geom1="right/shoulder_lift" geom2="left/forearm_roll"/>
  <pair geom1="right/shoulder_lift" geom2="left/wrist_flex"/>
  <pair geom1="right/shoulder_lift" geom2="left/sword_handle"/>
