"""The demonstration as a task sees it: a gait cycle indexed by the phase.

One demonstration drives three things, all from the same arrays:
  * the phase variable: step index modulo the cycle length (``length``);
  * the style reward's target pose at each phase (``pose``): torso height,
    torso roll / pitch / yaw and the joint angles, joints matched by name;
  * resets from demonstration states (``start_states``), with the phase that
    matches them, so the phase the policy sees is the one of its state;
  * the expert's commands at each phase (``actions``), for action terms
    biased by them.
The demo must be sampled at the task's control rate: one control step
advances the phase by one sample.
"""

from __future__ import annotations

import numpy as np
import torch

from lap_warp.errors import LapWarpError
from lap_warp.prior.demos import load_demo

# Relative slack on the demo rate against the control rate (float round-off).
_RATE_TOL = 1e-6


class Reference:
    """A demonstration on the task's device, ready to be indexed by phase."""

    def __init__(self, demo, control_dt: float, root_qpos: int | None, device):
        rate = 1.0 / control_dt
        if abs(demo.rate_hz - rate) > _RATE_TOL * rate:
            raise LapWarpError(
                f"demonstration sampled at {demo.rate_hz:g} Hz but the task steps at {rate:g} Hz "
                "(sim.timestep x sim.decimation); record the demo at the control rate"
            )
        as_tensor = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32, device=device)  # noqa: E731
        self.length = demo.num_steps
        self.root_qpos = root_qpos
        # [T, 4 + J]: height, roll, pitch, yaw, joint angles in the robot's joint order.
        self.pose = as_tensor(
            np.concatenate((demo.trunk_height[:, None], demo.trunk_rpy, demo.joint_pos), axis=1)
        )
        self.qpos = as_tensor(demo.qpos)
        self.qvel = as_tensor(demo.qvel)
        self.actions = as_tensor(demo.actions)  # [T, J] the expert's commands, in the robot's joint order

    def target_pose(self, phase: torch.Tensor) -> torch.Tensor:
        """[N, 4 + J] reference pose of each world at its phase."""
        return self.pose[phase]

    def start_states(self, phase: torch.Tensor, xy: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Full (qpos, qvel) of the demonstration at ``phase``, moved to the
        planar positions ``xy`` [N, 2] (the demo's own x, y are where the
        expert happened to be). Only where the demo's states fit the model
        (``root_qpos`` is known)."""
        qpos = self.qpos[phase].clone()
        qpos[:, self.root_qpos : self.root_qpos + 2] = xy
        return qpos, self.qvel[phase].clone()


def load_reference(path, task) -> Reference:
    """Load and check ``path`` against ``task``'s robot (joints by name, model
    sizes, rate)."""
    mjm, robot = task.sim.mjm, task.robot
    # The demo is one free robot's: its full states fit the model only where that robot is alone in it.
    alone = len(task.robots) == 1 and robot.base.kind == "free"
    demo = load_demo(path, joint_names=robot.cfg.joint_names, nq=mjm.nq if alone else None,
                     nv=mjm.nv if alone else None)
    return Reference(demo, task.control_dt, robot.base.qpos_adr if alone else None, task.device)
