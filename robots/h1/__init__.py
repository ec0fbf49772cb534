"""Unitree H1 humanoid (torque control, arms held): every figure the tasks need, in one place,
and its ``RobotCfg``."""
from lap_warp.sim.robot import RobotCfg
from robots import ROBOTS_DIR

MODEL_XML = ROBOTS_DIR / "h1" / "h1.xml"

SIDES = ("left", "right")
LEG_JOINTS = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle")
# Actuator order of the model: the left leg, the right leg, then the torso.
JOINT_NAMES = tuple(f"{side}_{j}" for side in SIDES for j in LEG_JOINTS) + ("torso",)
FOOT_GEOMS = tuple(f"{side}_foot" for side in SIDES)
FOOT_TOUCH_SENSORS = tuple(f"{side}_foot_touch" for side in SIDES)
TRUNK_BODY = "pelvis"
TORSO_BODY = "torso_link"

# N m per unit of ctrl (ctrl in [-1, 1]): hips 200, knee 300, ankle 40; torso 200.
MOTOR_GEAR = (200.0, 200.0, 200.0, 300.0, 40.0) * 2 + (200.0,)
# Standing pose: a slight knee bend, the feet flat (hip pitch + knee + ankle = 0) and
# under the centre of mass; the soles touch the floor with the pelvis at this height.
STANDING_JOINT_POS = (0.0, 0.0, -0.1, 0.4, -0.3) * 2 + (0.0,)
STANDING_HEIGHT = 1.024

# A stiff PD hold of the standing pose (N m / rad, N m s / rad): it stands without a policy.
HOLD_KP = (600.0, 600.0, 600.0, 600.0, 600.0) * 2 + (600.0,)
HOLD_KD = (12.0, 12.0, 12.0, 12.0, 6.0) * 2 + (12.0,)
# The expert's PD gains for walking, softer, the balance left to its policy.
WALK_KP = (150.0, 150.0, 200.0, 250.0, 40.0) * 2 + (300.0,)
WALK_KD = (3.0, 3.0, 4.0, 5.0, 2.0) * 2 + (6.0,)

# Fall limits of the paper's H1 task: the pelvis height within [-0.3, +0.1] m of the
# standing height; pitch within [-15, +40] degrees (forward lean positive, MuJoCo's
# convention), roll within [-15, +22] degrees, |yaw| up to 22 degrees.
HEIGHT_BAND = (-0.3, 0.1)
PITCH_RANGE_DEG = (-15.0, 40.0)
ROLL_RANGE_DEG = (-15.0, 22.0)
MAX_YAW_DEG = 22.0

TARGET_SPEED = 1.25  # m/s forward


def robot_cfg() -> RobotCfg:
    """The H1 as a task's robot."""
    return RobotCfg(name="h1", model="robots/h1/h1.xml", joint_names=JOINT_NAMES, trunk_body=TRUNK_BODY,
                    foot_touch_sensors=FOOT_TOUCH_SENSORS, foot_geoms=FOOT_GEOMS,
                    standing_joint_pos=STANDING_JOINT_POS, standing_height=STANDING_HEIGHT)
