<!-- The humanoid of the Gymnasium Humanoid benchmark, written for lap-warp from that benchmark's
     published figures: capsule and sphere bodies at water density (1000), the joint axes, ranges,
     stiffness, damping and armature, 17 motors in the benchmark's order with its gears, a 0.003 s
     timestep (the task steps 5 of them per action), self-collision on, floor friction 1.
     Differences, for the batched simulation: the motors take commands in [-1, 1] with the gears
     scaled by 0.4 (the benchmark's ctrl range is +-0.4, so the torques are the same); the
     integrator is MuJoCo's semi-implicit Euler, not RK4 (four forward passes per sub-step);
     the two hip-knee fixed tendons, which carry no force, are left out; a touch site on each foot. -->
<mujoco model="humanoid">
  <compiler angle="degree" inertiafromgeom="true" autolimits="true"/>
  <option timestep="0.003" gravity="0 0 -9.81"/>
  <default>
    <joint armature="1" damping="1" limited="true"/>
    <geom type="capsule" density="1000" condim="1" contype="1" conaffinity="1" margin="0.001"
          rgba="0.8 0.6 0.4 1"/>
    <motor ctrlrange="-1 1"/>
    <default class="damped">
      <joint damping="5"/>
    </default>
  </default>
  <visual>
    <global offwidth="1280" offheight="960"/>
  </visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.125" condim="3" friction="1 0.1 0.1" rgba="0.35 0.4 0.45 1"/>
    <body name="torso" pos="0 0 1.4">
      <camera name="track" mode="trackcom" pos="0 -4 0" xyaxes="1 0 0 0 0 1"/>
      <freejoint name="root"/>
      <geom name="torso1" fromto="0 -0.07 0 0 0.07 0" size="0.07"/>
      <geom name="head" type="sphere" pos="0 0 0.19" size="0.09"/>
      <geom name="uwaist" fromto="-0.01 -0.06 -0.12 -0.01 0.06 -0.12" size="0.06"/>
      <body name="lwaist" pos="-0.01 0 -0.26" quat="1 0 -0.002 0">
        <geom name="lwaist" fromto="0 -0.06 0 0 0.06 0" size="0.06"/>
        <joint name="abdomen_z" class="damped" type="hinge" pos="0 0 0.065" axis="0 0 1" range="-45 45" stiffness="20"
               armature="0.02"/>
        <joint name="abdomen_y" class="damped" type="hinge" pos="0 0 0.065" axis="0 1 0" range="-75 30" stiffness="10"
               armature="0.02"/>
        <body name="pelvis" pos="0 0 -0.165" quat="1 0 -0.002 0">
          <joint name="abdomen_x" class="damped" type="hinge" pos="0 0 0.1" axis="1 0 0" range="-35 35" stiffness="10"
                 armature="0.02"/>
          <geom name="butt" fromto="-0.02 -0.07 0 -0.02 0.07 0" size="0.09"/>
          <body name="right_thigh" pos="0 -0.1 -0.04">
            <joint name="right_hip_x" class="damped" type="hinge" axis="1 0 0" range="-25 5" stiffness="10"
                   armature="0.01"/>
            <joint name="right_hip_z" class="damped" type="hinge" axis="0 0 1" range="-60 35" stiffness="10"
                   armature="0.01"/>
            <joint name="right_hip_y" class="damped" type="hinge" axis="0 1 0" range="-110 20" stiffness="20"
                   armature="0.008"/>
            <geom name="right_thigh1" fromto="0 0 0 0 0.01 -0.34" size="0.06"/>
            <body name="right_shin" pos="0 0.01 -0.403">
              <joint name="right_knee" type="hinge" pos="0 0 0.02" axis="0 -1 0" range="-160 -2" armature="0.006"/>
              <geom name="right_shin1" fromto="0 0 0 0 0 -0.3" size="0.049"/>
              <body name="right_foot" pos="0 0 -0.45">
                <geom name="right_foot" type="sphere" pos="0 0 0.1" size="0.075"/>
                <site name="right_foot_touch" type="sphere" pos="0 0 0.1" size="0.085" rgba="0 0 0 0"/>
              </body>
            </body>
          </body>
          <body name="left_thigh" pos="0 0.1 -0.04">
            <joint name="left_hip_x" class="damped" type="hinge" axis="-1 0 0" range="-25 5" stiffness="10"
                   armature="0.01"/>
            <joint name="left_hip_z" class="damped" type="hinge" axis="0 0 -1" range="-60 35" stiffness="10"
                   armature="0.01"/>
            <joint name="left_hip_y" class="damped" type="hinge" axis="0 1 0" range="-110 20" stiffness="20"
                   armature="0.01"/>
            <geom name="left_thigh1" fromto="0 0 0 0 -0.01 -0.34" size="0.06"/>
            <body name="left_shin" pos="0 -0.01 -0.403">
              <joint name="left_knee" type="hinge" pos="0 0 0.02" axis="0 -1 0" range="-160 -2" stiffness="1"
                     armature="0.006"/>
              <geom name="left_shin1" fromto="0 0 0 0 0 -0.3" size="0.049"/>
              <body name="left_foot" pos="0 0 -0.45">
                <geom name="left_foot" type="sphere" pos="0 0 0.1" size="0.075"/>
                <site name="left_foot_touch" type="sphere" pos="0 0 0.1" size="0.085" rgba="0 0 0 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="right_upper_arm" pos="0 -0.17 0.06">
        <joint name="right_shoulder1" type="hinge" axis="2 1 1" range="-85 60" stiffness="1" armature="0.0068"/>
        <joint name="right_shoulder2" type="hinge" axis="0 -1 1" range="-85 60" stiffness="1" armature="0.0051"/>
        <geom name="right_uarm1" fromto="0 0 0 0.16 -0.16 -0.16" size="0.04"/>
        <body name="right_lower_arm" pos="0.18 -0.18 -0.18">
          <joint name="right_elbow" type="hinge" axis="0 -1 1" range="-90 50" armature="0.0028"/>
          <geom name="right_larm" fromto="0.01 0.01 0.01 0.17 0.17 0.17" size="0.031"/>
          <geom name="right_hand" type="sphere" pos="0.18 0.18 0.18" size="0.04"/>
        </body>
      </body>
      <body name="left_upper_arm" pos="0 0.17 0.06">
        <joint name="left_shoulder1" type="hinge" axis="2 -1 1" range="-60 85" stiffness="1" armature="0.0068"/>
        <joint name="left_shoulder2" type="hinge" axis="0 1 1" range="-60 85" stiffness="1" armature="0.0051"/>
        <geom name="left_uarm1" fromto="0 0 0 0.16 0.16 -0.16" size="0.04"/>
        <body name="left_lower_arm" pos="0.18 0.18 -0.18">
          <joint name="left_elbow" type="hinge" axis="0 -1 -1" range="-90 50" armature="0.0028"/>
          <geom name="left_larm" fromto="0.01 -0.01 0.01 0.17 -0.17 0.17" size="0.031"/>
          <geom name="left_hand" type="sphere" pos="0.18 -0.18 0.18" size="0.04"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="abdomen_y" joint="abdomen_y" gear="40"/>
    <motor name="abdomen_z" joint="abdomen_z" gear="40"/>
    <motor name="abdomen_x" joint="abdomen_x" gear="40"/>
    <motor name="right_hip_x" joint="right_hip_x" gear="40"/>
    <motor name="right_hip_z" joint="right_hip_z" gear="40"/>
    <motor name="right_hip_y" joint="right_hip_y" gear="120"/>
    <motor name="right_knee" joint="right_knee" gear="80"/>
    <motor name="left_hip_x" joint="left_hip_x" gear="40"/>
    <motor name="left_hip_z" joint="left_hip_z" gear="40"/>
    <motor name="left_hip_y" joint="left_hip_y" gear="120"/>
    <motor name="left_knee" joint="left_knee" gear="80"/>
    <motor name="right_shoulder1" joint="right_shoulder1" gear="10"/>
    <motor name="right_shoulder2" joint="right_shoulder2" gear="10"/>
    <motor name="right_elbow" joint="right_elbow" gear="10"/>
    <motor name="left_shoulder1" joint="left_shoulder1" gear="10"/>
    <motor name="left_shoulder2" joint="left_shoulder2" gear="10"/>
    <motor name="left_elbow" joint="left_elbow" gear="10"/>
  </actuator>
  <sensor>
    <touch name="left_foot_touch" site="left_foot_touch"/>
    <touch name="right_foot_touch" site="right_foot_touch"/>
  </sensor>
</mujoco>
