"""The quadruped "ant" of the Gymnasium Ant benchmark: its constants in one place.

The benchmark's figures: 8 torque motors of gear 150 (hip and ankle of each
leg, in the benchmark's actuator order), a 0.01 s physics step with 5 steps
per action (20 Hz), 1000-step episodes, the reward ``forward velocity +
1 (healthy) - 0.5 * sum(action^2)`` (the contact cost is off in its default),
an episode that ends when the torso leaves 0.2 to 1.0 m, and the start state
the model's pose plus noise of 0.1 on every coordinate and velocity.
"""

from lap_warp.sim.robot import RobotCfg

MODEL_XML = "robots/ant/ant.xml"
JOINT_NAMES = ("hip_4", "ankle_4", "hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3")
TRUNK_BODY = "torso"
FOOT_GEOMS = ("left_ankle", "right_ankle", "third_ankle", "fourth_ankle")
FOOT_TOUCH_SENSORS = ("left_foot_touch", "right_foot_touch", "third_foot_touch", "fourth_foot_touch")
STANDING_JOINT_POS = (0.0,) * 8  # the model's pose, the benchmark's start (its ankles' limits push them in range)
STANDING_HEIGHT = 0.75  # m, the torso in the model's pose
TIMESTEP, FRAME_SKIP = 0.01, 5
EPISODE_LENGTH = 1000
FORWARD_REWARD_WEIGHT, CTRL_COST_WEIGHT = 1.0, 0.5
HEALTHY_REWARD, HEALTHY_Z = 1.0, (0.2, 1.0)
RESET_NOISE = 0.1
FULL_ACTION_WEIGHT = 0.1  # the paper's w
HIDDEN_DIMS = (64, 64)  # the paper's policy


def robot_cfg() -> RobotCfg:
    """The benchmark's ant as a task's robot."""
    return RobotCfg(name="ant", model=MODEL_XML, joint_names=JOINT_NAMES, trunk_body=TRUNK_BODY,
                    foot_touch_sensors=FOOT_TOUCH_SENSORS, foot_geoms=FOOT_GEOMS,
                    standing_joint_pos=STANDING_JOINT_POS, standing_height=STANDING_HEIGHT)
