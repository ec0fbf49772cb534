<!-- Unitree H1 humanoid in direct joint-torque control, for batched simulation.
     Physical figures (masses, inertias, link offsets, joint axes and ranges,
     damping, armature, torque limits) follow the H1 model of MuJoCo Menagerie;
     collision primitives only, no meshes. The arms are held at their zero
     pose, welded to the torso with their masses kept; 11 torque motors drive
     the torso and each leg's hip yaw, roll and pitch, knee and ankle, ctrl in
     [-1, 1] times the gear (the torque limit in N m). Contacts: every geom with
     the floor, and the left leg with the right leg (contype / conaffinity);
     the body, arms and one leg's own links never touch each other. -->
<mujoco model="h1">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" cone="elliptic" impratio="100" iterations="10" ls_iterations="20"/>

  <default>
    <default class="h1">
      <geom contype="0" conaffinity="1" friction="1.0" margin="0.001" rgba="0.25 0.28 0.32 1"/>
      <joint damping="1" armature="0.1"/>
      <site group="4" rgba="0.5 0.5 0.5 0.3"/>
      <default class="hip_yaw">
        <joint axis="0 0 1" range="-0.43 0.43"/>
      </default>
      <default class="hip_roll">
        <joint axis="1 0 0" range="-0.43 0.43"/>
      </default>
      <default class="hip_pitch">
        <joint axis="0 1 0" range="-1.57 1.57"/>
      </default>
      <default class="knee">
        <joint axis="0 1 0" range="-0.26 2.05"/>
      </default>
      <default class="ankle">
        <joint axis="0 1 0" range="-0.87 0.52"/>
      </default>
      <default class="body">
        <geom contype="0" conaffinity="1"/>
      </default>
      <!-- left leg: contype 2, touches the floor (1) and the right leg (4) -->
      <default class="leg_left">
        <geom contype="2" conaffinity="5"/>
        <default class="leg_left_foot">
          <geom type="box" size="0.1025 0.035 0.014" pos="0.0525 0 -0.056" rgba="0.9 0.5 0.1 1"/>
        </default>
      </default>
      <default class="leg_right">
        <geom contype="4" conaffinity="3"/>
        <default class="leg_right_foot">
          <geom type="box" size="0.1025 0.035 0.014" pos="0.0525 0 -0.056" rgba="0.9 0.5 0.1 1"/>
        </default>
      </default>
      <default class="touch">
        <site type="box" size="0.105 0.038 0.02" pos="0.0525 0 -0.056"/>
      </default>
      <default class="motor_hip">
        <motor ctrlrange="-1 1" gear="200"/>
      </default>
      <default class="motor_knee">
        <motor ctrlrange="-1 1" gear="300"/>
      </default>
      <default class="motor_ankle">
        <motor ctrlrange="-1 1" gear="40"/>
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

    <body name="pelvis" pos="0 0 1.0" childclass="h1">
      <camera name="track" mode="trackcom" pos="0.9 -3.2 0.2" xyaxes="0.96 0.27 0 -0.05 0.18 0.98"/>
      <freejoint name="root"/>
      <inertial pos="-0.0002 4e-05 -0.04522" quat="0.498303 0.499454 -0.500496 0.501741" mass="5.39"
                diaginertia="0.0490211 0.0445821 0.00824619"/>
      <geom name="pelvis" class="body" type="box" size="0.06 0.12 0.05" pos="0 0 -0.06"/>
      <body name="left_hip_yaw_link" pos="0 0.0875 -0.1742">
        <inertial pos="-0.04923 0.0001 0.0072" quat="0.69699 0.219193 0.233287 0.641667" mass="2.244"
                  diaginertia="0.00304494 0.00296885 0.00189201"/>
        <joint name="left_hip_yaw" class="hip_yaw"/>
        <body name="left_hip_roll_link" pos="0.039468 0 0">
          <inertial pos="-0.0058 -0.00319 -9e-05" quat="0.0438242 0.70721 -0.0729075 0.701867" mass="2.232"
                    diaginertia="0.00243264 0.00225325 0.00205492"/>
          <joint name="left_hip_roll" class="hip_roll"/>
          <body name="left_hip_pitch_link" pos="0 0.11536 0">
            <inertial pos="0.00746 -0.02346 -0.08193" quat="0.979828 0.0513522 -0.0169854 -0.192382" mass="4.152"
                      diaginertia="0.0829503 0.0821457 0.00510909"/>
            <joint name="left_hip_pitch" class="hip_pitch"/>
            <geom name="left_thigh" class="leg_left" type="capsule" size="0.045" fromto="0.01 0 -0.06 0.015 0 -0.36"/>
            <body name="left_knee_link" pos="0 0 -0.4">
              <inertial pos="-0.00136 -0.00512 -0.1384" quat="0.626132 -0.034227 -0.0416277 0.777852" mass="1.721"
                        diaginertia="0.0125237 0.0123104 0.0019428"/>
              <joint name="left_knee" class="knee"/>
              <geom name="left_shin" class="leg_left" type="capsule" size="0.035" fromto="0.015 0 -0.04 0.02 0 -0.34"/>
              <body name="left_ankle_link" pos="0 0 -0.4">
                <inertial pos="0.06722 0.00015 -0.04497" quat="0.489101 0.503197 0.565782 0.432972" mass="0.446"
                          diaginertia="0.00220848 0.00218961 0.000214202"/>
                <joint name="left_ankle" class="ankle"/>
                <geom name="left_foot" class="leg_left_foot"/>
                <site name="left_foot_touch" class="touch"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="right_hip_yaw_link" pos="0 -0.0875 -0.1742">
        <inertial pos="-0.04923 -0.0001 0.0072" quat="0.641667 0.233287 0.219193 0.69699" mass="2.244"
                  diaginertia="0.00304494 0.00296885 0.00189201"/>
        <joint name="right_hip_yaw" class="hip_yaw"/>
        <body name="right_hip_roll_link" pos="0.039468 0 0">
          <inertial pos="-0.0058 0.00319 -9e-05" quat="-0.0438242 0.70721 0.0729075 0.701867" mass="2.232"
                    diaginertia="0.00243264 0.00225325 0.00205492"/>
          <joint name="right_hip_roll" class="hip_roll"/>
          <body name="right_hip_pitch_link" pos="0 -0.11536 0">
            <inertial pos="0.00746 0.02346 -0.08193" quat="0.979828 -0.0513522 -0.0169854 0.192382" mass="4.152"
                      diaginertia="0.0829503 0.0821457 0.00510909"/>
            <joint name="right_hip_pitch" class="hip_pitch"/>
            <geom name="right_thigh" class="leg_right" type="capsule" size="0.045" fromto="0.01 0 -0.06 0.015 0 -0.36"/>
            <body name="right_knee_link" pos="0 0 -0.4">
              <inertial pos="-0.00136 0.00512 -0.1384" quat="0.777852 -0.0416277 -0.034227 0.626132" mass="1.721"
                        diaginertia="0.0125237 0.0123104 0.0019428"/>
              <joint name="right_knee" class="knee"/>
              <geom name="right_shin" class="leg_right" type="capsule" size="0.035" fromto="0.015 0 -0.04 0.02 0 -0.34"/>
              <body name="right_ankle_link" pos="0 0 -0.4">
                <inertial pos="0.06722 -0.00015 -0.04497" quat="0.432972 0.565782 0.503197 0.489101" mass="0.446"
                          diaginertia="0.00220848 0.00218961 0.000214202"/>
                <joint name="right_ankle" class="ankle"/>
                <geom name="right_foot" class="leg_right_foot"/>
                <site name="right_foot_touch" class="touch"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="torso_link">
        <inertial pos="0.000489 0.002797 0.20484" quat="0.999989 -0.00130808 -0.00282289 -0.00349105" mass="17.789"
                  diaginertia="0.487315 0.409628 0.127837"/>
        <joint name="torso" axis="0 0 1" range="-2.35 2.35"/>
        <geom name="torso" class="body" type="box" size="0.08 0.11 0.2" pos="0 0 0.25"/>
        <geom name="head" class="body" type="sphere" size="0.08" pos="0.045 0 0.66"/>
        <body name="left_shoulder_pitch_link" pos="0.0055 0.15535 0.42999" quat="0.976296 0.216438 0 0">
          <inertial pos="0.005045 0.053657 -0.015715" quat="0.814858 0.579236 -0.0201072 -0.00936488" mass="1.033"
                    diaginertia="0.00129936 0.000987113 0.000858198"/>
          <body name="left_shoulder_roll_link" pos="-0.0055 0.0565 -0.0165" quat="0.976296 -0.216438 0 0">
            <inertial pos="0.000679 0.00115 -0.094076" quat="0.732491 0.00917179 0.0766656 0.676384" mass="0.793"
                      diaginertia="0.00170388 0.00158256 0.00100336"/>
            <body name="left_shoulder_yaw_link" pos="0 0 -0.1343">
              <inertial pos="0.01365 0.002767 -0.16266" quat="0.703042 -0.0331229 -0.0473362 0.708798" mass="0.839"
                        diaginertia="0.00408038 0.00370367 0.000622687"/>
              <geom name="left_upper_arm" class="body" type="capsule" size="0.035" fromto="0 0 0.05 0 0 -0.2"/>
              <body name="left_elbow_link" pos="0.0185 0 -0.198">
                <inertial pos="0.15908 -0.000144 -0.015776" quat="0.0765232 0.720327 0.0853116 0.684102" mass="0.669"
                          diaginertia="0.00601829 0.00600579 0.000408305"/>
                <geom name="left_forearm" class="body" type="capsule" size="0.03" fromto="0 0 0 0.28 0 -0.015"/>
              </body>
            </body>
          </body>
        </body>
        <body name="right_shoulder_pitch_link" pos="0.0055 -0.15535 0.42999" quat="0.976296 -0.216438 0 0">
          <inertial pos="0.005045 -0.053657 -0.015715" quat="0.579236 0.814858 0.00936488 0.0201072" mass="1.033"
                    diaginertia="0.00129936 0.000987113 0.000858198"/>
          <body name="right_shoulder_roll_link" pos="-0.0055 -0.0565 -0.0165" quat="0.976296 0.216438 0 0">
            <inertial pos="0.000679 -0.00115 -0.094076" quat="0.676384 0.0766656 0.00917179 0.732491" mass="0.793"
                      diaginertia="0.00170388 0.00158256 0.00100336"/>
            <body name="right_shoulder_yaw_link" pos="0 0 -0.1343">
              <inertial pos="0.01365 -0.002767 -0.16266" quat="0.708798 -0.0473362 -0.0331229 0.703042" mass="0.839"
                        diaginertia="0.00408038 0.00370367 0.000622687"/>
              <geom name="right_upper_arm" class="body" type="capsule" size="0.035" fromto="0 0 0.05 0 0 -0.2"/>
              <body name="right_elbow_link" pos="0.0185 0 -0.198">
                <inertial pos="0.15908 0.000144 -0.015776" quat="-0.0765232 0.720327 -0.0853116 0.684102" mass="0.669"
                          diaginertia="0.00601829 0.00600579 0.000408305"/>
                <geom name="right_forearm" class="body" type="capsule" size="0.03" fromto="0 0 0 0.28 0 -0.015"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="left_hip_yaw" joint="left_hip_yaw" class="motor_hip"/>
    <motor name="left_hip_roll" joint="left_hip_roll" class="motor_hip"/>
    <motor name="left_hip_pitch" joint="left_hip_pitch" class="motor_hip"/>
    <motor name="left_knee" joint="left_knee" class="motor_knee"/>
    <motor name="left_ankle" joint="left_ankle" class="motor_ankle"/>
    <motor name="right_hip_yaw" joint="right_hip_yaw" class="motor_hip"/>
    <motor name="right_hip_roll" joint="right_hip_roll" class="motor_hip"/>
    <motor name="right_hip_pitch" joint="right_hip_pitch" class="motor_hip"/>
    <motor name="right_knee" joint="right_knee" class="motor_knee"/>
    <motor name="right_ankle" joint="right_ankle" class="motor_ankle"/>
    <motor name="torso" joint="torso" class="motor_hip"/>
  </actuator>

  <sensor>
    <touch name="left_foot_touch" site="left_foot_touch"/>
    <touch name="right_foot_touch" site="right_foot_touch"/>
  </sensor>
</mujoco>
