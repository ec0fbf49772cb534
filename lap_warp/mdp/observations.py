"""Observation terms: each returns [N, k] for one robot of the task."""

from __future__ import annotations

import torch

from lap_warp.errors import LapWarpError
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


@term
def projected_gravity(task, robot) -> torch.Tensor:
    """The unit gravity vector in the base's frame, as an IMU senses it [N, 3]: (0, 0, -1) when level."""
    # R^T (0, 0, -1): minus the third row of the rotation matrix, written out (no constant
    # tensor built at every step: that is a copy from the host).
    w, x, y, z = robot.base.quat_w.unbind(-1)
    return -torch.stack((2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)), -1)


@term
def last_action(task, robot) -> torch.Tensor:
    """The policy's last raw action [N, raw action dim]; zero in a world whose episode starts now."""
    return task.raw_action * (task.episode_steps > 0).unsqueeze(-1)


@term
def velocity_command(task, robot, command: str = "velocity") -> torch.Tensor:
    """The command term ``command``'s body-frame velocity command (vx, vy m/s; wz rad/s) [N, 3]."""
    return command_term(task, command).command


@term
def base_lin_vel_b(task, robot) -> torch.Tensor:
    """Linear velocity of the base in its own frame [N, 3] (privileged: no robot senses it directly)."""
    return robot.base.lin_vel_b


def command_term(task, name: str):
    """The task's command term ``name`` that has a body-frame ``command``; a one-line error otherwise."""
    term_ = task.commands.terms.get(name)
    if term_ is None or not hasattr(term_, "command"):
        raise LapWarpError(f"the task has no velocity command term '{name}' (a body_velocity command); "
                           f"its commands: {sorted(task.commands.terms)}")
    return term_
