"""Reward terms: each returns [N] for one robot of the task. A config's
``rewards`` names them (a task's own ``@reward_term`` method of the same name
comes first), with weights per step."""

from __future__ import annotations

import torch

from lap_warp.math_utils import quat_to_rpy, wrap_to_pi
from lap_warp.mdp.registry import TermTable

REWARDS = TermTable("reward")
term = REWARDS.term


@term
def planar_velocity_tracking(task, robot, sharpness: float = 5.0) -> torch.Tensor:
    """exp(-sharpness * || v_xy - v_des ||): 1 for the commanded planar velocity exactly."""
    error = torch.linalg.norm(robot.base.lin_vel_w[:, :2] - task.command_vel_w, dim=-1)
    return torch.exp(-sharpness * error)


@term
def alive(task, robot) -> torch.Tensor:
    """1 for every step not ending in a fall."""
    return (~task.terminated).float()


@term
def torque_l2(task, robot) -> torch.Tensor:
    """Squared norm of the robot's motor commands (use a negative weight)."""
    return task.sim.ctrl[:, robot.actuator_ids].square().sum(-1)


@term
def joint_vel_l2(task, robot) -> torch.Tensor:
    """Squared norm of the joint velocities (use a negative weight)."""
    return robot.joint_vel.square().sum(-1)


def stance_schedule(task, stance_share: float, offsets: tuple[float, ...]) -> torch.Tensor:
    """[N, feet] whether each foot should be on the ground at the task's phase: foot i is
    in stance for the first ``stance_share`` of its cycle, shifted by ``offsets[i]`` cycles."""
    phase = task.phase.float() / task.cycle_length
    legs = torch.stack([(phase + offset) % 1.0 for offset in offsets], -1)
    return legs < stance_share


def foot_contact(robot, force_share: float) -> torch.Tensor:
    """[N, feet] whether each foot bears more than ``force_share`` of the robot's weight."""
    return robot.foot_forces > force_share * robot.weight


def gait_contact(task, robot, stance_share: float, offsets: tuple[float, ...], force_share: float) -> torch.Tensor:
    """[N] share of the feet whose contact is the schedule's (``stance_schedule``; 1: all)."""
    expected = stance_schedule(task, stance_share, offsets)
    return (foot_contact(robot, force_share) == expected).float().mean(-1)


@term
def style(task, robot, scale: float = 1.0) -> torch.Tensor:
    """DeepMimic-style pose imitation: exp(-scale * || q - q_ref[phase] ||) over
    base height, roll / pitch / yaw and the joint angles. The reference
    heading is turned to the commanded direction, so a task with any
    direction imitates the gait, not the demo's heading."""
    ref = task.demo.target_pose(task.phase)
    pose = torch.cat((robot.base.pos_w[:, 2:3], quat_to_rpy(robot.base.quat_w), robot.joint_pos), dim=-1)
    diff = pose - ref
    yaw_error = wrap_to_pi(diff[:, 3] - task.command_dir)
    diff = torch.cat((diff[:, :3], yaw_error[:, None], diff[:, 4:]), dim=-1)
    return torch.exp(-scale * torch.linalg.norm(diff, dim=-1))


def forward_speed(task, robot) -> torch.Tensor:
    """[N] the base's planar velocity along the commanded direction (m/s)."""
    heading = torch.stack((torch.cos(task.command_dir), torch.sin(task.command_dir)), -1)
    return (robot.base.lin_vel_w[:, :2] * heading).sum(-1)


@term
def forward_speed_tracking(task, robot, sharpness: float = 1.0) -> torch.Tensor:
    """exp(-sharpness * (v_forward - v_des)^2), v_forward along the commanded direction."""
    return torch.exp(-sharpness * (forward_speed(task, robot) - task.commands.velocity.speed).square())


@term
def gait_contact_schedule(task, robot, stance_share: float, offsets: tuple[float, ...],
                          force_share: float) -> torch.Tensor:
    """Share of the feet whose contact is the schedule's (``gait_contact``; 1: all)."""
    return gait_contact(task, robot, stance_share, offsets, force_share)


@term
def swing_height_l2(task, robot, height: float, sole_below_body: float, stance_share: float,
                    offsets: tuple[float, ...]) -> torch.Tensor:
    """Squared miss of the swinging soles' ``height`` (m^2; a negative weight): each foot's
    sole ``sole_below_body`` under its body's origin, swinging where the schedule says."""
    swing = ~stance_schedule(task, stance_share, offsets)
    sole = task.sim.xpos_w[:, robot.foot_body_ids, 2] - sole_below_body
    return (swing * (sole - height).square()).sum(-1)


@term
def base_level_exp(task, robot, sharpness: float = 10.0) -> torch.Tensor:
    """exp(-sharpness (roll^2 + pitch^2)) of the base: 1 when level."""
    rpy = quat_to_rpy(robot.base.quat_w)
    return torch.exp(-sharpness * rpy[:, :2].square().sum(-1))


@term
def lateral_motion_l2(task, robot) -> torch.Tensor:
    """Speed across the commanded direction squared plus yaw rate squared (a negative weight)."""
    side = torch.stack((-torch.sin(task.command_dir), torch.cos(task.command_dir)), -1)
    lateral = (robot.base.lin_vel_w[:, :2] * side).sum(-1)
    return lateral.square() + robot.base.ang_vel_b[:, 2].square()


@term
def base_height_l2(task, robot, target: float) -> torch.Tensor:
    """Squared distance of the base from the height ``target`` (m^2; a negative weight)."""
    return (robot.base.pos_w[:, 2] - target).square()


@term
class joint_deviation_l2:  # noqa: N801  (a term: named like the functions)
    """Squared distance of the named joints from the standing pose (a negative weight)."""

    def __init__(self, cfg, task):
        self.ids = None

    def __call__(self, task, robot, joints: tuple[str, ...]) -> torch.Tensor:
        if self.ids is None:  # once: a list index would be copied to the device at every step
            self.ids = torch.tensor([robot.cfg.joint_names.index(j) for j in joints], device=task.device)
        return (robot.joint_pos[:, self.ids] - robot.standing_joint_pos[self.ids]).square().sum(-1)


@term
class action_rate_l2:  # noqa: N801
    """Squared change of the raw action since the last step (a negative weight); 0 at an episode's start."""

    def __init__(self, cfg, task):
        self.last = torch.zeros(task.num_envs, task.num_actions, device=task.device)
        self.task = task

    def __call__(self, task, robot) -> torch.Tensor:
        value = (task.raw_action - self.last).square().sum(-1)
        self.last = task.raw_action.clone()  # cloned: the runner may write its next action into the same buffer
        return value

    def reset(self, mask: torch.Tensor) -> None:
        self.last = self.last.masked_fill(mask[:, None], 0.0)


@term
def healthy(task, robot, healthy_z: tuple[float, float] | None = None) -> torch.Tensor:
    """1 while the base's height is within ``healthy_z`` (m), a benchmark's healthy state; 1 always where it is None."""
    if healthy_z is None:
        return torch.ones(task.num_envs, device=task.device)
    z = robot.base.pos_w[:, 2]
    return ((z >= healthy_z[0]) & (z <= healthy_z[1])).float()


@term
class gym_benchmark:  # noqa: N801
    """A Gymnasium benchmark's reward: forward_weight * forward velocity + healthy_reward
    * (the torso's height within ``healthy_z``, or always where it is None) - ctrl_cost_weight
    * sum(ctrl^2); the velocity is the displacement over the step of the torso, or of the
    whole body's centre of mass (``com``)."""

    def __init__(self, cfg, task):
        self.task = task
        self.x_before = self.velocity = None
        self.com = bool(cfg.params.get("com", False))
        if self.com:  # the centre of mass is read from body kinematics, refreshed after every step and reset
            task.use_body_kinematics()

    def position(self, robot) -> torch.Tensor:
        if self.com:
            return self.task.sim.subtree_com[:, robot.base.body_id, 0]
        return robot.base.pos_w[:, 0]

    def before_step(self) -> None:
        self.x_before = self.position(self.task.robot).clone()

    def __call__(self, task, robot, forward_weight: float, healthy_reward: float, ctrl_cost_weight: float,
                 healthy_z: tuple[float, float] | None = None, com: bool = False) -> torch.Tensor:
        self.velocity = (self.position(robot) - self.x_before) / task.control_dt  # m/s, kept for a reader
        ctrl = task.applied_action.clamp(-1.0, 1.0).square().sum(-1)
        return forward_weight * self.velocity + healthy_reward * healthy(task, robot, healthy_z) - ctrl_cost_weight * ctrl
