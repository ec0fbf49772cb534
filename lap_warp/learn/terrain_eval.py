"""What a rough-terrain policy climbs, in whole evaluation episodes, per terrain type and level.

For a task with a terrain (``task.terrain``), the ``terrain_origin`` reset event and a
command term that can hold a command (``velocity_eval.held_command_term``), the
evaluation also runs, with the policy's mean action, the start states of the
evaluation's seed and the randomisation off (the velocity evaluation's nominal set),
two sets of whole episodes in which every world holds the command to walk forward at
``eval.terrain_speed`` m/s (no turning) from the middle of a cell the evaluation chose:

  grid    the worlds spread evenly over every cell of the grid (type by column, level by row)
  climb   the worlds split between the cells of ``CLIMB``: the first level whose stairs
          up are at least 10 cm and whose slopes up are at least 20 degrees

An episode **crosses** its cell when the base leaves the cell (its distance from the
cell's middle in the max norm passes half a cell) before the episode ends; a fall
ends an episode, so a crossing is one without a fall. Per type and level: the
episodes and the share that crossed; per type and overall, the share over all its
levels; the climb set's share, with its 95 % Wilson interval. Beside them the mean
terrain level that training has reached (``terrain_levels``'s, over the training
worlds, per type and overall), where the evaluation runs in a training run.
"""

from __future__ import annotations

import torch

from lap_warp.learn import velocity_eval
from lap_warp.mdp.terrain_curriculum import terrain_levels, terrain_origin

MODES = ("final", "all", "off")  # eval.terrain: at the last evaluation point, at every one, never
# The cells the climbing share reads: (type, the least parameter in the type's unit: m, degrees).
CLIMB = (("stairs_up", 0.10), ("slope_up", 20.0))
PARAM_TOL = 1e-6  # a level's parameter is float32: 0.1 is 0.0999999


def placement_term(task):
    """The task's ``terrain_origin`` event term, or None."""
    return next((e for e in task.events.terms.values() if isinstance(e, terrain_origin)), None)


def applies(task) -> bool:
    """Whether ``task`` can be judged on its terrain (a terrain, its placement event, a held command)."""
    return (getattr(task, "terrain", None) is not None and placement_term(task) is not None
            and velocity_eval.held_command_term(task) is not None)


def grid_cells(terrain, num_worlds: int) -> tuple[torch.Tensor, torch.Tensor]:
    """([N] row, [N] column) of each world: spread evenly over every cell (each cell on
    floor or ceil of N / cells worlds; fewer worlds than cells take cells spread over the grid)."""
    rows, cols = terrain.origins.shape[:2]
    cell = torch.arange(num_worlds) * (rows * cols) // num_worlds
    return cell % rows, cell // rows  # a column's levels side by side: every type gets its share


def climb_levels(terrain) -> dict[str, int]:
    """The level each type of ``CLIMB`` is read at (its first level at least as hard as the
    target), for the types the grid has and that reach the target."""
    out = {}
    for kind, least in CLIMB:
        cols = [c for c, t in enumerate(terrain.types) if t == kind]
        if not cols:
            continue
        hard = [r for r in range(terrain.params.shape[0]) if terrain.params[r, cols[0]] >= least - PARAM_TOL]
        if hard:
            out[kind] = hard[0]
    return out


def climb_cells(terrain, num_worlds: int) -> tuple[torch.Tensor, torch.Tensor] | None:
    """([N] row, [N] column): the worlds split evenly over the climb cells (every column of
    each climb type, at its ``climb_levels`` level); None where the grid has none."""
    levels = climb_levels(terrain)
    cells = [(row, c) for kind, row in levels.items() for c, t in enumerate(terrain.types) if t == kind]
    if not cells:
        return None
    pick = torch.arange(num_worlds) * len(cells) // num_worlds
    table = torch.tensor(cells)
    return table[pick, 0], table[pick, 1]


class CellRun:
    """One whole episode per world of ``task``, each world from the middle of its cell (``rows``,
    ``cols`` [N]) holding a forward command of ``speed`` m/s: ``start``, then
    ``lap_warp.learn.evaluation.evaluate`` with ``prepare`` and ``track``, then ``release`` and ``finish``."""

    def __init__(self, task, rows: torch.Tensor, cols: torch.Tensor, speed: float):
        self.task, self.term, self.placement = task, velocity_eval.held_command_term(task), placement_term(task)
        terrain, dev = task.terrain, task.device
        self.rows, self.cols = rows.to(dev), cols.to(dev)
        origins = torch.as_tensor(terrain.origins, dtype=torch.float32, device=dev)
        self.origin_w = origins[self.rows, self.cols]  # [N, 3]
        self.half_cell = 0.5 * float(terrain.cfg.cell_size)
        self.command = torch.tensor([speed, 0.0, 0.0], device=dev).expand(task.num_envs, 3).clone()
        self.crossed = torch.zeros(task.num_envs, dtype=torch.bool, device=dev)

    def start(self) -> None:
        self.term.hold(self.command)  # before the reset, so that no draw replaces it
        self.placement.hold(self.origin_w)

    def prepare(self):
        self.term.hold(self.command)
        return self.task.get_observations()

    def track(self, step: int, live: torch.Tensor, done: torch.Tensor) -> None:
        """After each step: a world whose first episode still runs (a world that this step ended
        is back at its start) and whose base has left its cell has crossed it."""
        out = (self.task.robot.base.pos_w[:, :2] - self.origin_w[:, :2]).abs().amax(-1) > self.half_cell
        self.crossed |= live & ~done & out

    def release(self) -> None:
        self.placement.release()
        self.term.release()

    def shares(self) -> tuple[torch.Tensor, torch.Tensor]:
        """([rows, cols] episodes, [rows, cols] crossed) counted per cell (one host read)."""
        shape = self.task.terrain.origins.shape[:2]
        cell = self.rows * shape[1] + self.cols
        count = torch.zeros(shape[0] * shape[1], device=self.crossed.device).index_add_(
            0, cell, torch.ones_like(self.crossed, dtype=torch.float32))
        crossed = torch.zeros_like(count).index_add_(0, cell, self.crossed.float())
        return count.view(shape).cpu(), crossed.view(shape).cpu()


def _share(crossed: float, count: float) -> float | None:
    return crossed / count if count else None


def grid_result(terrain, count: torch.Tensor, crossed: torch.Tensor) -> dict:
    """Per type (the columns of a type together) and level: episodes and the crossing share."""
    by_type = {}
    for kind in dict.fromkeys(terrain.types):
        cols = [c for c, t in enumerate(terrain.types) if t == kind]
        n, k = count[:, cols].sum(1), crossed[:, cols].sum(1)  # [rows]
        levels = {str(r): {"param": round(float(terrain.params[r, cols[0]]), 6), "episodes": int(n[r]),
                           "crossed": _share(float(k[r]), float(n[r]))} for r in range(count.shape[0]) if n[r] > 0}
        by_type[kind] = {"episodes": int(n.sum()), "crossed": _share(float(k.sum()), float(n.sum())),
                         "levels": levels}
    return {"episodes": int(count.sum()), "crossed": _share(float(crossed.sum()), float(count.sum())),
            "by_type": by_type}


def climb_result(terrain, count: torch.Tensor, crossed: torch.Tensor) -> dict:
    """The climb set: per climb type its level, parameter, episodes and share; the share of all, with
    its 95 % Wilson interval."""
    out = {}
    for kind, row in climb_levels(terrain).items():
        cols = [c for c, t in enumerate(terrain.types) if t == kind]
        n, k = float(count[row, cols].sum()), float(crossed[row, cols].sum())
        out[kind] = {"level": row, "param": round(float(terrain.params[row, cols[0]]), 6), "episodes": int(n),
                     "crossed": _share(k, n)}
    n, k = int(count.sum()), int(round(float(crossed.sum())))
    low, high = velocity_eval.wilson_interval(k, n)
    return out | {"episodes": n, "crossed": _share(k, n), "ci_low": low, "ci_high": high}


def levels_reached(task) -> dict | None:
    """The mean terrain level of ``task``'s worlds (a training task's curriculum), overall and per
    type; None where it has no ``terrain_levels`` term (one host read)."""
    found = [c for c in getattr(getattr(task, "curriculum", None), "terms", []) if isinstance(c, terrain_levels)]
    if not found or getattr(task, "terrain", None) is None:
        return None
    term, types = found[0], task.terrain.types
    level, col = term.level.float().cpu(), term.col.cpu()
    per_type = {}
    for kind in dict.fromkeys(types):
        picked = torch.isin(col, torch.tensor([c for c, t in enumerate(types) if t == kind]))
        if picked.any():
            per_type[kind] = float(level[picked].mean())
    return {"mean": float(level.mean()), "by_type": per_type}


def terrain_line(r: dict) -> str:
    """`` | terrain: crossed 61.2 % | climb 83.0 % [79.1, 86.3] (stairs_up 0.1 81.2 %, slope_up 20 84.8 %) |
    level 4.31``"""
    parts = []
    if r.get("grid", {}).get("crossed") is not None:
        parts.append(f"terrain: crossed {100 * r['grid']['crossed']:.1f} %")
    climb = r.get("climb")
    if climb and climb.get("crossed") is not None:
        each = ", ".join(f"{k} {v['param']:g} {100 * v['crossed']:.1f} %" for k, v in climb.items()
                         if isinstance(v, dict) and v.get("crossed") is not None)
        parts.append(f"climb {100 * climb['crossed']:.1f} % [{100 * climb['ci_low']:.1f}, "
                     f"{100 * climb['ci_high']:.1f}] ({each})")
    if r.get("level_reached"):
        parts.append(f"level {r['level_reached']['mean']:.2f}")
    return "".join(f" | {p}" for p in parts)
