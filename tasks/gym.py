"""The paper's Gymnasium systems as lap-warp tasks: HalfCheetah, Ant and Humanoid.

  halfcheetah, ant, humanoid           PPO in torque control on the benchmark's reward
  ..._latent                           through the latent prior (latent size 3 / 4 / 8, half
                                       the action size; w = 0.1 / 0.1 / 0.5)
  ..._latent_style                     and the style reward (scale 1)
  humanoid_expert                      the humanoid's expert: the benchmark's reward and a
                                       two-foot contact schedule on a 22-step clock; its
                                       rollouts become the demo (python -m robots.humanoid.expert)

The benchmark's own reward, ``forward velocity + healthy reward - ctrl cost``
with its weights (``robots/<system>``; the ``task`` term, so the
evaluations' task return is the benchmark's episode return; the humanoid's
velocity is its centre of mass's), 1000-step episodes at the benchmark's
rate, its termination (the torso's height range; the cheetah has none); its
observation's coordinates without the planar position and every velocity
(the humanoid's benchmark adds the bodies' inertias, velocities and forces;
left out). Start states: the model's pose, every coordinate and velocity
+- the benchmark's noise, uniform. The latent variants need the expert's demo
and prior under robots/<system>/ (README). Networks as in the paper's table:
64 x 64, the humanoid 512 x 512.
"""

from __future__ import annotations

from lap_warp.sim import SimCfg
from lap_warp.task import LeggedTask
from lap_warp.task_cfg import (
    ActionsCfg,
    EnvCfg,
    ObservationsCfg,
    ObsTermCfg,
    RewardTermCfg,
    RunnerCfg,
    StyleCfg,
    TaskCfg,
    TermCfg,
    phase_clock_command,
    start_state_event,
)
from robots import ant as ant_
from robots import halfcheetah as hc
from robots import humanoid as humanoid_

# The humanoid expert's gait: a 22-step cycle (0.33 s), each foot on the ground for half
# of it, the right half a cycle after the left; a foot touches where it bears 5 % of the weight.
HUMANOID_GAIT_CYCLE = 22
HUMANOID_STANCE_SHARE = 0.5
CONTACT_FORCE = 0.05


class GymLocomotion(LeggedTask):
    """A Gymnasium system running forward as fast as it can, on the benchmark's reward
    (``gym_cfg``: the reward term ``gym_benchmark`` with the system's constants)."""


# The classes the tasks are registered with: one task class, the systems differ in config alone.
HalfCheetah = Ant = Humanoid = HumanoidExpert = GymLocomotion


SYSTEMS = {"halfcheetah": hc, "ant": ant_, "humanoid": humanoid_}  # each system's constants (``robots.<system>``)


def benchmark_reward(system: str, weight: float) -> RewardTermCfg:
    """The benchmark's own reward with the system's constants (``lap_warp.mdp.rewards.gym_benchmark``);
    the humanoid's velocity is its centre of mass's."""
    b = SYSTEMS[system]
    return RewardTermCfg("gym_benchmark", weight, {
        "forward_weight": b.FORWARD_REWARD_WEIGHT, "healthy_reward": b.HEALTHY_REWARD,
        "ctrl_cost_weight": b.CTRL_COST_WEIGHT, "healthy_z": None if b.HEALTHY_Z is None else list(b.HEALTHY_Z),
        "com": system == "humanoid"})


def gym_cfg(system: str, latent: bool = False, style: bool = False) -> TaskCfg:
    """A Gymnasium system's task (``SYSTEMS``); ``latent`` acts through its prior, ``style``
    adds the imitation reward."""
    bench = SYSTEMS[system]
    noise = bench.RESET_NOISE
    free = bench.HEALTHY_Z is not None  # the ant: a free base, the planar position is x, y
    terminations = {"unhealthy": TermCfg("base_height_outside", params={"low": bench.HEALTHY_Z[0],
                                                                          "high": bench.HEALTHY_Z[1]})} if free else {}
    return TaskCfg(
        env=EnvCfg(episode_length=bench.EPISODE_LENGTH),
        sim=SimCfg(timestep=bench.TIMESTEP, decimation=bench.FRAME_SKIP, cone="pyramidal"),
        robot=bench.robot_cfg(),
        events=start_state_event(joint_pos_noise=noise, joint_vel_noise=noise, height_noise=noise, rpy_noise=noise,
                                 yaw_range=noise if free else 0.0, lin_vel_noise=noise, ang_vel_noise=noise),
        actions=ActionsCfg(type="latent", prior=f"robots/{system}/prior_decoder.pt",
                           full_action_weight=bench.FULL_ACTION_WEIGHT) if latent else ActionsCfg(),
        observations=ObservationsCfg(policy={
            "coordinates": ObsTermCfg("coordinates", params={"skip": 2 if free else 1}),
            "dof_vel": ObsTermCfg("dof_vel", params={"model_order": True})} | ({"phase": ObsTermCfg("phase")} if style else {})),
        rewards={"task": benchmark_reward(system, 0.67 if style else 1.0)}
        | ({"style": RewardTermCfg("style", 0.33, {"scale": 1.0})} if style else {}),
        style=StyleCfg(demo=f"robots/{system}/run_demo.npz" if style else None),
        terminations=terminations,
        runner=RunnerCfg(hidden_dims=bench.HIDDEN_DIMS),
    )


def humanoid_expert_cfg() -> TaskCfg:
    """The humanoid task with the phase observation and the contact schedule's reward."""
    cfg = gym_cfg("humanoid")
    cfg.commands |= phase_clock_command(HUMANOID_GAIT_CYCLE)
    cfg.observations.policy["phase"] = ObsTermCfg("phase")
    cfg.rewards = {"task": benchmark_reward("humanoid", 1.0),
                   "gait_contact": RewardTermCfg("gait_contact_schedule", 1.0, {
                       "stance_share": HUMANOID_STANCE_SHARE, "offsets": [0.0, 0.5], "force_share": CONTACT_FORCE})}
    # Its falls settle only late and not for good: a long run, evaluated often, so that the
    # recorder can pick the checkpoints whose evaluations fell least (robots.policy_expert).
    cfg.runner.max_iterations, cfg.eval.every = 3000, 100
    return cfg
