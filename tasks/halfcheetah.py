"""The Gymnasium HalfCheetah benchmark as a lap-warp task (the paper's first Gymnasium system).

  halfcheetah                PPO in torque control on the benchmark's reward
  halfcheetah_latent         through the latent prior (w = 0.1), latent size 3
  halfcheetah_latent_style   and the style reward (scale 1)

The benchmark's own reward, ``forward velocity - 0.1 * sum(action^2)`` (the
``task`` term, so the evaluations' task return is the benchmark's episode
return), 1000-step episodes at 20 Hz (0.01 s x 5), no termination; its
observation, the coordinates without the forward position and every
velocity. Start states: the model's pose, every coordinate and velocity
+- 0.1 uniform (the benchmark draws the velocities from N(0, 0.1^2)). The
latent variants need the open-loop expert's demo and prior under
robots/halfcheetah/ (README). Policy 64 x 64, as in the paper's table.
"""

from __future__ import annotations

import torch

from lap_warp.mdp.reward_manager import reward_term
from lap_warp.registry import register_task
from lap_warp.sim import SimCfg
from lap_warp.task import LeggedTask
from lap_warp.task_cfg import (ActionsCfg, EnvCfg, InitStateCfg, ObservationsCfg, ObsTermCfg, RobotCfg, RunnerCfg,
                               StyleCfg, TaskCfg)
from robots import halfcheetah as hc

DEMO = "robots/halfcheetah/run_demo.npz"
PRIOR = "robots/halfcheetah/prior_decoder.pt"
FULL_ACTION_WEIGHT = 0.1


class HalfCheetah(LeggedTask):
    """The planar cheetah running forward as fast as it can."""

    def step(self, raw_action: torch.Tensor):
        self._x_before = self.robot.base.pos_w[:, 0].clone()
        return super().step(raw_action)

    @reward_term
    def forward_velocity(self) -> torch.Tensor:
        """The torso's forward displacement over the step, per second (m/s)."""
        return (self.robot.base.pos_w[:, 0] - self._x_before) / self.control_dt

    @reward_term
    def ctrl_cost(self) -> torch.Tensor:
        """Sum of the squared motor commands (each in [-1, 1])."""
        return self.applied_action.clamp(-1.0, 1.0).square().sum(-1)

    @reward_term
    def task(self) -> torch.Tensor:
        """The benchmark's reward: forward velocity - 0.1 * sum(action^2)."""
        return hc.FORWARD_REWARD_WEIGHT * self.forward_velocity() - hc.CTRL_COST_WEIGHT * self.ctrl_cost()

    def _reset(self, mask: torch.Tensor, keep_place: bool = True) -> None:
        super()._reset(mask, keep_place)
        self._x_before = self.robot.base.pos_w[:, 0].clone()


def halfcheetah_cfg(latent: bool = False, style: bool = False) -> TaskCfg:
    noise = hc.RESET_NOISE
    return TaskCfg(
        env=EnvCfg(episode_length=hc.EPISODE_LENGTH),
        sim=SimCfg(timestep=hc.TIMESTEP, decimation=hc.FRAME_SKIP, cone="pyramidal"),
        robot=RobotCfg(name="halfcheetah", model=hc.MODEL_XML, joint_names=hc.JOINT_NAMES, trunk_body=hc.TRUNK_BODY,
                       foot_touch_sensors=hc.FOOT_TOUCH_SENSORS, foot_geoms=hc.FOOT_GEOMS,
                       standing_joint_pos=hc.STANDING_JOINT_POS),
        init_state=InitStateCfg(joint_pos_noise=noise, joint_vel_noise=noise, rpy_noise=noise, ang_vel_noise=noise),
        actions=ActionsCfg(type="latent", prior=PRIOR, full_action_weight=FULL_ACTION_WEIGHT) if latent else ActionsCfg(),
        observations=ObservationsCfg(policy={
            "coordinates": ObsTermCfg("coordinates", params={"skip": 1}), "dof_vel": ObsTermCfg("dof_vel")}
            | ({"phase": ObsTermCfg("phase")} if style else {})),
        rewards={"task": 0.67, "style": 0.33} if style else {"task": 1.0},
        style=StyleCfg(demo=DEMO if style else None, scale=1.0),
        terminations={},
        runner=RunnerCfg(hidden_dims=(64, 64)),
    )


register_task("halfcheetah", HalfCheetah, lambda: halfcheetah_cfg(), "Gymnasium HalfCheetah, torque control (PPO)")
register_task("halfcheetah_latent", HalfCheetah, lambda: halfcheetah_cfg(latent=True),
              "Gymnasium HalfCheetah, latent prior")
register_task("halfcheetah_latent_style", HalfCheetah, lambda: halfcheetah_cfg(latent=True, style=True),
              "Gymnasium HalfCheetah, latent prior + style reward")
