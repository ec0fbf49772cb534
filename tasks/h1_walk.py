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

import torch

import robots.h1 as h1
from lap_warp.math_utils import quat_to_rpy
from lap_warp.mdp import rewards as mdp_rewards
from lap_warp.mdp.actions import ActionsCfg
from lap_warp.mdp.reward_manager import reward_term
from lap_warp.task import LeggedTask
from lap_warp.task_cfg import (
    CommandsCfg, EnvCfg, InitStateCfg, ObservationsCfg, ObsTermCfg, RunnerCfg, StyleCfg, TaskCfg, TermCfg,
    legged_policy_terms,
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
    """Unitree H1 walking forward at the commanded speed."""

    @reward_term
    def task(self) -> torch.Tensor:
        """exp(-(v_x - v_des)^2), v_x the pelvis velocity along the commanded direction."""
        return torch.exp(-(self.forward_speed() - self.cfg.commands.speed).square())

    def forward_speed(self) -> torch.Tensor:
        heading = torch.stack((torch.cos(self.command_dir), torch.sin(self.command_dir)), -1)
        return (self.robot.base.lin_vel_w[:, :2] * heading).sum(-1)


class H1Expert(H1Walk):
    """The walking expert: joint targets, rewards for a periodic two-foot gait,
    forward speed, an upright level pelvis and smooth actions."""

    def __init__(self, cfg: TaskCfg, device: str = "cpu"):
        super().__init__(cfg, device)
        mjm = self.sim.mjm
        self.ankle_body_ids = torch.tensor([int(mjm.geom_bodyid[g]) for g in self.robot.foot_geom_ids],
                                           device=self.device)
        names = self.robot.cfg.joint_names
        self.hip_yaw_roll = torch.tensor([names.index(f"{s}_{j}") for s in h1.SIDES for j in ("hip_yaw", "hip_roll")],
                                         device=self.device)
        self.last_raw_action = torch.zeros(self.num_envs, self.num_actions, device=self.device)

    def step(self, raw_action: torch.Tensor):
        out = super().step(raw_action)
        # Cloned: the runner may write its next action into the same buffer.
        self.last_raw_action = self.raw_action.clone()
        return out

    def _reset(self, mask: torch.Tensor, keep_place: bool = True) -> None:
        super()._reset(mask, keep_place)
        self.raw_action = self.raw_action.masked_fill(mask[:, None], 0.0)  # a new episode has no last action

    # ------------------------------------------------------------- the gait
    def stance_expected(self) -> torch.Tensor:
        """[N, 2] whether each foot (left, right) should be on the ground now."""
        return mdp_rewards.stance_schedule(self, STANCE_SHARE, (0.0, 0.5))

    def foot_contact(self) -> torch.Tensor:
        return mdp_rewards.foot_contact(self.robot, CONTACT_FORCE)

    def sole_height(self) -> torch.Tensor:
        return self.sim.xpos_w[:, self.ankle_body_ids, 2] - SOLE_BELOW_ANKLE

    @reward_term
    def gait_contact(self) -> torch.Tensor:
        """Share of the feet whose contact is the schedule's (1: both)."""
        return mdp_rewards.gait_contact(self, self.robot, STANCE_SHARE, (0.0, 0.5), CONTACT_FORCE)

    @reward_term
    def swing_height(self) -> torch.Tensor:
        """Squared miss of the swinging soles' height target (m^2; a negative weight)."""
        swing = ~self.stance_expected()
        return (swing * (self.sole_height() - SWING_HEIGHT).square()).sum(-1)

    @reward_term
    def upright(self) -> torch.Tensor:
        """exp(-10 (roll^2 + pitch^2)) of the pelvis: 1 when level."""
        rpy = quat_to_rpy(self.robot.base.quat_w)
        return torch.exp(-10.0 * rpy[:, :2].square().sum(-1))

    @reward_term
    def lateral_motion(self) -> torch.Tensor:
        """Sideways speed squared plus yaw rate squared (a negative weight)."""
        side = torch.stack((-torch.sin(self.command_dir), torch.cos(self.command_dir)), -1)
        lateral = (self.robot.base.lin_vel_w[:, :2] * side).sum(-1)
        return lateral.square() + self.robot.base.ang_vel_b[:, 2].square()

    @reward_term
    def pelvis_height(self) -> torch.Tensor:
        """Squared distance of the pelvis from its walking height (a negative weight)."""
        return (self.robot.base.pos_w[:, 2] - (self.robot.cfg.standing_height - 0.04)).square()

    @reward_term
    def hip_yaw_roll_l2(self) -> torch.Tensor:
        """Hip yaw and roll away from straight (a negative weight): legs kept in their plane."""
        return (self.robot.joint_pos[:, self.hip_yaw_roll] - self.robot.standing_joint_pos[self.hip_yaw_roll]
                ).square().sum(-1)

    @reward_term
    def action_rate(self) -> torch.Tensor:
        """Squared change of the raw action since the last step (a negative weight)."""
        return (self.raw_action - self.last_raw_action).square().sum(-1)


def h1_terminations() -> dict[str, TermCfg]:
    low, high = (h1.STANDING_HEIGHT + d for d in h1.HEIGHT_BAND)
    rad = math.radians
    return {
        "pelvis_height": TermCfg("base_height_outside", params={"low": low, "high": high}),
        "pelvis_tilted": TermCfg("base_rpy_outside", params={
            "roll": tuple(map(rad, h1.ROLL_RANGE_DEG)), "pitch": tuple(map(rad, h1.PITCH_RANGE_DEG)),
            "max_yaw": rad(h1.MAX_YAW_DEG)}),
    }


def h1_init_state() -> InitStateCfg:
    # A humanoid stands on a small support: smaller start noise than the A1's.
    return InitStateCfg(joint_pos_noise=0.05, joint_vel_noise=0.05, height_noise=0.0, rpy_noise=0.02,
                        lin_vel_noise=0.05, ang_vel_noise=0.05)


def h1_walk_cfg(latent: bool = False, style: bool = False) -> TaskCfg:
    """The paper's H1 task; ``latent`` acts through the prior (w = 0.5), ``style``
    adds the imitation reward (scale 0.5) and the phase observation."""
    actions = ActionsCfg(type="latent", prior=PRIOR, full_action_weight=FULL_ACTION_WEIGHT) if latent else ActionsCfg()
    return TaskCfg(
        robot=h1.robot_cfg(),
        init_state=h1_init_state(),
        commands=CommandsCfg(speed=h1.TARGET_SPEED),
        actions=actions,
        observations=ObservationsCfg(policy=legged_policy_terms() | ({"phase": ObsTermCfg("phase")} if style else {})),
        rewards={"task": TASK_WEIGHT, "style": STYLE_WEIGHT} if style else {"task": 1.0},
        monitor=("style",),
        style=StyleCfg(demo=DEMO, scale=STYLE_SCALE),
        terminations=h1_terminations(),
        runner=RunnerCfg(hidden_dims=(512, 512)),
    )


def h1_expert_cfg() -> TaskCfg:
    """Joint targets (standing pose + 0.5 rad x action) held by the walking PD gains
    at every physics sub-step; the gait on a clock of ``GAIT_CYCLE`` steps."""
    return TaskCfg(
        env=EnvCfg(phase_cycle=GAIT_CYCLE),
        robot=h1.robot_cfg(),
        init_state=h1_init_state(),
        commands=CommandsCfg(speed=h1.TARGET_SPEED),
        actions=ActionsCfg(type="position", kp=h1.WALK_KP, kd=h1.WALK_KD, position_scale=0.5),
        observations=ObservationsCfg(policy=legged_policy_terms() | {"phase": ObsTermCfg("phase")}),
        rewards={"task": 1.0, "alive": 0.3, "gait_contact": 0.4, "swing_height": -20.0, "upright": 0.3,
                 "lateral_motion": -0.5, "pelvis_height": -10.0, "hip_yaw_roll_l2": -1.0, "action_rate": -0.01,
                 "joint_vel_l2": -1e-3},
        terminations=h1_terminations(),
        # Exploration of 0.2 rad about the pose at the start: with the full 0.5 rad a
        # humanoid falls within a few steps and the first rollouts teach nothing.
        runner=RunnerCfg(hidden_dims=(512, 256, 128), init_std=0.4),
    )
