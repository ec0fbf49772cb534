"""The paper's A1 task in direct torque control at 100 Hz, and its variants.

Task reward ``exp(-5 * || v_xy - v_des ||)`` (``planar_velocity_tracking``) with ``v_des = (0.23, 0)`` m/s,
episodes of 1000 control steps, falls end an episode. Every variant records
the style reward (how close the gait is to the expert's) whether it is
rewarded or not, so that all methods can be compared on it.

Variants are configurations of the one task class (registered in ``tasks/__init__.py``):
  a1_flat[_style|_latent|_latent_style]        0.23 m/s straight ahead
  a1_flat_reftorque_style                      the refTorques baseline: the standing hold's torques as a bias
  a1_flat_position[_latent]                    position control: joint targets through the expert's PD gains
  a1_flat_resrl_style                          residual RL: PD guidance toward the demo, decayed away
  a1_flat_x2|_x3|_x4[_style|_latent|_latent_style]    0.46 / 0.69 / 0.92 m/s
  a1_anydir[_style|_latent|_latent_style]             a direction drawn from the whole circle
"""

from __future__ import annotations

import robots.a1 as a1
from lap_warp.mdp.actions import ActionsCfg
from lap_warp.task import LeggedTask
from lap_warp.task_cfg import (
    ObservationsCfg,
    ObsTermCfg,
    RewardTermCfg,
    StyleCfg,
    TaskCfg,
    TermCfg,
    legged_policy_terms,
    velocity_command,
)


class A1Flat(LeggedTask):
    """Unitree A1 walking at a commanded planar velocity on flat ground (its MDP: ``a1_flat_cfg``)."""


a1_robot_cfg = a1.robot_cfg  # the name tasks and tests of several A1s know it by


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
        robot=a1.robot_cfg(),
        commands=velocity_command(speed, any_direction=any_direction),
        actions=actions,
        observations=ObservationsCfg(policy=legged_policy_terms() | ({"phase": ObsTermCfg("phase")} if style else {})),
        rewards={
            "task": RewardTermCfg("planar_velocity_tracking", TASK_WEIGHT if style else 1.0, {"sharpness": 5.0}),
            "style": RewardTermCfg("style", STYLE_WEIGHT if style else 0.0, {"scale": 1.0}),
        },
        monitor=("style",),
        style=StyleCfg(demo=DEMO),
        terminations={
            "base_low": TermCfg("base_below", params={"min_height": a1.MIN_TRUNK_HEIGHT}),
            "base_tilted": TermCfg("base_tilted", params={"max_roll": a1.MAX_ROLL, "max_pitch": a1.MAX_PITCH}),
        },
    )
