"""The A1 following a velocity command: forward, lateral and yaw rate in its own frame.

Commands (``body_velocity``): forward [-1, 1] m/s, lateral [-0.5, 0.5] m/s, yaw rate
[-1, 1] rad/s, redrawn every 10 s; a fifth of the worlds track a drawn heading instead
of a yaw rate (wz = clip(0.5 x heading error), legged_gym's stiffness), a tenth stand.
The curriculum ``command_range`` starts every range at a third and widens it as the
ended episodes track the planar command well (the per-step ``task`` term, the planar
tracking, above 0.8: legged_gym's criterion).

Rewards (the planar tracking named ``task``, as the paper's tasks name the term
their task return sums): legged_gym's velocity-task terms and scales (``LeggedRobotCfg.rewards.scales``:
tracking 1.0 and 0.5 with sigma 0.25, i.e. std 0.5; vertical velocity -2; roll / pitch rate
-0.05; torques -1e-5; joint accelerations -2.5e-7; action rate -0.01; feet air time 1.0
with a 0.5 s threshold; collisions -1, here trunk, hips and thighs on the floor), with the flat
orientation weight of its flat-ground ANYmal task (-5; the base leaves it at 0). Two stance
terms of the A1's own (``stance_rewards``): the abduction joints' distance from the standing
pose (-0.5, as Isaac Lab's H1 tasks hold their hip joints with a joint-deviation term) and the
trunk's from its standing height, 0.27 m (-100, legged_gym's ``base_height``, there weighted 0).
legged_gym multiplies its scales by its 0.02 s step; here the weights are per control
step as given, so the terms keep legged_gym's ratios and the whole reward is 50 times
its per-step size (PPO normalises the advantages, so the policy's update does not see
the factor). As legged_gym's, the step's sum is clipped at 0 from below
(``positive_reward``): a policy that cannot walk yet pays more in penalties than it earns,
and would learn to end its episodes early otherwise. The feet air time pays once per touch-down, not at every step: at 100 Hz
against legged_gym's 50 its weight is doubled (2.0) to keep its share per second.

Observations: the policy sees what the robot senses, with legged_gym's noise (uniform,
+-, in the sensor's unit): the gyro (0.2 rad/s), gravity in the base's frame (0.05),
joint angles from the standing pose (0.01 rad), joint velocities (1.5 rad/s); and, with
no noise, its last action, the command and (``_style``) the demo's phase. The critic
also gets the base's body-frame velocity, its height and the feet's contact forces.

Events: the start state with any heading, and the randomisation of
``lap_warp.task_cfg.randomization_events`` (docs/training.md, "Randomisation").

Terminations: the paper's trunk height (0.19 m); roll or pitch past 0.8 rad. The paper's
tilt limits (0.28 / 0.19 rad) are those of a straight trot: a lateral or turning command
and a push tilt the trunk past them with no fall.

Learner: a1_flat's (``RunnerCfg()``), 4096 worlds, episodes of 1000 control steps; but in
torque control (``a1_velocity``) the policy's starting noise is 0.3, not 1.0: full-range
torque noise makes the penalties (joint accelerations, roll / pitch rates) outweigh the
tracking everywhere, so the clipped reward is 0 and teaches nothing. Measured over 150
steps of 16 worlds of random actions, the clipped reward per step: torque 0.003 at
std 1.0, 0.16 at 0.3; through the prior 0.28 at 1.0; joint targets 0.40 at 1.0.

Variants (registered in ``tasks/__init__.py``):
  a1_velocity[_latent|_latent_style]   torque control; the 0.23 m/s trot's prior (w 0.1) and demo
  a1_velocity_position                 joint targets through the PD term, the expert's gains
"""

from __future__ import annotations

import math

import robots.a1 as a1
from lap_warp.mdp.actions import ActionsCfg
from lap_warp.task import LeggedTask
from lap_warp.task_cfg import (
    CommandTermCfg,
    CurriculumTermCfg,
    EventTermCfg,
    ObservationsCfg,
    ObsTermCfg,
    RewardTermCfg,
    RunnerCfg,
    StyleCfg,
    TaskCfg,
    TermCfg,
    randomization_events,
    start_state_event,
)
from tasks.a1_flat import DEMO, PRIOR, STYLE_WEIGHT, TASK_WEIGHT

RESAMPLING_S = 10.0
HEADING_SHARE = 0.2
STANDING_SHARE = 0.1
HEADING_STIFFNESS = 0.5  # rad/s of yaw rate per rad of heading error (legged_gym's)
MAX_TILT = 0.8  # rad of roll or pitch that ends an episode
TORQUE_INIT_STD = 0.3  # the policy's starting noise in direct torque control (the module's docstring)
HIP_DEVIATION_WEIGHT = -0.5  # per rad^2 of the four abduction joints from the standing pose
BASE_HEIGHT_WEIGHT = -100.0  # per m^2 of the trunk from its standing height: -0.16 a step at 0.23 m
# Position control: the expert's PD gains (as a1_flat_position's) and legged_gym's 0.25 rad of target per
# unit of action. legged_gym's A1 gains (kp 20, kd 0.5) let this model sag to a trunk at 0.19-0.21 m, on
# the fall limit, its thighs on the floor; at kp 60 it stands at 0.245 m.
POSITION_KP, POSITION_KD, POSITION_SCALE = a1.EXPERT_KP, a1.EXPERT_KD, 0.25


class A1Velocity(LeggedTask):
    """Unitree A1 following a body-frame velocity command on flat ground (its MDP: ``a1_velocity_cfg``)."""


def velocity_commands(lin_vel_x, lin_vel_y, ang_vel_z) -> dict[str, CommandTermCfg]:
    """The body-frame velocity command of the ranges given (lists: the config round-trips through YAML)."""
    return {"velocity": CommandTermCfg("body_velocity", {
        "lin_vel_x": list(lin_vel_x), "lin_vel_y": list(lin_vel_y), "ang_vel_z": list(ang_vel_z),
        "heading_share": HEADING_SHARE, "heading_range": [-math.pi, math.pi],
        "heading_stiffness": HEADING_STIFFNESS, "standing_share": STANDING_SHARE,
    }, resampling_s=(RESAMPLING_S, RESAMPLING_S))}


def command_curriculum() -> dict[str, CurriculumTermCfg]:
    # At 4096 worlds some episode ends at almost every control step, and the curriculum judges
    # at every reset: a step of 0.002 widens a third to the whole range over 333 good resets
    # (some 14 iterations of 24 steps) at the least, not within a few steps.
    return {"command_range": CurriculumTermCfg("command_range", {
        "command": "velocity", "reward": "task", "start": 1 / 3, "step": 0.002, "threshold": 0.8})}


def sensed_policy_terms(phase: bool = False) -> dict[str, ObsTermCfg]:
    """What the robot senses, with legged_gym's noise; its last action, the command, and the phase for style."""
    terms = {
        "base_ang_vel": ObsTermCfg("base_ang_vel", noise=0.2),  # the gyro, body frame
        "projected_gravity": ObsTermCfg("projected_gravity", noise=0.05),  # the IMU's gravity
        "joint_pos": ObsTermCfg("joint_pos_rel", noise=0.01),
        "joint_vel": ObsTermCfg("joint_vel", noise=1.5),
        "last_action": ObsTermCfg("last_action"),
        "command": ObsTermCfg("velocity_command"),
    }
    return terms | ({"phase": ObsTermCfg("phase")} if phase else {})


def privileged_terms() -> dict[str, ObsTermCfg]:
    """What the critic sees besides the policy's terms."""
    return {
        "base_lin_vel": ObsTermCfg("base_lin_vel_b"),
        "base_height": ObsTermCfg("base_height"),
        "foot_forces": ObsTermCfg("foot_contact_forces"),
        "randomization": ObsTermCfg("randomization_params"),  # what the events drew for this world
    }


def velocity_rewards(undesired_bodies: list[str], style_weight: float = 0.0, style_scale: float = 1.0
                     ) -> dict[str, RewardTermCfg]:
    """legged_gym's velocity-task terms and scales (the module's docstring), and the style term
    (weight 0: monitored, not rewarded)."""
    return {
        # The planar tracking is the task term: the evaluation's task return and the progress line read it.
        "task": RewardTermCfg("track_lin_vel_xy_exp", 1.0, {"std": 0.5}),
        "track_ang_vel": RewardTermCfg("track_ang_vel_z_exp", 0.5, {"std": 0.5}),
        "lin_vel_z": RewardTermCfg("lin_vel_z_l2", -2.0),
        "ang_vel_xy": RewardTermCfg("ang_vel_xy_l2", -0.05),
        "flat_orientation": RewardTermCfg("flat_orientation_l2", -5.0),
        "torques": RewardTermCfg("joint_torques_l2", -1.0e-5),
        "joint_acc": RewardTermCfg("joint_acc_l2", -2.5e-7),
        "action_rate": RewardTermCfg("action_rate_l2", -0.01),
        "feet_air_time": RewardTermCfg("feet_air_time", 2.0, {"threshold": 0.5, "force": 1.0, "min_command": 0.1}),
        "undesired_contacts": RewardTermCfg("undesired_contacts", -1.0, {"bodies": list(undesired_bodies)}),
        "style": RewardTermCfg("style", style_weight, {"scale": style_scale}),
    }


def stance_rewards() -> dict[str, RewardTermCfg]:
    """The A1's stance: abduction joints near the standing pose and the trunk near its standing height.
    Without them the torque-controlled gait crouches with its rear legs splayed, close to the fall limit
    (docs/results.md, "Velocity commands", has runs with and without them)."""
    return {
        "hip_deviation": RewardTermCfg("joint_deviation_l2", HIP_DEVIATION_WEIGHT,
                                       {"joints": [f"{leg}_hip_joint" for leg in a1.LEGS]}),
        "base_height": RewardTermCfg("base_height_l2", BASE_HEIGHT_WEIGHT, {"target": a1.STANDING_HEIGHT}),
    }


def velocity_events(start: dict[str, EventTermCfg], position: bool = False) -> dict[str, EventTermCfg]:
    """The start state's event and the velocity tasks' randomisation (``randomization_events``:
    contact friction, base mass and centre of mass per world; motor strength or PD gains and an
    action latency of 0 to 2 steps at every reset; pushes of up to 1 m/s every 8 to 15 s)."""
    return start | randomization_events(position)


def a1_velocity_cfg(latent: bool = False, style: bool = False, position: bool = False,
                    full_action_weight: float = 0.1) -> TaskCfg:
    """The A1's velocity task; ``latent`` acts through the 0.23 m/s trot's prior, ``style`` adds
    the imitation reward of its demo (the paper's 0.33 : 0.67 of the planar tracking's weight)
    and the phase observation, ``position`` makes the actions joint targets held by a PD law."""
    if position:
        actions = ActionsCfg(type="position", kp=POSITION_KP, kd=POSITION_KD, position_scale=POSITION_SCALE)
    elif latent:
        actions = ActionsCfg(type="latent", prior=PRIOR, full_action_weight=full_action_weight)
    else:
        actions = ActionsCfg()
    # Not the calves: the lower calf's capsule ends in the soft foot, which sinks into the floor as
    # the robot stands, so it touches at every standing step; a knee on the ground is a thigh's.
    undesired = [a1.TRUNK_BODY] + [f"{leg}_{part}" for part in ("hip", "thigh") for leg in a1.LEGS]
    return TaskCfg(
        robot=a1.robot_cfg(),
        commands=velocity_commands((-1.0, 1.0), (-0.5, 0.5), (-1.0, 1.0)),
        actions=actions,
        observations=ObservationsCfg(policy=sensed_policy_terms(phase=style), privileged=privileged_terms()),
        rewards=velocity_rewards(undesired, STYLE_WEIGHT / TASK_WEIGHT if style else 0.0) | stance_rewards(),
        monitor=("style",),
        positive_reward=True,
        style=StyleCfg(demo=DEMO),
        terminations={
            "base_low": TermCfg("base_below", params={"min_height": a1.MIN_TRUNK_HEIGHT}),
            "base_tilted": TermCfg("base_tilted", params={"max_roll": MAX_TILT, "max_pitch": MAX_TILT}),
        },
        # Body-frame commands: any start heading.
        events=velocity_events(start_state_event(yaw_range=math.pi), position),
        curriculum=command_curriculum(),
        runner=RunnerCfg(init_std=1.0 if latent or position else TORQUE_INIT_STD),
    )
