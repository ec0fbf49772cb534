"""The planar half-cheetah of the Gymnasium HalfCheetah benchmark: its constants in one place.

The benchmark's figures: 6 torque motors (gears 120, 90, 60, 120, 60, 30), a
0.01 s physics step with 5 steps per action (20 Hz), 1000-step episodes, the
reward ``forward velocity - 0.1 * sum(action^2)``, no termination, and the
start state the model's pose plus uniform noise of 0.1 on every coordinate
and noise of 0.1 on every velocity.
"""

from lap_warp.sim.robot import RobotCfg

MODEL_XML = "robots/halfcheetah/halfcheetah.xml"
JOINT_NAMES = ("bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot")
TRUNK_BODY = "torso"
FOOT_GEOMS = ("bfoot", "ffoot")
FOOT_TOUCH_SENSORS = ("bfoot_touch", "ffoot_touch")
STANDING_JOINT_POS = (0.0,) * 6  # the model's pose: the benchmark's start, before noise
TIMESTEP, FRAME_SKIP = 0.01, 5
EPISODE_LENGTH = 1000
FORWARD_REWARD_WEIGHT, CTRL_COST_WEIGHT = 1.0, 0.1
RESET_NOISE = 0.1
HEALTHY_REWARD, HEALTHY_Z = 0.0, None  # the cheetah has neither: it cannot fall
FULL_ACTION_WEIGHT = 0.1  # the paper's w
HIDDEN_DIMS = (64, 64)  # the paper's policy


def robot_cfg() -> RobotCfg:
    """The benchmark's halfcheetah as a task's robot."""
    return RobotCfg(name="halfcheetah", model=MODEL_XML, joint_names=JOINT_NAMES, trunk_body=TRUNK_BODY,
                    foot_touch_sensors=FOOT_TOUCH_SENSORS, foot_geoms=FOOT_GEOMS,
                    standing_joint_pos=STANDING_JOINT_POS, standing_height=0.0)
