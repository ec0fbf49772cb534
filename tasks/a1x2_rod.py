"""The paper's two-A1 task: both robots carry a rod to a target, one policy for both.

The scene is ``robots.a1x2_rod``: the rod carries the free joint, each A1
trunk hangs from one end. At every reset a target is drawn 1 m from the
rod's start at an angle theta ~ U(-pi/4, pi/4) from the robots' heading.
Task reward ``exp(-|| rod_xy - target ||)``. An episode succeeds when it
reaches its time-out with the rod's centre within 0.1 m of the target (a
fall never succeeds); ``Episode/reached`` (and the evaluations'
``reached_share``) is the share that came that close at any step. Falls:
either robot beyond the A1 limits, or the two trunk heights more than 0.1 m
apart.

One policy acts for 24 motors: with the prior, the A1 decoder on each
robot's slice with its own residual; the style term is each robot's against
the A1 trot, averaged, with one shared phase. Network 362 x 362.
  a1x2_rod[_style|_latent|_latent_style]
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import torch

import robots.a1 as a1
import robots.a1x2_rod as rod
from lap_warp.math_utils import quat_rotate_inverse, quat_to_rpy
from lap_warp.mdp.actions import ActionsCfg
from lap_warp.mdp.reward_manager import reward_term
from lap_warp.task import LeggedTask
from lap_warp.task_cfg import (
    CommandTermCfg,
    ObservationsCfg,
    ObsTermCfg,
    RewardTermCfg,
    RunnerCfg,
    StyleCfg,
    TaskCfg,
    TermCfg,
    start_state_event,
    velocity_command,
)
from tasks.a1_flat import DEMO, PRIOR, STYLE_WEIGHT, TASK_WEIGHT

TARGET_DISTANCE = 1.0  # m from the rod's start
TARGET_ANGLE = math.pi / 4  # +- rad from the robots' heading
SUCCESS_RADIUS = 0.1  # m
MAX_HEIGHT_DIFFERENCE = 0.1  # m between the two trunks
FULL_ACTION_WEIGHT = 0.1


class A1x2Rod(LeggedTask):
    """Two A1s under one rod, carrying it to a target on the floor."""

    def build_scene(self) -> mujoco.MjSpec:
        return rod.build_scene(self.robot_cfgs["a"][0].model)

    @property
    def rod_view(self):
        return self.joined_root

    def rod_to_target(self) -> torch.Tensor:
        """[N, 2] from the rod's centre to the target, world frame."""
        return self.target_xy - self.rod_view.pos_w[:, :2]

    @reward_term
    def task(self) -> torch.Tensor:
        """exp(-|| rod_xy - target ||)."""
        return torch.exp(-torch.linalg.norm(self.rod_to_target(), dim=-1))

    def recorded_state(self) -> dict[str, torch.Tensor]:
        return {"target_xy": self.target_xy}

    # The target command's state, under the names the evaluation and the rollouts read.
    @property
    def target_xy(self) -> torch.Tensor:  # [N, 2] m, world frame
        return self.commands.terms["target"].target_xy

    @target_xy.setter
    def target_xy(self, value: torch.Tensor) -> None:
        self.commands.terms["target"].target_xy = value

    @property
    def reached(self) -> torch.Tensor:  # [N] the episode has reached its target
        return self.commands.terms["target"].reached

    @property
    def last_success(self) -> torch.Tensor:  # [N] the episodes that ended now ended at the target
        return self.commands.terms["target"].last_success

    @property
    def last_reached(self) -> torch.Tensor:  # [N] the episodes that ended now reached it on the way
        return self.commands.terms["target"].last_reached

    def episode_outcomes(self, done: torch.Tensor) -> dict[str, torch.Tensor]:
        target = self.commands.terms["target"]
        near = torch.linalg.norm(self.rod_to_target(), dim=-1) < SUCCESS_RADIUS
        target.reached = target.reached | near
        # A time-out is no fall by definition; a fall never succeeds.
        target.last_success = done & self.time_out & near
        target.last_reached = done & target.reached  # read by the evaluation before the reset clears it
        return {"success": target.last_success, "reached": target.reached}


class rod_target:  # noqa: N801  (a command term: named like the functions)
    """A point on the floor for the rod's centre, drawn at each reset ``distance`` (m) from
    the rod's start, within +- ``angle`` (rad) of the robots' heading; it keeps whether the
    episode has reached it."""

    def __init__(self, cfg, task, distance: float = TARGET_DISTANCE, angle: float = TARGET_ANGLE):
        n = task.num_envs
        self.task, self.distance, self.angle = task, float(distance), float(angle)
        self.target_xy = torch.zeros(n, 2, device=task.device)  # [N, 2] m, world frame
        self.reached = torch.zeros(n, dtype=torch.bool, device=task.device)
        self.last_success = torch.zeros(n, dtype=torch.bool, device=task.device)
        self.last_reached = torch.zeros(n, dtype=torch.bool, device=task.device)

    def resample(self, mask: torch.Tensor) -> None:
        theta = self.task._uniform(self.task.num_envs, self.angle)
        offset = self.distance * torch.stack((torch.cos(theta), torch.sin(theta)), -1)
        target = self.task.rod_view.pos_w[:, :2] + offset  # the rod's start, just written
        self.target_xy = torch.where(mask[:, None], target, self.target_xy)
        self.reached = self.reached & ~mask


def rod_state(task, robot) -> torch.Tensor:
    """The rod's height, orientation, linear velocity (world) and angular velocity (its frame) [N, 11]."""
    view = task.rod_view
    return torch.cat((view.pos_w[:, 2:3], view.quat_w, view.lin_vel_w, view.ang_vel_b), -1)


def target_in_rod_frame(task, robot) -> torch.Tensor:
    """The target relative to the rod's centre, in the rod's heading frame (its yaw) [N, 2]."""
    yaw = quat_to_rpy(task.rod_view.quat_w)[:, 2]
    heading = torch.stack((torch.cos(yaw / 2), torch.zeros_like(yaw), torch.zeros_like(yaw), torch.sin(yaw / 2)), -1)
    delta = torch.cat((task.rod_to_target(), torch.zeros_like(yaw)[:, None]), -1)
    return quat_rotate_inverse(heading, delta)[:, :2]


def robot_terms(name: str) -> dict[str, ObsTermCfg]:
    """One A1's observations: trunk height and orientation, joint angles, every velocity."""
    terms = {"height": "base_height", "quat": "base_quat", "joint_pos": "joint_pos_rel", "joint_vel": "joint_vel",
             "lin_vel": "base_lin_vel", "ang_vel": "base_ang_vel"}
    return {f"{name}_{k}": ObsTermCfg(func, robot=name) for k, func in terms.items()}


def rod_cfg(latent: bool = False, style: bool = False) -> TaskCfg:
    """The rod task; ``latent`` puts the A1 prior on each robot (w = 0.1), ``style``
    adds each robot's style reward, averaged, and the phase observation."""
    policy = {k: v for name in rod.ROBOTS for k, v in robot_terms(name).items()}
    # The task's own observation terms, by reference (no global table holds them).
    policy |= {"rod": ObsTermCfg("tasks.a1x2_rod:rod_state", robot="a"),
               "target": ObsTermCfg("tasks.a1x2_rod:target_in_rod_frame", robot="a")}
    if style:
        policy["phase"] = ObsTermCfg("phase", robot="a")
    terminations = {}
    for name in rod.ROBOTS:
        terminations[f"{name}_low"] = TermCfg("base_below", robot=name, params={"min_height": a1.MIN_TRUNK_HEIGHT})
        terminations[f"{name}_tilted"] = TermCfg("base_tilted", robot=name,
                                                 params={"max_roll": a1.MAX_ROLL, "max_pitch": a1.MAX_PITCH})
    terminations["heights_apart"] = TermCfg("base_height_differs", robot="a",
                                            params={"other": "b", "max_difference": MAX_HEIGHT_DIFFERENCE})
    actions = ActionsCfg(type="latent", prior=PRIOR, full_action_weight=FULL_ACTION_WEIGHT) if latent else ActionsCfg()
    return TaskCfg(
        robots={name: dataclasses.replace(a1.robot_cfg(), name=name) for name in rod.ROBOTS},
        actions=actions,
        observations=ObservationsCfg(
            policy=policy,
            privileged={f"{n}_feet": ObsTermCfg("foot_contact_forces", robot=n) for n in rod.ROBOTS}),
        rewards={"task": RewardTermCfg(weight=TASK_WEIGHT if style else 1.0),  # A1x2Rod.task
                 "style": RewardTermCfg("style", STYLE_WEIGHT if style else 0.0, {"scale": 1.0})},
        monitor=("style",),
        style=StyleCfg(demo=DEMO),
        commands=velocity_command() | {"target": CommandTermCfg("tasks.a1x2_rod:rod_target", {
            "distance": TARGET_DISTANCE, "angle": TARGET_ANGLE})},
        # The robots hang from the rod's ends, so a rolled start would lower one of them by its end's
        # drop, feet into the floor: the start state lifts the rod until its lower end is at the untilted height.
        events=start_state_event(root_half_length=rod.ROD_HALF_LENGTH),
        terminations=terminations,
        runner=RunnerCfg(hidden_dims=(362, 362), paper_rollout=8192),
    )
