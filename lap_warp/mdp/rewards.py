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
