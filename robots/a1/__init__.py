"""Unitree A1 (torque control): every figure the tasks need, in one place, and its ``RobotCfg``."""
from lap_warp.sim.robot import RobotCfg
from robots import ROBOTS_DIR

MODEL_XML = ROBOTS_DIR / "a1" / "a1.xml"

LEGS = ("FR", "FL", "RR", "RL")
# Actuator order of the model: per leg abduction (hip), hip (thigh), knee (calf).
JOINT_NAMES = tuple(f"{leg}_{part}_joint" for leg in LEGS for part in ("hip", "thigh", "calf"))
FOOT_GEOMS = tuple(f"{leg}_foot" for leg in LEGS)
FOOT_TOUCH_SENSORS = tuple(f"{leg}_touch" for leg in LEGS)
TRUNK_BODY = "trunk"

MOTOR_GEAR = 34.0  # Nm per unit of ctrl; ctrl is in [-1, 1]
# Standing pose: abduction 0, hip 0.9 rad, knee -1.8 rad; the feet then touch the floor with the torso at 0.27 m.
STANDING_JOINT_POS = (0.0, 0.9, -1.8) * 4
STANDING_HEIGHT = 0.27

# Fall limits of the paper's A1 task.
MIN_TRUNK_HEIGHT = 0.19
MAX_ROLL = 0.2793
MAX_PITCH = 0.192

# The expert's PD gains (robots/a1/expert.py), also those of the position-control baseline.
EXPERT_KP = 60.0  # N m / rad
EXPERT_KD = 1.5  # N m s / rad
# Joint-target range of the position-control baseline around the standing pose (rad per unit of
# action): the expert's amplitudes, thigh 0.25 and calf 0.2; hip 0.1 (the trot sways it up to 0.093).
POSITION_SCALE = (0.1, 0.25, 0.2) * 4


def robot_cfg() -> RobotCfg:
    """The A1 as a task's robot."""
    return RobotCfg(name="a1", model="robots/a1/a1.xml", joint_names=JOINT_NAMES, trunk_body=TRUNK_BODY,
                    foot_touch_sensors=FOOT_TOUCH_SENSORS, foot_geoms=FOOT_GEOMS,
                    standing_joint_pos=STANDING_JOINT_POS, standing_height=STANDING_HEIGHT)
