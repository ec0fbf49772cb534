"""The paper's A1 task in direct torque control at 100 Hz, and its variants.

Task reward ``exp(-5 * || v_xy - v_des ||)`` with ``v_des = (0.23, 0)`` m/s,
episodes of 1000 control steps, falls end an episode.
"""

from __future__ import annotations

import torch

import robots.a1 as a1
from lap_warp.registry import register_task
from lap_warp.rewards import reward_term
from lap_warp.task import LeggedTask
from lap_warp.task_cfg import RobotCfg, TaskCfg, TerminationsCfg


class A1Flat(LeggedTask):
    """Unitree A1 walking at a commanded planar velocity on flat ground."""

    @reward_term
    def task(self) -> torch.Tensor:
        """Tracking of the desired planar velocity: exp(-5 * || v_xy - v_des ||)."""
        error = torch.linalg.norm(self.base_lin_vel_w[:, :2] - self.command_vel_w, dim=-1)
        return torch.exp(-5.0 * error)

    @reward_term
    def alive(self) -> torch.Tensor:
        """1 for every step not ending in a fall."""
        return (~self.terminated).float()

    @reward_term
    def torque_l2(self) -> torch.Tensor:
        """Squared norm of the normalised torque command (use a negative weight)."""
        return self.applied_action.square().sum(-1)

    @reward_term
    def joint_vel_l2(self) -> torch.Tensor:
        """Squared norm of the joint velocities (use a negative weight)."""
        return self.joint_vel.square().sum(-1)


def a1_robot_cfg() -> RobotCfg:
    return RobotCfg(
        model="robots/a1/a1.xml",
        joint_names=a1.JOINT_NAMES,
        trunk_body=a1.TRUNK_BODY,
        foot_touch_sensors=tuple(f"{leg}_touch" for leg in a1.LEGS),
        standing_joint_pos=a1.STANDING_JOINT_POS,
        standing_height=a1.STANDING_HEIGHT,
    )


def a1_flat_cfg() -> TaskCfg:
    return TaskCfg(
        robot=a1_robot_cfg(),
        rewards={"task": 1.0},
        terminations=TerminationsCfg(a1.MIN_TRUNK_HEIGHT, a1.MAX_ROLL, a1.MAX_PITCH),
    )


register_task("a1_flat", A1Flat, a1_flat_cfg)
