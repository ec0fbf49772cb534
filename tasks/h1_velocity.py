"""The H1 following a velocity command: forward, lateral and yaw rate in its own frame.

As the A1's velocity task (``tasks.a1_velocity``: the command's heading and standing
shares, its curriculum, legged_gym's reward terms and scales, the sensed observations
and their noise, the randomisation events), with the H1's ranges: forward
[-0.5, 1.5] m/s, lateral [-0.3, 0.3] m/s, yaw rate [-0.5, 0.5] rad/s. Undesired contacts:
the pelvis, torso, hip links and knees on the ground.

Terminations: the paper's H1 limits on the pelvis's height, roll and pitch. Its yaw limit
is measured from the command's heading, which for a body-frame command is the pelvis's
own yaw, so it never ends an episode here.

Learner: the paper's H1 network (512 x 512, h1_walk's), a starting noise of 0.3 (as the A1's
torque control, for the same reason: the clipped reward per step, torque and through the
prior, is 0.000 and 0.005 at 1.0, 0.06 and 0.21 at 0.3, over 150 steps of 16 worlds of
random actions);
the rest a1_flat's.

Variants (registered in ``tasks/__init__.py``):
  h1_velocity[_latent]   torque control; the walking expert's prior (w 0.5)
"""

from __future__ import annotations

import robots.h1 as h1
from lap_warp.mdp.actions import ActionsCfg
from lap_warp.task import LeggedTask
from lap_warp.task_cfg import ObservationsCfg, RunnerCfg, StyleCfg, TaskCfg
from tasks.a1_velocity import (
    TORQUE_INIT_STD,
    command_curriculum,
    privileged_terms,
    sensed_policy_terms,
    velocity_commands,
    velocity_events,
    velocity_rewards,
)
from tasks.h1_walk import (
    DEMO,
    FULL_ACTION_WEIGHT,
    PRIOR,
    STYLE_SCALE,
    STYLE_WEIGHT,
    TASK_WEIGHT,
    h1_start_state,
    h1_terminations,
)


class H1Velocity(LeggedTask):
    """Unitree H1 following a body-frame velocity command on flat ground (its MDP: ``h1_velocity_cfg``)."""


def h1_velocity_cfg(latent: bool = False, style: bool = False) -> TaskCfg:
    """The H1's velocity task; ``latent`` acts through the walking expert's prior (w = 0.5),
    ``style`` adds the imitation reward of its demo (scale 0.5) and the phase observation."""
    actions = ActionsCfg(type="latent", prior=PRIOR, full_action_weight=FULL_ACTION_WEIGHT) if latent else ActionsCfg()
    undesired = [h1.TRUNK_BODY, h1.TORSO_BODY] + [f"{side}_{j}_link" for side in h1.SIDES
                                                  for j in ("hip_yaw", "hip_roll", "hip_pitch", "knee")]
    return TaskCfg(
        robot=h1.robot_cfg(),
        commands=velocity_commands((-0.5, 1.5), (-0.3, 0.3), (-0.5, 0.5)),
        actions=actions,
        observations=ObservationsCfg(policy=sensed_policy_terms(phase=style), privileged=privileged_terms()),
        rewards=velocity_rewards(undesired, STYLE_WEIGHT / TASK_WEIGHT if style else 0.0, STYLE_SCALE),
        monitor=("style",),
        positive_reward=True,
        style=StyleCfg(demo=DEMO),
        terminations=h1_terminations(),
        events=velocity_events(h1_start_state()),
        curriculum=command_curriculum(),
        runner=RunnerCfg(hidden_dims=(512, 512), init_std=TORQUE_INIT_STD),
    )
