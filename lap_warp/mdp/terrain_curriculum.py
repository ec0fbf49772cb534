"""The terrain curriculum (legged_gym's rule) and the placement of each world in its cell.

Every world has a column of the terrain grid (its type, fixed: world ``i`` takes
column ``i % cols``) and a row (its level, the difficulty). At a world's reset,
from the episode that ends:
  - it walked farther from its cell's origin than half a cell: one level up;
  - else, it walked less than half its commanded distance (the commanded planar
    speed times the episode's time limit): one level down (not below 0);
  - a world that passes the top level goes to a level drawn uniformly from all.
A world that has not taken a step (the first reset) keeps its level. The new
level's origin is where the ``terrain_origin`` reset event then puts the world.

Both read the task's ``terrain`` (a ``lap_warp.sim.terrain.Terrain``, its
``origins`` [rows, cols, 3]).
"""

from __future__ import annotations

import torch

from lap_warp.errors import LapWarpError
from lap_warp.mdp.curricula import term
from lap_warp.mdp.events import term as event_term


def _terrain(task, where: str):
    terrain = getattr(task, "terrain", None)
    if terrain is None or not hasattr(terrain, "origins"):
        raise LapWarpError(f"{where}: the task has no terrain (task.terrain, a lap_warp.sim.terrain.Terrain)")
    return terrain


def commanded_speed(task) -> torch.Tensor:
    """The commanded planar speed [N] (m/s): a command term's ``command`` [N, 3] (vx, vy, wz in
    the body frame) where one has it, else the planar-velocity term's ``vel_w`` [N, 2]."""
    for command in task.commands.terms.values():
        value = getattr(command, "command", None)
        if isinstance(value, torch.Tensor) and value.dim() == 2 and value.shape[1] >= 2:
            return value[:, :2].norm(dim=-1)
    if task.commands.velocity is not None:
        return task.commands.velocity.vel_w.norm(dim=-1)
    raise LapWarpError("curriculum.terrain_levels: the task has no velocity command (a command term with "
                       "'command' [N, 3], or a planar_velocity term)")


def next_levels(level: torch.Tensor, walked: torch.Tensor, commanded: torch.Tensor, half_cell: float,
                rows: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """legged_gym's rule for every world: ``walked`` and ``commanded`` distances [N] (m) ->
    the next level [N] (long)."""
    up = walked > half_cell
    down = (walked < 0.5 * commanded) & ~up
    level = level + up.long() - down.long()
    drawn = torch.randint(0, rows, level.shape, generator=generator, device=level.device)
    return torch.where(level >= rows, drawn, level.clamp(min=0))


@term
class terrain_levels:  # noqa: N801  (a term: named like the functions)
    """The terrain level of each world, by legged_gym's rule (the module's docstring); the
    worlds start on levels drawn uniformly from 0 to ``max_init_level``."""

    def __init__(self, cfg, task, max_init_level: int = 0):
        terrain = _terrain(task, "curriculum.terrain_levels")
        self.task = task
        self.origins = torch.as_tensor(terrain.origins, dtype=torch.float32, device=task.device)  # [rows, cols, 3]
        self.rows, self.cols = int(self.origins.shape[0]), int(self.origins.shape[1])
        if not 0 <= max_init_level < self.rows:
            raise LapWarpError(f"curriculum.terrain_levels: max_init_level must be in [0, {self.rows - 1}], "
                               f"got {max_init_level}")
        self.half_cell = 0.5 * float(terrain.cfg.cell_size)
        self.episode_s = float(task.max_episode_length) * float(task.control_dt)
        n = task.num_envs
        commanded_speed(task)  # a task without a velocity command is refused now, not at its first reset
        self.level = torch.randint(0, max_init_level + 1, (n,), generator=task.generator, device=task.device)
        self.col = torch.arange(n, device=task.device) % self.cols
        self.origin_w = self.origins[self.level, self.col]  # [N, 3] the origin of each world's cell

    def __call__(self, mask: torch.Tensor) -> None:
        t = self.task
        ended = mask & (t.episode_steps > 0)
        walked = (t.robot.base.pos_w[:, :2] - self.origin_w[:, :2]).norm(dim=-1)
        walked = torch.where(torch.isfinite(walked), walked, 0.0)
        commanded = commanded_speed(t) * self.episode_s
        new = next_levels(self.level, walked, commanded, self.half_cell, self.rows, t.generator)
        self.level = torch.where(ended, new, self.level)
        self.origin_w = torch.where(mask[:, None], self.origins[self.level, self.col], self.origin_w)

    def log(self) -> dict[str, torch.Tensor]:
        return {"Curriculum/terrain_level": self.level.float().mean()}

    def state_dict(self) -> dict:
        return {"level": self.level.cpu(), "rows": self.rows, "cols": self.cols}

    def load_state_dict(self, state: dict) -> None:
        """The saved levels, each world's where the world counts agree; else each world draws the
        level of a saved world of its column (the saved run's levels per type, in other worlds).
        A terrain of another shape keeps the start levels: they would name other cells. The
        worlds stay on the cells they stand on (``origin_w``), by which their running episodes
        are judged, and go to their levels' cells at their next reset."""
        saved = torch.as_tensor(state["level"], dtype=torch.long, device=self.level.device)
        if (int(state.get("rows", self.rows)), int(state.get("cols", self.cols))) != (self.rows, self.cols):
            return
        n = self.level.numel()
        if saved.numel() == n:
            level = saved
        else:
            # Saved world j had column j % cols: world i takes saved world col_i + cols * k, k drawn.
            per_col = ((saved.numel() - self.col + self.cols - 1) // self.cols).clamp(min=0)  # saved worlds per column
            k = (torch.rand(n, generator=self.task.generator, device=self.level.device) * per_col).long()
            drawn = saved[(self.col + self.cols * k).clamp(max=saved.numel() - 1)]
            level = torch.where(per_col > 0, drawn, self.level)  # a column no saved world had keeps its start
        self.level = level.clamp(0, self.rows - 1)


@event_term
class terrain_origin:  # noqa: N801
    """At a reset, each free base moved to its cell's origin (the ``terrain_levels``
    curriculum's; without one, level 0 of the world's column), its start height on top
    of the origin's, its planar position spread by up to +- ``spread`` m."""

    places_worlds = True  # placement, not randomisation: kept by an evaluation without randomisation

    def __init__(self, cfg, task, spread: float = 0.0):
        if not 0.0 <= spread:
            raise LapWarpError(f"events: terrain_origin's spread must be >= 0 m, got {spread}")
        terrain = _terrain(task, "events.terrain_origin")
        self.task, self.spread = task, float(spread)
        origins = torch.as_tensor(terrain.origins, dtype=torch.float32, device=task.device)
        self.fixed = origins[0, torch.arange(task.num_envs, device=task.device) % origins.shape[1]]
        self.levels = None  # the curriculum term, found at the first reset (the curricula are made after the events)
        self._looked = False
        self.held = None  # [N, 3] origins an evaluation holds the worlds on (``hold``), or None

    def hold(self, origin_w: torch.Tensor) -> None:
        """Put every world, at its resets, on ``origin_w`` [N, 3] (cells an evaluation chose)
        until ``release``, whatever the curriculum's levels."""
        self.held = torch.as_tensor(origin_w, dtype=torch.float32, device=self.task.device).clone()

    def release(self) -> None:
        self.held = None

    def origin_w(self) -> torch.Tensor:
        """[N, 3] the origin of each world's cell."""
        if self.held is not None:
            return self.held
        if self.levels is None and not self._looked:
            curricula = getattr(self.task, "curriculum", None)
            found = [c for c in getattr(curricula, "terms", []) if isinstance(c, terrain_levels)]
            self.levels, self._looked = (found[0] if found else None), True
        return self.fixed if self.levels is None else self.levels.origin_w

    def __call__(self, mask: torch.Tensor) -> None:
        t = self.task
        origin = self.origin_w()
        qpos = t.sim.qpos.clone()
        for base in t.start_bases:
            a = base.qpos_adr
            planar = origin[:, :2] + t._uniform((t.num_envs, 2), self.spread)
            qpos[:, a : a + 2] = torch.where(mask[:, None], planar, qpos[:, a : a + 2])
            qpos[:, a + 2] = torch.where(mask, qpos[:, a + 2] + origin[:, 2], qpos[:, a + 2])
        t.sim.qpos.copy_(qpos)
        t.sim.kinematics()  # the body poses of the moved worlds
