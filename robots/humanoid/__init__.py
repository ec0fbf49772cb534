"""The humanoid of the Gymnasium Humanoid benchmark: its constants in one place.

The benchmark's figures: 17 torque motors (abdomen, hips, knees, shoulders
and elbows, in the benchmark's actuator order), a 0.003 s physics step with 5
steps per action (67 Hz), 1000-step episodes, the reward ``1.25 * the forward
velocity of the centre of mass + 5 (healthy) - 0.1 * sum(ctrl^2)``, an
episode that ends when the torso leaves 1.0 to 2.0 m, and the start state
the model's pose plus uniform noise of 0.01 on every coordinate and velocity.
The benchmark's ctrl is in [-0.4, 0.4]; here the motors take [-1, 1] with the
gears scaled by 0.4, so its control cost weight becomes 0.1 * 0.4^2.
"""

from lap_warp.sim.robot import RobotCfg

MODEL_XML = "robots/humanoid/humanoid.xml"
JOINT_NAMES = ("abdomen_y", "abdomen_z", "abdomen_x", "right_hip_x", "right_hip_z", "right_hip_y", "right_knee",
               "left_hip_x", "left_hip_z", "left_hip_y", "left_knee", "right_shoulder1", "right_shoulder2",
               "right_elbow", "left_shoulder1", "left_shoulder2", "left_elbow")
TRUNK_BODY = "torso"
FOOT_GEOMS = ("left_foot", "right_foot")
FOOT_TOUCH_SENSORS = ("left_foot_touch", "right_foot_touch")
STANDING_JOINT_POS = (0.0,) * 17  # the model's pose, the benchmark's start (the knees' limits bend them)
STANDING_HEIGHT = 1.4  # m, the torso in the model's pose
TIMESTEP, FRAME_SKIP = 0.003, 5
EPISODE_LENGTH = 1000
BENCH_CTRL_RANGE = 0.4
FORWARD_REWARD_WEIGHT, CTRL_COST_WEIGHT = 1.25, 0.1 * BENCH_CTRL_RANGE**2
HEALTHY_REWARD, HEALTHY_Z = 5.0, (1.0, 2.0)
RESET_NOISE = 0.01
FULL_ACTION_WEIGHT = 0.5  # the paper's w
HIDDEN_DIMS = (512, 512)  # the paper's policy


def robot_cfg() -> RobotCfg:
    """The benchmark's humanoid as a task's robot."""
    return RobotCfg(name="humanoid", model=MODEL_XML, joint_names=JOINT_NAMES, trunk_body=TRUNK_BODY,
                    foot_touch_sensors=FOOT_TOUCH_SENSORS, foot_geoms=FOOT_GEOMS,
                    standing_joint_pos=STANDING_JOINT_POS, standing_height=STANDING_HEIGHT)
