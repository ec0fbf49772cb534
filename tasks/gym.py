"""The paper's Gymnasium systems as lap-warp tasks: HalfCheetah and Ant.

  halfcheetah, ant                     PPO in torque control on the benchmark's reward
  halfcheetah_latent, ant_latent       through the latent prior (w = 0.1; latent size 3 / 4,
                                       half the action size)
  ..._latent_style                     and the style reward (scale 1)

The benchmark's own reward, ``forward velocity + healthy reward - ctrl cost``
with its weights (``robots/<system>``; the ``task`` term, so the
evaluations' task return is the benchmark's episode return), 1000-step
episodes at 20 Hz (0.01 s x 5), its termination (the ant's torso outside
0.2 to 1.0 m; the cheetah has none); its observation, the coordinates
without the planar position and every velocity. Start states: the model's
pose, every coordinate and velocity +- 0.1 uniform (the benchmark draws the
velocities from N(0, 0.1^2)). The latent variants need the open-loop
expert's demo and prior under robots/<system>/ (README). Policy 64 x 64, as
in the paper's table.
"""

from __future__ import annotations

import torch

from lap_warp.mdp.reward_manager import reward_term
from lap_warp.registry import register_task
from lap_warp.sim import SimCfg
from lap_warp.task import LeggedTask
from lap_warp.task_cfg import (ActionsCfg, EnvCfg, InitStateCfg, ObservationsCfg, ObsTermCfg, RobotCfg, RunnerCfg,
                               StyleCfg, TaskCfg, TermCfg)
from robots import ant as ant_
from robots import halfcheetah as hc

FULL_ACTION_WEIGHT = 0.1


class GymLocomotion(LeggedTask):
    """A Gymnasium system running forward as fast as it can, on the benchmark's reward
    (its constants: ``bench``, the system's module under ``robots``)."""

    bench = None

    def __init__(self, cfg: TaskCfg, device: str = "cpu"):
        super().__init__(cfg, device)
        self._x_before = self.robot.base.pos_w[:, 0].clone()  # set again before every step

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
    def healthy(self) -> torch.Tensor:
        """1 while the torso is in the benchmark's height range (every state where it has none)."""
        if self.bench.HEALTHY_Z is None:
            return torch.ones(self.num_envs, device=self.device)
        z = self.robot.base.pos_w[:, 2]
        return ((z >= self.bench.HEALTHY_Z[0]) & (z <= self.bench.HEALTHY_Z[1])).float()

    @reward_term
    def task(self) -> torch.Tensor:
        """The benchmark's reward: forward velocity + healthy reward - ctrl cost weight * sum(action^2)."""
        b = self.bench
        return (b.FORWARD_REWARD_WEIGHT * self.forward_velocity() + b.HEALTHY_REWARD * self.healthy()
                - b.CTRL_COST_WEIGHT * self.ctrl_cost())


class HalfCheetah(GymLocomotion):
    bench = hc


class Ant(GymLocomotion):
    bench = ant_


def gym_cfg(bench, latent: bool = False, style: bool = False) -> TaskCfg:
    """A Gymnasium system's task; ``latent`` acts through its prior, ``style`` adds the imitation reward."""
    system = bench.MODEL_XML.split("/")[1]
    noise = bench.RESET_NOISE
    free = bench.HEALTHY_Z is not None  # the ant: a free base, the planar position is x, y
    terminations = {"unhealthy": TermCfg("base_height_outside", params={"low": bench.HEALTHY_Z[0],
                                                                          "high": bench.HEALTHY_Z[1]})} if free else {}
    return TaskCfg(
        env=EnvCfg(episode_length=bench.EPISODE_LENGTH),
        sim=SimCfg(timestep=bench.TIMESTEP, decimation=bench.FRAME_SKIP, cone="pyramidal"),
        robot=RobotCfg(name=system, model=bench.MODEL_XML, joint_names=bench.JOINT_NAMES, trunk_body=bench.TRUNK_BODY,
                       foot_touch_sensors=bench.FOOT_TOUCH_SENSORS, foot_geoms=bench.FOOT_GEOMS,
                       standing_joint_pos=bench.STANDING_JOINT_POS,
                       standing_height=getattr(bench, "STANDING_HEIGHT", 0.0)),
        init_state=InitStateCfg(joint_pos_noise=noise, joint_vel_noise=noise, height_noise=noise, rpy_noise=noise,
                                yaw_range=noise if free else 0.0, lin_vel_noise=noise, ang_vel_noise=noise),
        actions=ActionsCfg(type="latent", prior=f"robots/{system}/prior_decoder.pt",
                           full_action_weight=FULL_ACTION_WEIGHT) if latent else ActionsCfg(),
        observations=ObservationsCfg(policy={
            "coordinates": ObsTermCfg("coordinates", params={"skip": 2 if free else 1}),
            "dof_vel": ObsTermCfg("dof_vel", params={"model_order": True})} | ({"phase": ObsTermCfg("phase")} if style else {})),
        rewards={"task": 0.67, "style": 0.33} if style else {"task": 1.0},
        style=StyleCfg(demo=f"robots/{system}/run_demo.npz" if style else None, scale=1.0),
        terminations=terminations,
        runner=RunnerCfg(hidden_dims=(64, 64)),
    )


for _name, _class, _bench in (("halfcheetah", HalfCheetah, hc), ("ant", Ant, ant_)):
    _title = {"halfcheetah": "Gymnasium HalfCheetah", "ant": "Gymnasium Ant"}[_name]
    register_task(_name, _class, lambda b=_bench: gym_cfg(b), f"{_title}, torque control (PPO)")
    register_task(f"{_name}_latent", _class, lambda b=_bench: gym_cfg(b, latent=True), f"{_title}, latent prior")
    register_task(f"{_name}_latent_style", _class, lambda b=_bench: gym_cfg(b, latent=True, style=True),
                  f"{_title}, latent prior + style reward")
