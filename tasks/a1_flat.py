"""The paper's A1 task in direct torque control at 100 Hz, and its variants.

Task reward ``exp(-5 * || v_xy - v_des ||)`` with ``v_des = (0.23, 0)`` m/s,
episodes of 1000 control steps, falls end an episode. Every variant records
the style reward (how close the gait is to the expert's) whether it is
rewarded or not, so that all methods can be compared on it.

Variants are configurations of the one task class:
  a1_flat[_style|_latent|_latent_style]        0.23 m/s straight ahead
  a1_flat_reftorque_style                      the refTorques baseline: the standing hold's torques as a bias
  a1_flat_position[_latent]                    position control: joint targets through the expert's PD gains
  a1_flat_resrl_style                          residual RL: PD guidance toward the demo, decayed away
  a1_flat_x2|_x3|_x4[_style|_latent|_latent_style]    0.46 / 0.69 / 0.92 m/s
  a1_anydir[_style|_latent|_latent_style]             a direction drawn from the whole circle
"""

from __future__ import annotations

import torch

import robots.a1 as a1
from lap_warp.registry import register_task
from lap_warp.mdp import rewards
from lap_warp.mdp.reward_manager import reward_term
from lap_warp.task import LeggedTask
from lap_warp.mdp.actions import ActionsCfg
from lap_warp.task_cfg import (
    CommandsCfg, ObservationsCfg, ObsTermCfg, RobotCfg, StyleCfg, TaskCfg, TermCfg, legged_policy_terms,
)


class A1Flat(LeggedTask):
    """Unitree A1 walking at a commanded planar velocity on flat ground."""

    @reward_term
    def task(self) -> torch.Tensor:
        """Tracking of the desired planar velocity: exp(-5 * || v_xy - v_des ||)."""
        return rewards.planar_velocity_tracking(self, self.robot, sharpness=5.0)


def a1_robot_cfg() -> RobotCfg:
    return RobotCfg(
        name="a1",
        model="robots/a1/a1.xml",
        joint_names=a1.JOINT_NAMES,
        trunk_body=a1.TRUNK_BODY,
        foot_touch_sensors=tuple(f"{leg}_touch" for leg in a1.LEGS),
        foot_geoms=a1.FOOT_GEOMS,
        standing_joint_pos=a1.STANDING_JOINT_POS,
        standing_height=a1.STANDING_HEIGHT,
    )


BASE_SPEED = 0.23  # m/s, the expert's speed
DEMO = "robots/a1/trot_demo.npz"
PRIOR = "robots/a1/prior_decoder.pt"
# The torques that hold the standing pose under the expert's PD gains (python -m lap_warp.tools.standing_torques).
STANDING_TORQUES = "robots/a1/standing_torques.json"
# The prior of the position-control baseline, fitted on the demo's joint positions (README).
POSITION_PRIOR = "robots/a1/position_prior_decoder.pt"
# The paper's task / style weights when the style reward is used.
TASK_WEIGHT, STYLE_WEIGHT = 0.67, 0.33


def a1_flat_cfg(
    speed: float = BASE_SPEED,
    any_direction: bool = False,
    latent: bool = False,
    style: bool = False,
    full_action_weight: float = 0.1,
    reference_torques: bool = False,
    position: bool = False,
    residual_pd: bool = False,
) -> TaskCfg:
    """The A1 task; ``latent`` acts through the prior, ``style`` adds the
    imitation reward and the phase observation, ``reference_torques`` biases
    the torque command by the standing hold's (the refTorques baseline),
    ``position`` makes the actions joint targets held by the expert's PD gains
    (with ``latent``, through the prior fitted on the demo's joint positions),
    ``residual_pd`` adds a PD term toward the demo's pose that decays over the
    first half of training (the resRL baseline)."""
    if position:
        actions = ActionsCfg(type="position", kp=a1.EXPERT_KP, kd=a1.EXPERT_KD, position_scale=a1.POSITION_SCALE,
                             prior=POSITION_PRIOR if latent else None, full_action_weight=full_action_weight)
    elif latent:
        actions = ActionsCfg(type="latent", prior=PRIOR, full_action_weight=full_action_weight)
    elif residual_pd:
        actions = ActionsCfg(type="residual_pd", kp=a1.EXPERT_KP, kd=a1.EXPERT_KD)
    elif reference_torques:
        actions = ActionsCfg(type="reference_torque", reference_torques=STANDING_TORQUES)
    else:
        actions = ActionsCfg()
    return TaskCfg(
        robot=a1_robot_cfg(),
        commands=CommandsCfg(speed=speed, any_direction=any_direction),
        actions=actions,
        observations=ObservationsCfg(policy=legged_policy_terms() | ({"phase": ObsTermCfg("phase")} if style else {})),
        rewards={"task": TASK_WEIGHT, "style": STYLE_WEIGHT} if style else {"task": 1.0},
        monitor=("style",),
        style=StyleCfg(demo=DEMO, scale=1.0),
        terminations={
            "base_low": TermCfg("base_below", params={"min_height": a1.MIN_TRUNK_HEIGHT}),
            "base_tilted": TermCfg("base_tilted", params={"max_roll": a1.MAX_ROLL, "max_pitch": a1.MAX_PITCH}),
        },
    )


def _register(name: str, description: str, **kwargs) -> None:
    register_task(name, A1Flat, lambda: a1_flat_cfg(**kwargs), description)


_register("a1_flat", "A1 at 0.23 m/s, torque control (PPO)")
_register("a1_flat_style", "A1 at 0.23 m/s, torque control, style reward", style=True)
_register("a1_flat_position", "A1 at 0.23 m/s, joint targets through PD (baseline)", position=True)
_register("a1_flat_position_latent", "A1 at 0.23 m/s, joint targets through a joint-position prior (baseline)",
          position=True, latent=True)
_register("a1_flat_resrl_style", "A1 at 0.23 m/s, torque + PD guidance toward the demo decaying over half "
          "the budget, style reward (baseline)", style=True, residual_pd=True)
_register("a1_flat_reftorque_style", "A1 at 0.23 m/s, torque biased by the standing hold's, style reward (baseline)",
          style=True, reference_torques=True)
for _suffix, _w, _what in (("_latent", 0.1, "latent prior"), ("_latent_style", 0.1, "latent prior + style reward")):
    _register(f"a1_flat{_suffix}", f"A1 at 0.23 m/s, {_what}", latent=True, style="style" in _suffix, full_action_weight=_w)
# Transfer tasks: the prior and demo of the 0.23 m/s trot, other targets; w as in the paper.
for _name, _kwargs, _w in (
    ("a1_flat_x2", dict(speed=2 * BASE_SPEED), 0.1),
    ("a1_flat_x3", dict(speed=3 * BASE_SPEED), 0.3),
    ("a1_flat_x4", dict(speed=4 * BASE_SPEED), 0.5),
    ("a1_anydir", dict(any_direction=True), 0.2),
):
    _what = f"{_kwargs['speed']:.2f} m/s" if "speed" in _kwargs else "0.23 m/s in any direction"
    _register(_name, f"A1 at {_what}, torque control (PPO)", **_kwargs)
    _register(f"{_name}_style", f"A1 at {_what}, torque control, style reward", style=True, **_kwargs)
    _register(f"{_name}_latent", f"A1 at {_what}, latent prior", latent=True, full_action_weight=_w, **_kwargs)
    _register(
        f"{_name}_latent_style", f"A1 at {_what}, latent prior + style reward",
        latent=True, style=True, full_action_weight=_w, **_kwargs,
    )
