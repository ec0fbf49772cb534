"""Termination terms: each returns [N] bool, true where the episode ends in a fall."""

from __future__ import annotations

import torch

from lap_warp.errors import LapWarpError
from lap_warp.math_utils import quat_to_rpy, wrap_to_pi
from lap_warp.mdp.registry import TermTable
from lap_warp.mdp.rewards import undesired_contacts

TERMINATIONS = TermTable("termination")
term = TERMINATIONS.term


@term
def base_below(task, robot, min_height: float) -> torch.Tensor:
    """The base is lower than ``min_height`` (m)."""
    return robot.base.pos_w[:, 2] < min_height


@term
class body_contact(undesired_contacts):  # noqa: N801  (a term: named like the functions)
    """Any of the named bodies (``bodies``: regular expressions) touches the ground, their
    feet's geoms left out: legged_gym's ``terminate_after_contacts_on``, which, unlike a base
    height, means the same on a plane and on a terrain whose ground rises and falls. It reads
    the contact pool as ``undesired_contacts`` does."""

    def __call__(self, task, robot, bodies: tuple[str, ...]) -> torch.Tensor:
        return super().__call__(task, robot, bodies) > 0


@term
def base_tilted(task, robot, max_roll: float, max_pitch: float) -> torch.Tensor:
    """The base is rolled or pitched beyond the limits (rad)."""
    rpy = quat_to_rpy(robot.base.quat_w)
    return (rpy[:, 0].abs() > max_roll) | (rpy[:, 1].abs() > max_pitch)


@term
def base_height_outside(task, robot, low: float, high: float) -> torch.Tensor:
    """The base height is outside [low, high] (m)."""
    z = robot.base.pos_w[:, 2]
    return (z < low) | (z > high)


@term
def base_rpy_outside(task, robot, roll: tuple, pitch: tuple, max_yaw: float) -> torch.Tensor:
    """Roll or pitch of the base outside [low, high] (rad), or its yaw further than
    ``max_yaw`` (rad) from the commanded direction."""
    rpy = quat_to_rpy(robot.base.quat_w)
    yaw_error = wrap_to_pi(rpy[:, 2] - task.command_dir)
    return ((rpy[:, 0] < roll[0]) | (rpy[:, 0] > roll[1]) | (rpy[:, 1] < pitch[0]) | (rpy[:, 1] > pitch[1])
            | (yaw_error.abs() > max_yaw))


@term
def base_height_differs(task, robot, other: str, max_difference: float) -> torch.Tensor:
    """The base heights of ``robot`` and the task's robot ``other`` differ by more than ``max_difference`` (m)."""
    if other not in task.robots:
        raise LapWarpError(f"base_height_differs: no robot named '{other}'; the task's robots: {sorted(task.robots)}")
    return (robot.base.pos_w[:, 2] - task.robots[other].base.pos_w[:, 2]).abs() > max_difference
