<!-- The fencer's ten motors, one per joint in the canonical order; the p placeholder is the fencer prefix. -->
<motor name="{p}x_slide" joint="{p}x_slide" class="fencer"/>
<motor name="{p}y_slide" joint="{p}y_slide" class="fencer"/>
<motor name="{p}shoulder_pan" joint="{p}shoulder_pan" class="fencer"/>
<motor name="{p}shoulder_lift" joint="{p}shoulder_lift" class="fencer"/>
<motor name="{p}shoulder_turn" joint="{p}shoulder_turn" class="fencer"/>
<motor name="{p}upper_arm_roll" joint="{p}upper_arm_roll" class="fencer"/>
<motor name="{p}elbow_flex" joint="{p}elbow_flex" class="fencer"/>
<motor name="{p}forearm_roll" joint="{p}forearm_roll" class="fencer"/>
<motor name="{p}wrist_flex" joint="{p}wrist_flex" class="fencer"/>
<motor name="{p}wrist_roll" joint="{p}wrist_roll" class="fencer"/>
