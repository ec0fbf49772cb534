"""The height scan: the ground's height round the base, sampled by rays.

A grid of ``size`` (x, y) metres at ``resolution`` round the base, turned
with the base's yaw (not its roll or pitch), is cast straight down with MuJoCo
Warp's batched ``rays`` in every world at once: one kernel launch on the task's
device, no host sync. The rays see only the terrain's geom group, so the robot
never hides the ground from itself. A term's value is the base's height over the
ground at each point (m, positive where the ground is below the base), legged_gym's
measured heights without their 0.5 m offset; noise and clip come from the term's
``ObsTermCfg``.
"""

from __future__ import annotations

import mujoco_warp as mjw
import numpy as np
import torch
import warp as wp
from mujoco_warp._src.types import vec6  # the type of rays' geomgroup (not exported by mujoco_warp 4.0)

from lap_warp.errors import LapWarpError
from lap_warp.mdp.observations import term
from lap_warp.sim.terrain import TERRAIN_GROUP

# A point whose ray finds no terrain (off the height field) reads this height (m).
MISS_HEIGHT = 10.0


def scan_points(size=(1.6, 1.0), resolution: float = 0.1) -> np.ndarray:
    """The scan's points [P, 2] in the base's yaw frame (m): x slowest, y fastest,
    both from -size / 2 to size / 2."""
    if not (len(size) == 2 and min(size) >= 0 and resolution > 0):
        raise LapWarpError(f"height_scan: size must be [x, y] >= 0 and resolution > 0, got {list(size)}, {resolution}")
    axes = [np.linspace(-s / 2, s / 2, int(round(s / resolution)) + 1) for s in size]
    xx, yy = np.meshgrid(*axes, indexing="ij")
    return np.stack((xx.ravel(), yy.ravel()), -1)


def scan_layout(size=(1.6, 1.0), resolution: float = 0.1, start_height: float = 1.0) -> dict:
    """What a deployment stack needs to rebuild the scan (the export's metadata)."""
    points = scan_points(size, resolution)
    shape = [int(round(s / resolution)) + 1 for s in size]
    return {"frame": "base position, yaw only (x forward, y left)", "shape": shape, "order": "x slowest, y fastest",
            "size": [float(s) for s in size], "resolution": float(resolution),
            "points_b": points.round(6).tolist(), "value": "base height over the ground at each point (m)",
            "miss": MISS_HEIGHT, "start_height": float(start_height), "geom_group": TERRAIN_GROUP}


@term
class height_scan:  # noqa: N801  (a term: named like the functions)
    """The base's height over the ground at each point of a yaw-aligned grid round it [N, P]
    (``size`` m, ``resolution`` m; rays cast from ``start_height`` m above the base)."""

    def __init__(self, cfg=None, task=None):
        self.sim = None  # the ray buffers are made at the first call, for its Sim and parameters

    def _setup(self, sim, size, resolution: float, start_height: float) -> None:
        self.sim, self.start_height = sim, float(start_height)
        points = scan_points(size, resolution)
        n, p = sim.num_worlds, len(points)
        self.points_b = torch.tensor(points, dtype=torch.float32, device=sim.torch_device)  # [P, 2]
        with wp.ScopedDevice(sim.wp_device):
            self._pnt = wp.zeros((n, p), dtype=wp.vec3)
            self._vec = wp.array(np.tile([0.0, 0.0, -1.0], (n, p, 1)).astype(np.float32), dtype=wp.vec3)
            self._exclude = wp.full(p, -1, dtype=int)
            self._dist = wp.zeros((n, p), dtype=float)
            self._geom = wp.zeros((n, p), dtype=int)
            self._normal = wp.zeros((n, p), dtype=wp.vec3)
        self.pnt = wp.to_torch(self._pnt)  # [N, P, 3], written in place before each cast
        self.dist = wp.to_torch(self._dist)  # [N, P]
        group = [0] * 6
        group[TERRAIN_GROUP] = 1
        self._group = vec6(*group)

    def cast(self, pos_w: torch.Tensor, quat_w: torch.Tensor) -> torch.Tensor:
        """Ray distances [N, P] (-1: no terrain below) from points ``start_height`` above the
        scan's grid round ``pos_w`` [N, 3], turned by the yaw of ``quat_w`` [N, 4]."""
        w, x, y, z = quat_w.unbind(-1)
        yaw = torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        c, s = torch.cos(yaw)[:, None], torch.sin(yaw)[:, None]
        px, py = self.points_b[:, 0], self.points_b[:, 1]
        self.pnt[..., 0] = pos_w[:, 0:1] + c * px - s * py
        self.pnt[..., 1] = pos_w[:, 1:2] + s * px + c * py
        self.pnt[..., 2] = pos_w[:, 2:3] + self.start_height
        with wp.ScopedDevice(self.sim.wp_device):
            mjw.rays(self.sim.model, self.sim.data, self._pnt, self._vec, self._group, True, self._exclude,
                     self._dist, self._geom, self._normal)
        return self.dist

    def __call__(self, task, robot, size=(1.6, 1.0), resolution: float = 0.1, start_height: float = 1.0):
        if self.sim is not task.sim:
            self._setup(task.sim, size, resolution, start_height)
        dist = self.cast(robot.base.pos_w, robot.base.quat_w)
        return torch.where(dist >= 0.0, dist - self.start_height, MISS_HEIGHT)
