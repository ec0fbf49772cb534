"""Rough terrain: a grid of sub-terrains as one MuJoCo height field.

The grid has ``rows`` by ``cols`` cells of ``cell_size`` metres: rows by
difficulty (row 0 the easiest, the last the hardest), columns by type
(``types``, repeated where there are more columns than types), in legged_gym's
layout: rows along x, columns along y, the corner of cell (0, 0) at the world
origin, a flat border round the whole. A world starts in the middle of a cell,
on its flat platform (``Terrain.origins``). Every cell's rim is at height 0, so
a robot that walks out of its cell meets the next one without a wall (the
random types excepted).

Types, by what a robot meets as it walks out of its cell's middle:
  flat         level ground
  rough        uniform random heights on a ``rough_grid`` lattice, bilinear between
  slope_up     a pit with slopes of ``slope_deg`` rising to the rim
  slope_down   a pyramid with slopes of ``slope_deg`` falling to the rim
  stairs_up    steps of ``step_height`` and ``step_width`` rising to the rim
  stairs_down  steps falling to the rim
  obstacles    ``obstacle_count`` random boxes of +- ``obstacle_height``
  gaps         a ring of ``gap_width`` and ``gap_depth`` round the platform
A type's parameter at row ``i`` of ``rows`` is ``low + (high - low) * i / (rows - 1)``
of its range. Each cell draws from its own generator, seeded by (seed, row, col):
the same config always gives the same heights.

A height field's walls are as steep as its sampling allows: a step rises over one
``horizontal_scale`` (0.1 m: 45 degrees for a 10 cm step).

Only the geoms a task names collide with the terrain (``TERRAIN_BIT`` in their
``conaffinity``, the feet and the trunk): in MuJoCo Warp 4 a height-field pair
goes through the convex (GJK / EPA over the field's prisms) path, whose kernels
are the slowest to compile and to run, one per pair of geom types.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from lap_warp.config import Rule, at_least, check_values, non_empty, one_of, positive
from lap_warp.errors import LapWarpError

TERRAIN_TYPES = ("flat", "rough", "slope_up", "slope_down", "stairs_up", "stairs_down", "obstacles", "gaps")
# The collision bit the terrain's geom carries in contype; a robot geom with it in its
# conaffinity touches the terrain (the robots' own geoms: contype 0, conaffinity 1).
TERRAIN_BIT = 2
# The geom group of the terrain: the height scan's rays see only this group.
TERRAIN_GROUP = 3
# Each type's difficulty range: the config field that holds it.
TYPE_RANGE = {"rough": "rough_height", "slope_up": "slope_deg", "slope_down": "slope_deg",
              "stairs_up": "step_height", "stairs_down": "step_height", "obstacles": "obstacle_height",
              "gaps": "gap_width"}


@dataclass
class TerrainCfg:
    """The sub-terrain grid; lengths in m, angles in degrees. The (low, high) pairs are
    each type's difficulty range, from the first row to the last."""

    rows: int = 10  # difficulty levels
    cols: int = 8  # columns; column j has type types[j % len(types)]
    types: tuple[str, ...] = TERRAIN_TYPES
    cell_size: float = 8.0  # side of a square cell
    horizontal_scale: float = 0.1  # height-field sample spacing
    border: float = 2.0  # flat ground round the grid
    platform: float = 2.0  # side of the flat square in a cell's middle, where a world starts
    seed: int = 0
    rough_height: tuple[float, float] = (0.01, 0.06)  # +- random height
    rough_grid: float = 0.2  # lattice of the random heights (a multiple of horizontal_scale)
    slope_deg: tuple[float, float] = (0.0, 25.0)
    step_height: tuple[float, float] = (0.05, 0.18)
    step_width: float = 0.3
    obstacle_height: tuple[float, float] = (0.03, 0.15)
    obstacle_size: tuple[float, float] = (0.4, 1.2)  # side of an obstacle, drawn uniformly
    obstacle_count: int = 20
    gap_width: tuple[float, float] = (0.05, 0.4)
    gap_depth: float = 0.5
    friction: float = 1.0  # sliding friction of the terrain (the pair takes the larger of the two geoms')


def _pair(low: float) -> Rule:
    return Rule(lambda v: len(v) == 2 and low <= v[0] <= v[1] < float("inf"), f"[low, high] with {low} <= low <= high")


TERRAIN_RULES = {
    "rows": at_least(1),
    "cols": at_least(1),
    "types": non_empty(one_of(*TERRAIN_TYPES)),
    "cell_size": positive(),
    "horizontal_scale": positive(),
    "border": at_least(0.0),
    "platform": positive(),
    "rough_height": _pair(0.0),
    "rough_grid": positive(),
    "slope_deg": _pair(0.0),
    "step_height": _pair(0.0),
    "step_width": positive(),
    "obstacle_height": _pair(0.0),
    "obstacle_size": _pair(0.0),
    "obstacle_count": at_least(0),
    "gap_width": _pair(0.0),
    "gap_depth": positive(),
    "friction": positive(),
}


def check_terrain_cfg(cfg: TerrainCfg, prefix: str = "terrain.") -> None:
    check_values(cfg, TERRAIN_RULES, prefix)
    if cfg.slope_deg[1] >= 80.0:
        raise LapWarpError(f"{prefix}slope_deg must stay below 80 degrees, got {list(cfg.slope_deg)}")
    if cfg.platform >= cfg.cell_size:
        raise LapWarpError(f"{prefix}platform ({cfg.platform} m) must be smaller than cell_size ({cfg.cell_size} m)")
    if cfg.cell_size / cfg.horizontal_scale < 4:
        raise LapWarpError(f"{prefix}horizontal_scale ({cfg.horizontal_scale} m) must be at most a quarter of "
                           f"cell_size ({cfg.cell_size} m)")


@dataclass
class Terrain:
    """A generated grid. ``heights`` [nx, ny] (m) are the samples at
    ``x = x0 + i * scale``, ``y = y0 + j * scale``; ``origins`` [rows, cols, 3]
    the start point of each cell (its middle, on the platform); ``params``
    [rows, cols] each cell's difficulty parameter (its type's unit)."""

    cfg: TerrainCfg
    heights: np.ndarray
    origins: np.ndarray
    params: np.ndarray
    types: tuple[str, ...]  # per column
    x0: float
    y0: float
    scale: float

    @property
    def size(self) -> tuple[float, float]:
        """The extent of the sampled area along x and y (m)."""
        nx, ny = self.heights.shape
        return (nx - 1) * self.scale, (ny - 1) * self.scale

    def cell_heights(self, row: int, col: int) -> np.ndarray:
        """The samples of one cell [n, n] (its rim first, the next cell's rim left out)."""
        n = _cell_samples(self.cfg)
        b = _border_samples(self.cfg)
        return self.heights[b + row * n : b + (row + 1) * n, b + col * n : b + (col + 1) * n]

    def height_at(self, x: float, y: float) -> float:
        """The height at (x, y) as MuJoCo's height field has it: two triangles per
        sample square, split along the diagonal from (i, j) to (i + 1, j + 1)."""
        u, v = (x - self.x0) / self.scale, (y - self.y0) / self.scale
        i = int(np.clip(np.floor(u), 0, self.heights.shape[0] - 2))
        j = int(np.clip(np.floor(v), 0, self.heights.shape[1] - 2))
        fu, fv = u - i, v - j
        h = self.heights
        if fu >= fv:  # the triangle (i, j), (i + 1, j), (i + 1, j + 1)
            return float(h[i, j] + fu * (h[i + 1, j] - h[i, j]) + fv * (h[i + 1, j + 1] - h[i + 1, j]))
        return float(h[i, j] + fv * (h[i, j + 1] - h[i, j]) + fu * (h[i + 1, j + 1] - h[i, j + 1]))


def _cell_samples(cfg: TerrainCfg) -> int:
    return int(round(cfg.cell_size / cfg.horizontal_scale))


def _border_samples(cfg: TerrainCfg) -> int:
    return int(round(cfg.border / cfg.horizontal_scale))


def difficulty_param(cfg: TerrainCfg, kind: str, row: int) -> float:
    """The parameter of a cell of type ``kind`` in row ``row`` (0 for flat)."""
    if kind not in TYPE_RANGE:
        return 0.0
    low, high = getattr(cfg, TYPE_RANGE[kind])
    return float(low + (high - low) * (row / max(cfg.rows - 1, 1)))


def generate(cfg: TerrainCfg) -> Terrain:
    """The grid of ``cfg``: heights, origins and each cell's parameter (deterministic)."""
    check_terrain_cfg(cfg)
    n, b, s = _cell_samples(cfg), _border_samples(cfg), cfg.horizontal_scale
    # One more sample closes the last cells' rims.
    heights = np.zeros((2 * b + cfg.rows * n + 1, 2 * b + cfg.cols * n + 1), dtype=np.float64)
    origins = np.zeros((cfg.rows, cfg.cols, 3))
    params = np.zeros((cfg.rows, cfg.cols))
    types = tuple(cfg.types[j % len(cfg.types)] for j in range(cfg.cols))
    for row in range(cfg.rows):
        for col, kind in enumerate(types):
            rng = np.random.default_rng([cfg.seed, row, col])
            value = difficulty_param(cfg, kind, row)
            cell = _CELLS[kind](cfg, n, value, rng)
            heights[b + row * n : b + (row + 1) * n, b + col * n : b + (col + 1) * n] = cell
            params[row, col] = value
            # The start point: the middle of the cell, on the highest sample of its platform.
            mid, half = n // 2, max(1, int(round(0.25 * cfg.platform / s)))
            top = cell[mid - half : mid + half + 1, mid - half : mid + half + 1].max()
            origins[row, col] = ((row * n + mid) * s, (col * n + mid) * s, top)
    return Terrain(cfg, heights.astype(np.float32), origins.astype(np.float32), params.astype(np.float32), types,
                   x0=-b * s, y0=-b * s, scale=s)


# ------------------------------------------------------------------ the cells
# Each returns a cell's samples [n, n]; sample k sits k * scale from the cell's corner.

def _chebyshev(cfg: TerrainCfg, n: int) -> np.ndarray:
    """Each sample's distance from the cell's middle in the max norm (m)."""
    k = (np.arange(n) - n // 2) * cfg.horizontal_scale
    return np.maximum(np.abs(k)[:, None], np.abs(k)[None, :])


def _flat(cfg, n, value, rng) -> np.ndarray:
    return np.zeros((n, n))


def _rough(cfg, n, value, rng) -> np.ndarray:
    step = max(1, int(round(cfg.rough_grid / cfg.horizontal_scale)))
    coarse = np.arange(0, n + step, step)
    lattice = rng.uniform(-value, value, size=(len(coarse), len(coarse)))
    k = np.arange(n)
    rows = np.stack([np.interp(k, coarse, lattice[:, j]) for j in range(len(coarse))], axis=1)
    return np.stack([np.interp(k, coarse, rows[i]) for i in range(n)], axis=0)


def _slope(sign: float):
    def cell(cfg, n, value, rng) -> np.ndarray:
        half = 0.5 * cfg.cell_size
        grade = math.tan(math.radians(value))
        # From the rim (0) in towards the platform: up to a summit (sign -1: down to a pit).
        depth = np.minimum(half - _chebyshev(cfg, n), half - 0.5 * cfg.platform)
        return -sign * grade * depth
    return cell


def _stairs(sign: float):
    def cell(cfg, n, value, rng) -> np.ndarray:
        half = 0.5 * cfg.cell_size
        depth = np.minimum(half - _chebyshev(cfg, n), half - 0.5 * cfg.platform)
        # A step begins every step_width from the rim; the platform is the last one.
        steps = np.floor(depth / cfg.step_width + 1e-6)
        return -sign * value * steps
    return cell


def _obstacles(cfg, n, value, rng) -> np.ndarray:
    s = cfg.horizontal_scale
    cell = np.zeros((n, n))
    for _ in range(cfg.obstacle_count):
        w, d = (int(round(rng.uniform(*cfg.obstacle_size) / s)) for _ in range(2))
        i, j = int(rng.integers(0, max(1, n - w))), int(rng.integers(0, max(1, n - d)))
        cell[i : i + w, j : j + d] = rng.choice([-value, -0.5 * value, 0.5 * value, value])
    cell[_chebyshev(cfg, n) <= 0.5 * cfg.platform] = 0.0
    return cell


def _gaps(cfg, n, value, rng) -> np.ndarray:
    r = _chebyshev(cfg, n)
    inner = 0.5 * cfg.platform
    return np.where((r > inner) & (r <= inner + value + 1e-9), -cfg.gap_depth, 0.0)


_CELLS = {"flat": _flat, "rough": _rough, "slope_up": _slope(1.0), "slope_down": _slope(-1.0),
          "stairs_up": _stairs(1.0), "stairs_down": _stairs(-1.0), "obstacles": _obstacles, "gaps": _gaps}


# ---------------------------------------------------------------- the model
def add_terrain(spec: mujoco.MjSpec, terrain: Terrain, name: str = "terrain") -> mujoco.MjsGeom:
    """Add ``terrain`` to ``spec``'s world as one height-field geom (contype
    ``TERRAIN_BIT``, conaffinity 0, geom group ``TERRAIN_GROUP``)."""
    h = terrain.heights
    low, high = float(h.min()), float(h.max())
    span = max(high - low, 1e-3)  # a flat field still needs an elevation
    nx, ny = h.shape
    sx, sy = terrain.size
    # MuJoCo's rows run along y and its columns along x; data in [0, 1] of the elevation.
    data = ((h.T - low) / span).astype(np.float64).ravel()
    spec.add_hfield(name=name, size=[0.5 * sx, 0.5 * sy, span, 0.1], nrow=ny, ncol=nx, userdata=data.tolist())
    return spec.worldbody.add_geom(
        name=name, type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname=name,
        pos=[terrain.x0 + 0.5 * sx, terrain.y0 + 0.5 * sy, low],
        contype=TERRAIN_BIT, conaffinity=0, condim=3, group=TERRAIN_GROUP,
        friction=[terrain.cfg.friction, 0.005, 0.0001], rgba=[0.55, 0.6, 0.65, 1.0])


def collide_with_terrain(spec: mujoco.MjSpec, geoms=(), bodies=()) -> list[str]:
    """Let the named geoms, and every geom of the named bodies, touch the terrain
    (``TERRAIN_BIT`` in their conaffinity); every other geom stops touching it.
    Returns the names (or ``body/#k``) of the geoms that do."""
    wanted, found = set(geoms), set()
    chosen = []
    for body in spec.bodies:
        for k, geom in enumerate(body.geoms):
            hit = geom.name in wanted or body.name in bodies
            found |= {geom.name} & wanted
            if hit:
                geom.conaffinity |= TERRAIN_BIT
                chosen.append(geom.name or f"{body.name}/#{k}")
            else:
                geom.conaffinity &= ~TERRAIN_BIT
    missing = wanted - found
    if missing:
        raise LapWarpError(f"terrain: the model has no geoms named {sorted(missing)}")
    missing_bodies = set(bodies) - {b.name for b in spec.bodies}
    if missing_bodies:
        raise LapWarpError(f"terrain: the model has no bodies named {sorted(missing_bodies)}")
    return chosen


def drop_floor(spec: mujoco.MjSpec) -> None:
    """Delete the planes of ``spec``'s world (a robot file's own floor)."""
    for geom in list(spec.worldbody.geoms):
        if geom.type == mujoco.mjtGeom.mjGEOM_PLANE:
            spec.delete(geom)


def terrain_spec(robot: mujoco.MjSpec, terrain: Terrain, geoms=(), bodies=()) -> mujoco.MjSpec:
    """A robot's own model (``MjSpec``, changed in place) on ``terrain``: its floor
    dropped, the height field added, only ``geoms`` and the geoms of ``bodies``
    (the feet, the trunk) touching it."""
    drop_floor(robot)
    collide_with_terrain(robot, geoms, bodies)
    add_terrain(robot, terrain)
    return robot
