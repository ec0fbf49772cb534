"""Termination terms: each returns [N] bool, true where the episode ends in a fall."""

from __future__ import annotations

import torch

from lap_warp.math_utils import quat_to_rpy
from lap_warp.mdp.registry import TermTable

TERMINATIONS = TermTable("termination")
term = TERMINATIONS.term


@term
def base_below(task, robot, min_height: float) -> torch.Tensor:
    """The base is lower than ``min_height`` (m)."""
    return robot.base.pos_w[:, 2] < min_height


@term
def base_tilted(task, robot, max_roll: float, max_pitch: float) -> torch.Tensor:
    """The base is rolled or pitched beyond the limits (rad)."""
    rpy = quat_to_rpy(robot.base.quat_w)
    return (rpy[:, 0].abs() > max_roll) | (rpy[:, 1].abs() > max_pitch)
