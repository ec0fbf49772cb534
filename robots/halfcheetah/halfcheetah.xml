<!-- The planar half-cheetah of the Gymnasium HalfCheetah benchmark, written for lap-warp from
     that benchmark's published figures: capsule bodies of radius 0.046, masses from the geometry
     at the density (660.88) that gives the benchmark's total of 14 kg, the joint ranges,
     stiffness and damping, armature 0.1, the soft contact and limit parameters, the motor gears,
     a 0.01 s timestep (the task steps 5 of them per action) and floor friction 0.4. -->
<mujoco model="halfcheetah">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.01" gravity="0 0 -9.81"/>
  <default>
    <joint armature="0.1" damping="0.01" limited="true" solimplimit="0 0.8 0.03" solreflimit="0.02 1"/>
    <geom type="capsule" size="0.046" density="660.88" friction="0.4 0.1 0.1" contype="1" conaffinity="0"
          condim="3" solimp="0 0.8 0.01" solref="0.02 1" rgba="0.75 0.6 0.45 1"/>
    <motor ctrlrange="-1 1"/>
    <default class="leg">
      <geom rgba="0.55 0.45 0.35 1"/>
    </default>
  </default>
  <visual>
    <global offwidth="1280" offheight="960"/>
  </visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.1" pos="0 0 0" friction="0.4 0.1 0.1" contype="0" conaffinity="1"
          rgba="0.35 0.4 0.45 1"/>
    <body name="torso" pos="0 0 0.7">
      <camera name="track" mode="trackcom" pos="0 -3 0.3" xyaxes="1 0 0 0 0 1"/>
      <joint name="rootx" type="slide" axis="1 0 0" limited="false" armature="0" damping="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" limited="false" armature="0" damping="0"/>
      <joint name="rooty" type="hinge" axis="0 1 0" limited="false" armature="0" damping="0"/>
      <geom name="torso" fromto="-0.5 0 0 0.5 0 0"/>
      <geom name="head" pos="0.6 0 0.1" axisangle="0 1 0 0.87" size="0.046 0.15"/>
      <body name="bthigh" pos="-0.5 0 0">
        <joint name="bthigh" type="hinge" axis="0 1 0" range="-0.52 1.05" stiffness="240" damping="6"/>
        <geom name="bthigh" class="leg" pos="0.1 0 -0.13" axisangle="0 1 0 -3.8" size="0.046 0.145"/>
        <body name="bshin" pos="0.16 0 -0.25">
          <joint name="bshin" type="hinge" axis="0 1 0" range="-0.785 0.785" stiffness="180" damping="4.5"/>
          <geom name="bshin" class="leg" pos="-0.14 0 -0.07" axisangle="0 1 0 -2.03" size="0.046 0.15"/>
          <body name="bfoot" pos="-0.28 0 -0.14">
            <joint name="bfoot" type="hinge" axis="0 1 0" range="-0.4 0.785" stiffness="120" damping="3"/>
            <geom name="bfoot" class="leg" pos="0.03 0 -0.097" axisangle="0 1 0 -0.27" size="0.046 0.094"/>
            <site name="bfoot_touch" pos="0.03 0 -0.097" size="0.07" type="sphere" rgba="0 0 0 0"/>
          </body>
        </body>
      </body>
      <body name="fthigh" pos="0.5 0 0">
        <joint name="fthigh" type="hinge" axis="0 1 0" range="-1 0.7" stiffness="180" damping="4.5"/>
        <geom name="fthigh" class="leg" pos="-0.07 0 -0.12" axisangle="0 1 0 0.52" size="0.046 0.133"/>
        <body name="fshin" pos="-0.14 0 -0.24">
          <joint name="fshin" type="hinge" axis="0 1 0" range="-1.2 0.87" stiffness="120" damping="3"/>
          <geom name="fshin" class="leg" pos="0.065 0 -0.09" axisangle="0 1 0 -0.6" size="0.046 0.106"/>
          <body name="ffoot" pos="0.13 0 -0.18">
            <joint name="ffoot" type="hinge" axis="0 1 0" range="-0.5 0.5" stiffness="60" damping="1.5"/>
            <geom name="ffoot" class="leg" pos="0.045 0 -0.07" axisangle="0 1 0 -0.6" size="0.046 0.07"/>
            <site name="ffoot_touch" pos="0.045 0 -0.07" size="0.06" type="sphere" rgba="0 0 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="bthigh" joint="bthigh" gear="120"/>
    <motor name="bshin" joint="bshin" gear="90"/>
    <motor name="bfoot" joint="bfoot" gear="60"/>
    <motor name="fthigh" joint="fthigh" gear="120"/>
    <motor name="fshin" joint="fshin" gear="60"/>
    <motor name="ffoot" joint="ffoot" gear="30"/>
  </actuator>
  <sensor>
    <touch name="bfoot_touch" site="bfoot_touch"/>
    <touch name="ffoot_touch" site="ffoot_touch"/>
  </sensor>
</mujoco>
