"""The paper's H1 task: the humanoid walking forward at 1.25 m/s in direct
torque control, arms held, at 100 Hz; and the expert that makes its demo.

Task reward ``exp(-(v_x - 1.25)^2)``, 1000-step episodes, the paper's fall
limits (``robots.h1``). Variants are configurations of the one task class
(registered in ``tasks/__init__.py``):
  h1_walk[_style|_latent|_latent_style]   torque control, network 512 x 512
  h1_expert                               joint targets through the PD term at the
                                          physics rate, gait rewards on a clock of its
                                          own; its rollouts become the demo
                                          (python -m robots.h1.expert)
The style and latent variants need the expert's demo and prior under robots/h1/.
"""

from __future__ import annotations

import math

import robots.h1 as h1
from lap_warp.mdp.actions import ActionsCfg
from lap_warp.task import LeggedTask
from lap_warp.task_cfg import (
    ObservationsCfg,
    ObsTermCfg,
    RewardTermCfg,
    RunnerCfg,
    StyleCfg,
    TaskCfg,
    TermCfg,
    legged_policy_terms,
    phase_clock_command,
    start_state_event,
    velocity_command,
)

DEMO = "robots/h1/walk_demo.npz"
PRIOR = "robots/h1/prior_decoder.pt"
TASK_WEIGHT, STYLE_WEIGHT = 0.67, 0.33
STYLE_SCALE = 0.5  # the paper's H1 style term: exp(-0.5 || q - q_ref ||)
FULL_ACTION_WEIGHT = 0.5

# The expert's gait: one cycle of 0.8 s at 100 Hz; each foot on the ground for 60 % of it,
# the right foot half a cycle after the left; the swinging sole 8 cm up at its highest.
GAIT_CYCLE = 80
STANCE_SHARE = 0.6
SWING_HEIGHT = 0.08
SOLE_BELOW_ANKLE = 0.07  # m, from the ankle joint to the sole of the flat foot
CONTACT_FORCE = 0.05  # a foot touches where it bears more than this share of the weight


class H1Walk(LeggedTask):
    """Unitree H1 walking forward at the commanded speed (its MDP: ``h1_walk_cfg``)."""


class H1Expert(H1Walk):
    """The walking expert: joint targets, rewards for a periodic two-foot gait,
    forward speed, an upright level pelvis and smooth actions (``h1_expert_cfg``)."""


def h1_terminations() -> dict[str, TermCfg]:
    low, high = (h1.STANDING_HEIGHT + d for d in h1.HEIGHT_BAND)
    rad = math.radians
    return {
        "pelvis_height": TermCfg("base_height_outside", params={"low": low, "high": high}),
        "pelvis_tilted": TermCfg("base_rpy_outside", params={
            "roll": list(map(rad, h1.ROLL_RANGE_DEG)), "pitch": list(map(rad, h1.PITCH_RANGE_DEG)),
            "max_yaw": rad(h1.MAX_YAW_DEG)}),
    }


def h1_start_state() -> dict:
    # A humanoid stands on a small support: smaller start noise than the A1's.
    return start_state_event(joint_pos_noise=0.05, joint_vel_noise=0.05, height_noise=0.0, rpy_noise=0.02,
                             lin_vel_noise=0.05, ang_vel_noise=0.05)


def h1_walk_cfg(latent: bool = False, style: bool = False) -> TaskCfg:
    """The paper's H1 task; ``latent`` acts through the prior (w = 0.5), ``style``
    adds the imitation reward (scale 0.5) and the phase observation."""
    actions = ActionsCfg(type="latent", prior=PRIOR, full_action_weight=FULL_ACTION_WEIGHT) if latent else ActionsCfg()
    return TaskCfg(
        robot=h1.robot_cfg(),
        events=h1_start_state(),
        commands=velocity_command(h1.TARGET_SPEED),
        actions=actions,
        observations=ObservationsCfg(policy=legged_policy_terms() | ({"phase": ObsTermCfg("phase")} if style else {})),
        rewards={
            "task": RewardTermCfg("forward_speed_tracking", TASK_WEIGHT if style else 1.0, {"sharpness": 1.0}),
            "style": RewardTermCfg("style", STYLE_WEIGHT if style else 0.0, {"scale": STYLE_SCALE}),
        },
        monitor=("style",),
        style=StyleCfg(demo=DEMO),
        terminations=h1_terminations(),
        runner=RunnerCfg(hidden_dims=(512, 512), paper_rollout=8192),
    )


def h1_expert_rewards() -> dict[str, RewardTermCfg]:
    """The expert's gait: forward speed, a two-foot contact schedule on its clock with the
    swinging sole lifted, a level pelvis at its walking height, legs in their plane, smooth actions."""
    # Parameters as YAML holds them (lists), so that the config round-trips.
    schedule = {"stance_share": STANCE_SHARE, "offsets": [0.0, 0.5]}  # the right foot half a cycle after the left
    hips = [f"{side}_{j}" for side in h1.SIDES for j in ("hip_yaw", "hip_roll")]
    return {
        "task": RewardTermCfg("forward_speed_tracking", 1.0, {"sharpness": 1.0}),
        "alive": RewardTermCfg("alive", 0.3),
        "gait_contact": RewardTermCfg("gait_contact_schedule", 0.4, schedule | {"force_share": CONTACT_FORCE}),
        "swing_height": RewardTermCfg("swing_height_l2", -20.0, schedule | {"height": SWING_HEIGHT,
                                                                           "sole_below_body": SOLE_BELOW_ANKLE}),
        "upright": RewardTermCfg("base_level_exp", 0.3, {"sharpness": 10.0}),
        "lateral_motion": RewardTermCfg("lateral_motion_l2", -0.5),
        "pelvis_height": RewardTermCfg("base_height_l2", -10.0, {"target": h1.STANDING_HEIGHT - 0.04}),
        "hip_yaw_roll_l2": RewardTermCfg("joint_deviation_l2", -1.0, {"joints": hips}),
        "action_rate": RewardTermCfg("action_rate_l2", -0.01),
        "joint_vel_l2": RewardTermCfg("joint_vel_l2", -1e-3),
    }


def h1_expert_cfg() -> TaskCfg:
    """Joint targets (standing pose + 0.5 rad x action) held by the walking PD gains
    at every physics sub-step; the gait on a clock of ``GAIT_CYCLE`` steps."""
    return TaskCfg(
        robot=h1.robot_cfg(),
        events=h1_start_state(),
        commands=velocity_command(h1.TARGET_SPEED) | phase_clock_command(GAIT_CYCLE),
        actions=ActionsCfg(type="position", kp=h1.WALK_KP, kd=h1.WALK_KD, position_scale=0.5),
        observations=ObservationsCfg(policy=legged_policy_terms() | {"phase": ObsTermCfg("phase")}),
        rewards=h1_expert_rewards(),
        terminations=h1_terminations(),
        # Exploration of 0.2 rad about the pose at the start: with the full 0.5 rad a
        # humanoid falls within a few steps and the first rollouts teach nothing.
        runner=RunnerCfg(hidden_dims=(512, 256, 128), init_std=0.4),
    )
