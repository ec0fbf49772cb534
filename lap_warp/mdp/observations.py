"""Observation terms: each returns [N, k] for one robot of the task."""

from __future__ import annotations

import torch

from lap_warp.mdp.registry import TermTable

OBSERVATIONS = TermTable("observation")
term = OBSERVATIONS.term


@term
def base_height(task, robot) -> torch.Tensor:
    """Height of the base above the world origin [N, 1]."""
    return robot.base.pos_w[:, 2:3]


@term
def base_quat(task, robot) -> torch.Tensor:
    """Orientation of the base (w, x, y, z) [N, 4]."""
    return robot.base.quat_w


@term
def joint_pos_rel(task, robot) -> torch.Tensor:
    """Joint angles from the standing pose [N, J]."""
    return robot.joint_pos - robot.standing_joint_pos


@term
def coordinates(task, robot, skip: int = 0) -> torch.Tensor:
    """The robot's generalised coordinates in the model's order (base first), without the
    first ``skip`` (a benchmark leaves out the planar position) [N, nq_robot - skip]."""
    return task.sim.qpos[:, robot.qpos_ids.sort().values[skip:]]


@term
def dof_vel(task, robot, model_order: bool = False) -> torch.Tensor:
    """Velocities of all the robot's coordinates, base first, then the joints in the
    actuators' order (or all in the model's, as a benchmark has them) [N, nv_robot]."""
    return task.sim.qvel[:, robot.dof_ids.sort().values if model_order else robot.dof_ids]


@term
def command_velocity(task, robot) -> torch.Tensor:
    """The commanded planar velocity in the world frame [N, 2]."""
    return task.command_vel_w


@term
def phase(task, robot) -> torch.Tensor:
    """sin and cos of the demonstration's phase [N, 2]."""
    return task.phase_features()


@term
def foot_contact_forces(task, robot) -> torch.Tensor:
    """Normal contact force of each foot over the robot's weight [N, feet]. A
    world that starts its episode now reads none: its touch sensors hold the
    last episode's forces until its first physics step (unless resets run a
    full forward pass, ``sim.reset_refresh``)."""
    forces = robot.foot_forces / robot.weight
    if task.cfg.sim.reset_refresh != "full":
        forces = forces * (task.episode_steps > 0).unsqueeze(-1)
    return forces


@term
def base_lin_vel(task, robot) -> torch.Tensor:
    """Linear velocity of the base in the world frame [N, 3]."""
    return robot.base.lin_vel_w


@term
def base_ang_vel(task, robot) -> torch.Tensor:
    """Angular velocity of the base in its own frame [N, 3]."""
    return robot.base.ang_vel_b


@term
def joint_vel(task, robot) -> torch.Tensor:
    """Joint velocities [N, J]."""
    return robot.joint_vel
