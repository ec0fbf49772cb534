<!-- The quadruped "ant" of the Gymnasium Ant benchmark, written for lap-warp from that benchmark's
     published figures: a sphere torso of radius 0.25 and capsule legs of radius 0.08 at density 5,
     the hip (+-30 deg) and ankle (30 to 70 deg) ranges, armature 1 and damping 1 at every joint,
     8 motors of gear 150, a 0.01 s timestep (the task steps 5 of them per action), friction 1. -->
<mujoco model="ant">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.01" gravity="0 0 -9.81"/>
  <default>
    <joint armature="1" damping="1" limited="true"/>
    <geom type="capsule" size="0.08" density="5.0" friction="1 0.5 0.5" margin="0.01" contype="1" conaffinity="0"
          condim="3" rgba="0.8 0.6 0.4 1"/>
    <motor ctrlrange="-1 1" gear="150"/>
  </default>
  <visual>
    <global offwidth="1280" offheight="960"/>
  </visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.1" friction="1 0.5 0.5" contype="0" conaffinity="1"
          rgba="0.35 0.4 0.45 1"/>
    <body name="torso" pos="0 0 0.75">
      <camera name="track" mode="trackcom" pos="0 -3 0.3" xyaxes="1 0 0 0 0 1"/>
      <freejoint name="root"/>
      <geom name="torso" type="sphere" size="0.25"/>
      <body name="front_left_leg">
        <geom name="aux_1" fromto="0 0 0 0.2 0.2 0"/>
        <body name="aux_1" pos="0.2 0.2 0">
          <joint name="hip_1" type="hinge" axis="0 0 1" range="-30 30"/>
          <geom name="left_leg" fromto="0 0 0 0.2 0.2 0"/>
          <body name="front_left_foot" pos="0.2 0.2 0">
            <joint name="ankle_1" type="hinge" axis="-1 1 0" range="30 70"/>
            <geom name="left_ankle" fromto="0 0 0 0.4 0.4 0"/>
            <site name="left_foot_touch" pos="0.4 0.4 0" size="0.12" type="sphere" rgba="0 0 0 0"/>
          </body>
        </body>
      </body>
      <body name="front_right_leg">
        <geom name="aux_2" fromto="0 0 0 -0.2 0.2 0"/>
        <body name="aux_2" pos="-0.2 0.2 0">
          <joint name="hip_2" type="hinge" axis="0 0 1" range="-30 30"/>
          <geom name="right_leg" fromto="0 0 0 -0.2 0.2 0"/>
          <body name="front_right_foot" pos="-0.2 0.2 0">
            <joint name="ankle_2" type="hinge" axis="1 1 0" range="-70 -30"/>
            <geom name="right_ankle" fromto="0 0 0 -0.4 0.4 0"/>
            <site name="right_foot_touch" pos="-0.4 0.4 0" size="0.12" type="sphere" rgba="0 0 0 0"/>
          </body>
        </body>
      </body>
      <body name="back_leg">
        <geom name="aux_3" fromto="0 0 0 -0.2 -0.2 0"/>
        <body name="aux_3" pos="-0.2 -0.2 0">
          <joint name="hip_3" type="hinge" axis="0 0 1" range="-30 30"/>
          <geom name="back_leg" fromto="0 0 0 -0.2 -0.2 0"/>
          <body name="back_left_foot" pos="-0.2 -0.2 0">
            <joint name="ankle_3" type="hinge" axis="-1 1 0" range="-70 -30"/>
            <geom name="third_ankle" fromto="0 0 0 -0.4 -0.4 0"/>
            <site name="third_foot_touch" pos="-0.4 -0.4 0" size="0.12" type="sphere" rgba="0 0 0 0"/>
          </body>
        </body>
      </body>
      <body name="right_back_leg">
        <geom name="aux_4" fromto="0 0 0 0.2 -0.2 0"/>
        <body name="aux_4" pos="0.2 -0.2 0">
          <joint name="hip_4" type="hinge" axis="0 0 1" range="-30 30"/>
          <geom name="rightback_leg" fromto="0 0 0 0.2 -0.2 0"/>
          <body name="back_right_foot" pos="0.2 -0.2 0">
            <joint name="ankle_4" type="hinge" axis="1 1 0" range="30 70"/>
            <geom name="fourth_ankle" fromto="0 0 0 0.4 -0.4 0"/>
            <site name="fourth_foot_touch" pos="0.4 -0.4 0" size="0.12" type="sphere" rgba="0 0 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="hip_4" joint="hip_4"/>
    <motor name="ankle_4" joint="ankle_4"/>
    <motor name="hip_1" joint="hip_1"/>
    <motor name="ankle_1" joint="ankle_1"/>
    <motor name="hip_2" joint="hip_2"/>
    <motor name="ankle_2" joint="ankle_2"/>
    <motor name="hip_3" joint="hip_3"/>
    <motor name="ankle_3" joint="ankle_3"/>
  </actuator>
  <sensor>
    <touch name="left_foot_touch" site="left_foot_touch"/>
    <touch name="right_foot_touch" site="right_foot_touch"/>
    <touch name="third_foot_touch" site="third_foot_touch"/>
    <touch name="fourth_foot_touch" site="fourth_foot_touch"/>
  </sensor>
</mujoco>
