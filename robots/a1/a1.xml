<!-- Unitree A1 in direct joint-torque control, for batched simulation.
     Physical figures (masses, inertias, link geometry, joint axes and ranges,
     damping, armature, friction loss, motor gear) follow the A1 torque model of
     the latent-action-priors study; collision primitives only, no meshes.
     Only robot-floor contacts are generated (robot geoms: contype 0,
     conaffinity 1): self-collision of the legs is left out for speed. -->
<mujoco model="a1">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" cone="elliptic" impratio="100" iterations="10" ls_iterations="20"/>

  <default>
    <default class="a1">
      <geom contype="0" conaffinity="1" friction="0.6" margin="0.001" rgba="0.25 0.28 0.32 1"/>
      <joint axis="0 1 0" damping="2" armature="0.01" frictionloss="0.2"/>
      <motor ctrlrange="-1 1" gear="34"/>
      <default class="abduction">
        <joint axis="1 0 0" range="-0.802851 0.802851" damping="1"/>
      </default>
      <default class="hip">
        <joint range="-1.0472 4.18879"/>
      </default>
      <default class="knee">
        <joint range="-2.69653 -0.916298"/>
      </default>
      <default class="hip_left">
        <geom type="cylinder" size="0.04 0.04" quat="1 1 0 0" pos="0 0.055 0"/>
      </default>
      <default class="hip_right">
        <geom type="cylinder" size="0.04 0.04" quat="1 1 0 0" pos="0 -0.055 0"/>
      </default>
      <default class="thigh">
        <geom type="capsule" size="0.015"/>
      </default>
      <default class="calf">
        <geom type="capsule" size="0.01" rgba="0.15 0.15 0.15 1"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="0.02" pos="0 0 -0.2" priority="1" solimp="0.015 1 0.031"
              condim="6" friction="0.8 0.02 0.01" rgba="0.9 0.5 0.1 1"/>
      </default>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.62 0.65 0.68" width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="1 1" texuniform="true"/>
    <texture type="skybox" builtin="gradient" rgb1="0.55 0.65 0.8" rgb2="0.15 0.2 0.3" width="64" height="64"/>
  </asset>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <worldbody>
    <light name="sun" directional="true" pos="0 0 3" dir="0 0.3 -1" diffuse="0.8 0.8 0.8" castshadow="false"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="floor" contype="1" conaffinity="1" condim="3"/>

    <body name="trunk" pos="0 0 0.27" childclass="a1">
      <camera name="track" mode="trackcom" pos="0.6 -1.6 0.35" xyaxes="0.94 0.34 0 -0.05 0.14 0.99"/>
      <freejoint name="root"/>
      <inertial mass="4.713" pos="0 0.0041 -0.0005"
                fullinertia="0.0158533 0.0377999 0.0456542 -3.66e-05 -6.11e-05 -2.75e-05"/>
      <geom name="trunk" type="box" size="0.125 0.04 0.057" rgba="0.35 0.45 0.6 1"/>
      <geom type="cylinder" quat="1 0 1 0" pos="0 -0.04 0" size="0.058 0.125" rgba="0.35 0.45 0.6 1"/>
      <geom type="cylinder" quat="1 0 1 0" pos="0 0.04 0" size="0.058 0.125" rgba="0.35 0.45 0.6 1"/>
      <geom type="box" pos="0.25 0 0" size="0.005 0.06 0.05"/>
      <site name="imu" pos="0 0 0"/>

      <body name="FR_hip" pos="0.183 -0.047 0">
        <inertial mass="0.696" pos="-0.003311 -0.000635 3.1e-05" quat="0.507528 0.506268 0.491507 0.494499"
                  diaginertia="0.000807752 0.00055293 0.000468983"/>
        <joint class="abduction" name="FR_hip_joint"/>
        <geom class="hip_right"/>
        <body name="FR_thigh" pos="0 -0.08505 0">
          <inertial mass="1.013" pos="-0.003237 0.022327 -0.027326" quat="0.999125 -0.00256393 -0.0409531 -0.00806091"
                    diaginertia="0.00555739 0.00513936 0.00133944"/>
          <joint class="hip" name="FR_thigh_joint"/>
          <geom class="thigh" fromto="-0.02 0 0 -0.02 0 -0.16"/>
          <geom class="thigh" fromto="0 0 0 -0.02 0 -0.1"/>
          <geom class="thigh" fromto="-0.02 0 -0.16 0 0 -0.2"/>
          <body name="FR_calf" pos="0 0 -0.2">
            <inertial mass="0.226" pos="0.00472659 0 -0.131975" quat="0.706886 0.017653 0.017653 0.706886"
                      diaginertia="0.00340344 0.00339393 3.54834e-05"/>
            <joint class="knee" name="FR_calf_joint"/>
            <geom class="calf" fromto="0 0 0 0.02 0 -0.13"/>
            <geom class="calf" fromto="0.02 0 -0.13 0 0 -0.2"/>
            <geom class="foot" name="FR_foot"/>
            <site name="FR_foot" pos="0 0 -0.2" size="0.025"/>
          </body>
        </body>
      </body>

      <body name="FL_hip" pos="0.183 0.047 0">
        <inertial mass="0.696" pos="-0.003311 0.000635 3.1e-05" quat="0.494499 0.491507 0.506268 0.507528"
                  diaginertia="0.000807752 0.00055293 0.000468983"/>
        <joint class="abduction" name="FL_hip_joint"/>
        <geom class="hip_left"/>
        <body name="FL_thigh" pos="0 0.08505 0">
          <inertial mass="1.013" pos="-0.003237 -0.022327 -0.027326" quat="0.999125 0.00256393 -0.0409531 0.00806091"
                    diaginertia="0.00555739 0.00513936 0.00133944"/>
          <joint class="hip" name="FL_thigh_joint"/>
          <geom class="thigh" fromto="-0.02 0 0 -0.02 0 -0.16"/>
          <geom class="thigh" fromto="0 0 0 -0.02 0 -0.1"/>
          <geom class="thigh" fromto="-0.02 0 -0.16 0 0 -0.2"/>
          <body name="FL_calf" pos="0 0 -0.2">
            <inertial mass="0.226" pos="0.00472659 0 -0.131975" quat="0.706886 0.017653 0.017653 0.706886"
                      diaginertia="0.00340344 0.00339393 3.54834e-05"/>
            <joint class="knee" name="FL_calf_joint"/>
            <geom class="calf" fromto="0 0 0 0.02 0 -0.13"/>
            <geom class="calf" fromto="0.02 0 -0.13 0 0 -0.2"/>
            <geom class="foot" name="FL_foot"/>
            <site name="FL_foot" pos="0 0 -0.2" size="0.025"/>
          </body>
        </body>
      </body>

      <body name="RR_hip" pos="-0.183 -0.047 0">
        <inertial mass="0.696" pos="0.003311 -0.000635 3.1e-05" quat="0.491507 0.494499 0.507528 0.506268"
                  diaginertia="0.000807752 0.00055293 0.000468983"/>
        <joint class="abduction" name="RR_hip_joint"/>
        <geom class="hip_right"/>
        <body name="RR_thigh" pos="0 -0.08505 0">
          <inertial mass="1.013" pos="-0.003237 0.022327 -0.027326" quat="0.999125 -0.00256393 -0.0409531 -0.00806091"
                    diaginertia="0.00555739 0.00513936 0.00133944"/>
          <joint class="hip" name="RR_thigh_joint"/>
          <geom class="thigh" fromto="-0.02 0 0 -0.02 0 -0.16"/>
          <geom class="thigh" fromto="0 0 0 -0.02 0 -0.1"/>
          <geom class="thigh" fromto="-0.02 0 -0.16 0 0 -0.2"/>
          <body name="RR_calf" pos="0 0 -0.2">
            <inertial mass="0.226" pos="0.00472659 0 -0.131975" quat="0.706886 0.017653 0.017653 0.706886"
                      diaginertia="0.00340344 0.00339393 3.54834e-05"/>
            <joint class="knee" name="RR_calf_joint"/>
            <geom class="calf" fromto="0 0 0 0.02 0 -0.13"/>
            <geom class="calf" fromto="0.02 0 -0.13 0 0 -0.2"/>
            <geom class="foot" name="RR_foot"/>
            <site name="RR_foot" pos="0 0 -0.2" size="0.025"/>
          </body>
        </body>
      </body>

      <body name="RL_hip" pos="-0.183 0.047 0">
        <inertial mass="0.696" pos="0.003311 0.000635 3.1e-05" quat="0.506268 0.507528 0.494499 0.491507"
                  diaginertia="0.000807752 0.00055293 0.000468983"/>
        <joint class="abduction" name="RL_hip_joint"/>
        <geom class="hip_left"/>
        <body name="RL_thigh" pos="0 0.08505 0">
          <inertial mass="1.013" pos="-0.003237 -0.022327 -0.027326" quat="0.999125 0.00256393 -0.0409531 0.00806091"
                    diaginertia="0.00555739 0.00513936 0.00133944"/>
          <joint class="hip" name="RL_thigh_joint"/>
          <geom class="thigh" fromto="-0.02 0 0 -0.02 0 -0.16"/>
          <geom class="thigh" fromto="0 0 0 -0.02 0 -0.1"/>
          <geom class="thigh" fromto="-0.02 0 -0.16 0 0 -0.2"/>
          <body name="RL_calf" pos="0 0 -0.2">
            <inertial mass="0.226" pos="0.00472659 0 -0.131975" quat="0.706886 0.017653 0.017653 0.706886"
                      diaginertia="0.00340344 0.00339393 3.54834e-05"/>
            <joint class="knee" name="RL_calf_joint"/>
            <geom class="calf" fromto="0 0 0 0.02 0 -0.13"/>
            <geom class="calf" fromto="0.02 0 -0.13 0 0 -0.2"/>
            <geom class="foot" name="RL_foot"/>
            <site name="RL_foot" pos="0 0 -0.2" size="0.025"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor class="a1" name="FR_hip" joint="FR_hip_joint"/>
    <motor class="a1" name="FR_thigh" joint="FR_thigh_joint"/>
    <motor class="a1" name="FR_calf" joint="FR_calf_joint"/>
    <motor class="a1" name="FL_hip" joint="FL_hip_joint"/>
    <motor class="a1" name="FL_thigh" joint="FL_thigh_joint"/>
    <motor class="a1" name="FL_calf" joint="FL_calf_joint"/>
    <motor class="a1" name="RR_hip" joint="RR_hip_joint"/>
    <motor class="a1" name="RR_thigh" joint="RR_thigh_joint"/>
    <motor class="a1" name="RR_calf" joint="RR_calf_joint"/>
    <motor class="a1" name="RL_hip" joint="RL_hip_joint"/>
    <motor class="a1" name="RL_thigh" joint="RL_thigh_joint"/>
    <motor class="a1" name="RL_calf" joint="RL_calf_joint"/>
  </actuator>

  <sensor>
    <framequat name="trunk_quat" objtype="site" objname="imu"/>
    <gyro name="trunk_gyro" site="imu"/>
    <velocimeter name="trunk_linvel" site="imu"/>
    <touch name="FR_touch" site="FR_foot"/>
    <touch name="FL_touch" site="FL_foot"/>
    <touch name="RR_touch" site="RR_foot"/>
    <touch name="RL_touch" site="RL_foot"/>

  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0.27 1 0 0 0  0 0.9 -1.8  0 0.9 -1.8  0 0.9 -1.8  0 0.9 -1.8"/>
  </keyframe>
</mujoco>
