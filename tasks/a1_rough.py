"""The A1 following a velocity command on rough terrain, blind or perceptive.

``a1_velocity``'s MDP (its command, curriculum of command ranges, rewards, sensed
observations, randomisation events, learner; ``tasks.a1_velocity``) on a grid of
sub-terrains (``lap_warp.sim.terrain``, docs/terrain.md) in place of the floor, with:

Terrain: 10 levels by 8 types (flat, rough, slopes up and down, stairs up and down,
obstacles, gaps), cells of 8 m. The step heights run from 5 to 20 cm and the slopes
from 0 to 22.5 degrees, so that level 3's stairs are 10 cm and level 8's slopes 20
degrees exactly: the evaluation's climbing share (``lap_warp.learn.terrain_eval``)
reads those cells.

Curriculum: the terrain levels (``terrain_levels``, legged_gym's rule), the worlds
starting on levels 0 to 5 (legged_gym's ``max_init_terrain_level``); the event
``terrain_origin`` puts each world on its cell's platform at a reset, within
+- 0.5 m of its middle (the platform is 2 m wide).

Observations: the height scan (``height_scan``: 1.6 x 1.0 m at 0.1 m, 187 points,
legged_gym's grid) replaces the critic's base height, which over a terrain is no
height over the ground. Blind (``a1_rough``, ``a1_rough_latent``) the critic alone
has it, with no noise; perceptive (``a1_rough_perceptive``) the policy has it too,
with legged_gym's and mjlab's uniform noise of +- 0.1 m, clipped at +- 1 m.

Rewards: as ``a1_velocity``'s, but the flat orientation weighs 0, as in legged_gym's
rough tasks (its -5 is its flat-ground ANYmal's): on a slope a level base is not
the posture to ask for; and the trunk's height term is left out, for the same reason as
the base height of the critic and of the terminations.

Terminations: the trunk touching the ground (legged_gym's ``terminate_after_contacts_on``
the base), and roll or pitch past 0.8 rad. A base height means nothing where the
ground rises and falls (a slope cell's platform lies 1.2 m below the rim).

Only the feet and the trunk collide with the terrain (the generator's docs): the
thighs' and hips' undesired contacts stay in the reward but cannot happen here.

Variants (registered in ``tasks/__init__.py``):
  a1_rough[_latent]      blind, torque control; the 0.23 m/s trot's prior (w 0.1)
  a1_rough_perceptive    the height scan in the policy's observations too
"""

from __future__ import annotations

from lap_warp.sim.terrain import TerrainCfg
from lap_warp.task import LeggedTask
from lap_warp.task_cfg import CurriculumTermCfg, EventTermCfg, ObsTermCfg, TaskCfg, TermCfg
from tasks.a1_velocity import MAX_TILT, a1_velocity_cfg

MAX_INIT_LEVEL = 5  # legged_gym's max_init_terrain_level
ORIGIN_SPREAD = 0.5  # m, +- round the cell's middle
SCAN_SIZE, SCAN_RESOLUTION = [1.6, 1.0], 0.1  # m: 17 x 11 points
SCAN_NOISE, SCAN_CLIP = 0.1, 1.0  # m: the perceptive policy's uniform noise, and the clip of the scan


def rough_terrain() -> TerrainCfg:
    """The rough tasks' grid: the generator's defaults, with steps of 5 to 20 cm and slopes of
    0 to 22.5 degrees (10 cm at level 3, 20 degrees at level 8)."""
    return TerrainCfg(step_height=(0.05, 0.20), slope_deg=(0.0, 22.5))


def height_scan_term(noise: float = 0.0) -> ObsTermCfg:
    return ObsTermCfg("height_scan", params={"size": list(SCAN_SIZE), "resolution": SCAN_RESOLUTION},
                      noise=noise, clip=SCAN_CLIP)


class A1Rough(LeggedTask):
    """Unitree A1 following a body-frame velocity command on rough terrain (its MDP: ``a1_rough_cfg``)."""


def a1_rough_cfg(latent: bool = False, style: bool = False, perceptive: bool = False,
                 full_action_weight: float = 0.1) -> TaskCfg:
    """The A1's rough-terrain task: ``a1_velocity_cfg`` (``latent``, ``style``) on ``rough_terrain``;
    ``perceptive`` puts the height scan in the policy's observations too."""
    cfg = a1_velocity_cfg(latent=latent, style=style, full_action_weight=full_action_weight)
    cfg.terrain = rough_terrain()
    privileged = {k: v for k, v in cfg.observations.privileged.items() if k != "base_height"}
    if perceptive:
        cfg.observations.policy["height_scan"] = height_scan_term(SCAN_NOISE)
    else:
        privileged["height_scan"] = height_scan_term()
    cfg.observations.privileged = privileged
    cfg.rewards["flat_orientation"].weight = 0.0
    del cfg.rewards["base_height"]  # a height above the world's origin, not above the ground under the trunk
    cfg.terminations = {
        "base_contact": TermCfg("body_contact", params={"bodies": [cfg.robot.trunk_body]}),
        "base_tilted": TermCfg("base_tilted", params={"max_roll": MAX_TILT, "max_pitch": MAX_TILT}),
    }
    cfg.events["terrain_origin"] = EventTermCfg("terrain_origin", params={"spread": ORIGIN_SPREAD})
    cfg.curriculum["terrain"] = CurriculumTermCfg("terrain_levels", {"max_init_level": MAX_INIT_LEVEL})
    return cfg
