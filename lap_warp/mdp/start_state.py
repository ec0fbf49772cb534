"""The start state: where each episode begins, as a reset event term.

``start_state`` draws every world's state at each reset: each robot's
standing pose plus uniform noise (its parameters, ``events.start_state.params``
in a config), the free body that hinged robots hang from (the rod), and,
where a demonstration drives the phase, the phase and a demonstration state
for a share of the resets. It draws for every world and writes only the
worlds of the mask (no host sync), keeping each one's planar place unless the
task resets without it (``LeggedTask.reset_all(keep_place=False)``).

The event manager runs it before the other reset events and the commands,
so that they see the state it writes (a target drawn from the rod's start, a
push of the standing robot). A term of one's own that writes the start state
instead says so with ``restarts_worlds = True``.
"""

from __future__ import annotations

import torch

from lap_warp.config import at_least, between, check_values
from lap_warp.errors import LapWarpError
from lap_warp.sim.robot import sample_root_start


class start_state:  # noqa: N801  (a term: named like the functions)
    """The standing pose plus uniform noise, +- each parameter: joint angles (rad) and
    velocities (rad/s), a free base's height (m), roll and pitch (rad), yaw (``yaw_range``,
    rad), linear (m/s) and angular (rad/s) velocity; a hinged base's hinges take the roll
    and pitch noise and the angular velocity noise. ``from_demo_prob``: the share of resets
    that start from the demonstration's state at the drawn phase instead.
    ``root_half_length`` (m): where the robots hang from the joined root's ends, this far
    along its y axis from its centre (the rod); a rolled start lifts the root until its lower
    end is at the untilted height, so that no robot starts with its feet in the floor (0: no lift)."""

    restarts_worlds = True  # the task refuses a config without such a reset event

    def __init__(self, cfg, task, joint_pos_noise: float = 0.1, joint_vel_noise: float = 0.1,
                 height_noise: float = 0.01, rpy_noise: float = 0.05, yaw_range: float = 0.0,
                 lin_vel_noise: float = 0.05, ang_vel_noise: float = 0.05, from_demo_prob: float = 0.0,
                 root_half_length: float = 0.0):
        params = dict(joint_pos_noise=joint_pos_noise, joint_vel_noise=joint_vel_noise, height_noise=height_noise,
                      rpy_noise=rpy_noise, yaw_range=yaw_range, lin_vel_noise=lin_vel_noise,
                      ang_vel_noise=ang_vel_noise, from_demo_prob=from_demo_prob, root_half_length=root_half_length)
        check_params(params, "events: start_state's ")
        # The robots' samplers read the noise by these names (lap_warp.sim.robot.Robot.sample_start).
        for name, value in params.items():
            setattr(self, name, float(value))
        self.task = task
        if self.from_demo_prob > 0:
            if task.demo is None:
                raise LapWarpError("events: start_state's from_demo_prob needs style.demo (a demonstration file)")
            if len(task.robots) > 1 or task.robot.base.kind != "free":
                raise LapWarpError("events: start_state's from_demo_prob: a demonstration state is one free robot's")
        if self.root_half_length > 0 and task.joined_root is None:
            raise LapWarpError("events: start_state's root_half_length lifts the body the robots hang from, "
                               "and this task's robots hang from none")

    def sample(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """Candidate start states for every world: (qpos [N, nq], qvel [N, nv], phase [N] or
        None where no demonstration drives it)."""
        t, n = self.task, self.task.num_envs
        qpos = t.sim.default_qpos.expand(n, -1).clone()
        qvel = t.sim.default_qvel.expand(n, -1).clone()
        for robot in t.robots.values():
            qpos[:, robot.qpos_ids], qvel[:, robot.dof_ids] = robot.sample_start(n, t._uniform, self,
                                                                                 t.sim.default_qpos)
        root = t.joined_root
        if root is not None:
            qpos[:, root.qpos_index], qvel[:, root.dof_index] = sample_root_start(
                root, n, t._uniform, self, t._root_height, t.sim.default_qpos)
            if self.root_half_length > 0:
                adr = root.qpos_adr
                w, x, y, z = qpos[:, adr + 3 : adr + 7].unbind(-1)
                # |z| of the rotated (0, L, 0): the lower end's drop
                qpos[:, adr + 2] += self.root_half_length * (2.0 * (y * z + w * x)).abs()
        if t.demo is None or t.cycle_length == 1:
            return qpos, qvel, None
        phase = torch.randint(0, t.cycle_length, (n,), generator=t.generator, device=t.device)
        if self.from_demo_prob > 0:
            use_demo = torch.rand(n, generator=t.generator, device=t.device) < self.from_demo_prob
            r = t.robot.base.qpos_adr
            demo_qpos, demo_qvel = t.demo.start_states(phase, qpos[:, r : r + 2])
            qpos = torch.where(use_demo[:, None], demo_qpos, qpos)
            qvel = torch.where(use_demo[:, None], demo_qvel, qvel)
        return qpos, qvel, phase

    def __call__(self, mask: torch.Tensor) -> None:
        t = self.task
        qpos, qvel, phase = self.sample()
        # Start where the world is now in the plane, so worlds spread over the floor don't pile up
        # in one place, unless the state is not finite.
        if t.keep_place:
            for base in t.start_bases:
                here = base.pos_w[:, :2]
                r = base.qpos_adr
                qpos[:, r : r + 2] = torch.where(torch.isfinite(here), here, 0.0)
        t.sim.reset(mask, qpos, qvel)
        if phase is not None:
            t.phase = torch.where(mask, phase, t.phase)


# What the parameters may be; the front ends check them too, before the task is built.
PARAM_RULES = {
    **{name: at_least(0.0) for name in ("joint_pos_noise", "joint_vel_noise", "height_noise", "rpy_noise",
                                        "yaw_range", "lin_vel_noise", "ang_vel_noise", "root_half_length")},
    "from_demo_prob": between(0.0, 1.0),
}


def check_params(params: dict, prefix: str) -> None:
    """One line for the first of ``params`` (those given of the start state's) that means nothing."""
    for name, value in params.items():
        if value is None and name in PARAM_RULES:
            raise LapWarpError(f"{prefix}{name} must be a number, got None")
    check_values(params, {name: rule for name, rule in PARAM_RULES.items() if name in params}, prefix)
