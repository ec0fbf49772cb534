"""The rough terrain: the generator, the A1 resting on each type in MuJoCo Warp and
classic MuJoCo, the terrain curriculum's rule, and the height scan against mj_ray.

One tiny grid (2 rows, every type, 2 m cells) and one Sim of 4 worlds serve every
physics test (MuJoCo Warp compiles the height-field kernels once per session)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest
import torch
import warp as wp

from lap_warp.errors import LapWarpError
from lap_warp.mdp.actions import pd_servos
from lap_warp.mdp.height_scan import MISS_HEIGHT, height_scan, scan_layout, scan_points
from lap_warp.mdp.terrain_curriculum import next_levels, terrain_levels, terrain_origin
from lap_warp.sim import Sim, SimCfg, contact_bound
from lap_warp.sim.robot import BodyView
from lap_warp.sim.scene import load_spec
from lap_warp.sim.terrain import TERRAIN_BIT, TERRAIN_TYPES, TerrainCfg, generate, terrain_spec

FEET = ("FR_foot", "FL_foot", "RR_foot", "RL_foot")
WORLDS = 4
# The deepest a contact may be: the A1's feet are soft (solimp width 3.1 cm), and on
# its own plane floor they sink 1.0 cm under its weight.
PENETRATION_TOL = 0.025


def tiny_cfg(**changes) -> TerrainCfg:
    base = dict(rows=2, cols=len(TERRAIN_TYPES), cell_size=2.0, border=0.5, platform=0.8, step_width=0.2,
                slope_deg=(5.0, 20.0), step_height=(0.04, 0.10), gap_width=(0.1, 0.3), seed=3)
    return TerrainCfg(**(base | changes))


# ---------------------------------------------------------------- generator
def test_generator_is_deterministic_for_a_seed():
    a, b, c = generate(tiny_cfg()), generate(tiny_cfg()), generate(tiny_cfg(seed=4))
    assert np.array_equal(a.heights, b.heights) and np.array_equal(a.origins, b.origins)
    rough = a.types.index("rough")
    assert not np.array_equal(a.cell_heights(1, rough), c.cell_heights(1, rough))
    assert np.array_equal(a.cell_heights(1, a.types.index("slope_up")), c.cell_heights(1, c.types.index("slope_up")))


def test_heights_match_the_config():
    cfg = tiny_cfg()
    t = generate(cfg)
    n, s = int(round(cfg.cell_size / cfg.horizontal_scale)), cfg.horizontal_scale
    mid = n // 2
    assert t.heights.shape == (2 * 5 + cfg.rows * n + 1, 2 * 5 + cfg.cols * n + 1)
    for row, angle in ((0, 5.0), (1, 20.0)):
        for kind, sign in (("slope_up", 1.0), ("slope_down", -1.0)):
            line = t.cell_heights(row, t.types.index(kind))[:, mid]  # along x through the middle
            grade = np.diff(line[: mid - int(round(0.5 * cfg.platform / s))]) / s  # rim to platform
            assert np.allclose(grade, -sign * math.tan(math.radians(angle)), atol=1e-5)
    for kind, sign in (("stairs_up", 1.0), ("stairs_down", -1.0)):
        line = t.cell_heights(1, t.types.index(kind))[:, mid]
        rises = np.diff(line)
        rises = rises[np.abs(rises) > 1e-6]
        assert np.allclose(np.abs(rises), 0.10, atol=1e-6) and np.all(np.sign(rises[: len(rises) // 2]) == -sign)
        # floor((half - platform / 2) / step_width) steps from the rim to the platform
        assert len(rises) == 2 * int((0.5 * cfg.cell_size - 0.5 * cfg.platform) / cfg.step_width + 1e-6)
    gaps = t.cell_heights(1, t.types.index("gaps"))[:, mid]
    assert np.isclose(np.count_nonzero(gaps[:mid] < 0) * s, 0.3, atol=s / 2) and gaps.min() == -cfg.gap_depth
    rough = t.cell_heights(0, t.types.index("rough"))
    assert 0 < np.abs(rough).max() <= cfg.rough_height[0] + 1e-6
    assert np.all(t.cell_heights(1, t.types.index("flat")) == 0)
    # Every cell's origin is its middle, on its platform; the border is flat.
    for row in range(cfg.rows):
        for col in range(cfg.cols):
            x, y, z = t.origins[row, col]
            assert np.isclose(x, (row + 0.5) * cfg.cell_size) and np.isclose(y, (col + 0.5) * cfg.cell_size)
            if t.types[col] != "rough":
                assert np.isclose(z, t.height_at(x, y), atol=1e-6)
    assert np.all(t.heights[:5] == 0) and np.all(t.heights[:, -5:] == 0)


def test_height_at_reads_the_surface_mujoco_builds():
    """Terrain.height_at against classic MuJoCo's mj_ray on the compiled height field, at
    random points of a rough cell (where the field's two triangles a square differ most)."""
    from lap_warp.sim.terrain import add_terrain

    t = generate(tiny_cfg(rough_height=(0.1, 0.2), rough_grid=0.1))
    spec = mujoco.MjSpec()
    add_terrain(spec, t)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    rng, col = np.random.default_rng(0), t.types.index("rough")
    for x, y in zip(rng.uniform(0.1, 3.9, 50), rng.uniform(2 * col + 0.1, 2 * col + 1.9, 50)):
        dist = mujoco.mj_ray(m, d, np.array([x, y, 5.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1,
                             np.zeros(1, np.int32))
        assert abs((5.0 - dist) - t.height_at(x, y)) < 1e-5


def test_bad_configs_are_refused_in_one_line():
    for changes, words in ((dict(types=("flat", "lava")), "types"), (dict(slope_deg=(10.0, 5.0)), "slope_deg"),
                           (dict(platform=3.0), "platform"), (dict(rows=0), "rows")):
        with pytest.raises(LapWarpError, match=words):
            generate(tiny_cfg(**changes))


# ------------------------------------------------------------------ physics
@pytest.fixture(scope="module")
def terrain_world():
    """The A1 on the tiny grid, its joints held by PD servos at the standing pose."""
    terrain = generate(tiny_cfg())
    spec = terrain_spec(load_spec("robots/a1/a1.xml"), terrain, geoms=FEET, bodies=["trunk"])
    mjm = spec.compile()
    pd_servos(mjm, list(range(mjm.nu)), 60.0, 1.5)
    sim = Sim(mjm, WORLDS, "cpu", SimCfg(iterations=10, ls_iterations=20))
    return SimpleNamespace(terrain=terrain, mjm=mjm, sim=sim, base=BodyView(sim, "trunk"))


def start_states(world, cells, yaw=0.0):
    """qpos [len(cells), nq]: standing 3 cm above each cell's origin, turned by ``yaw``."""
    sim = world.sim
    qpos = sim.default_qpos.expand(len(cells), -1).clone()
    for k, (row, col) in enumerate(cells):
        qpos[k, :3] = torch.tensor(world.terrain.origins[row, col]) + torch.tensor([0.0, 0.0, 0.27 + 0.03])
    qpos[:, 3:7] = torch.tensor([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    return qpos


def test_only_the_feet_and_trunk_touch_the_terrain_and_capacities_follow(terrain_world):
    m = terrain_world.mjm
    touching = [g for g in range(m.ngeom) if m.geom_conaffinity[g] & TERRAIN_BIT]
    bodies = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) for g in touching}
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in touching}
    assert set(FEET) <= names and bodies == {"trunk", "FR_calf", "FL_calf", "RR_calf", "RL_calf"}
    assert not any(m.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)
    # MuJoCo Warp keeps at most 4 contacts of a height-field pair: the bound counts 4 a geom.
    ncon, _ = contact_bound(m)
    assert ncon == 4 * len(touching)
    assert terrain_world.sim.nconmax >= ncon


def test_capacity_checks_count_height_field_contacts(terrain_world):
    """Too few contacts or rows for the A1 standing on the terrain: the pool's overflow is
    refused in one line, a world's rows are flagged for its reset."""
    world = terrain_world
    for sim_cfg, words in ((SimCfg(nconmax=2), r"contact.*\(sim.nconmax\)"), (SimCfg(njmax=8), "constraint rows")):
        sim = Sim(world.mjm, 2, "cpu", sim_cfg)
        qpos = start_states(SimpleNamespace(sim=sim, terrain=world.terrain), [(1, 0), (1, 2)])
        sim.reset(torch.ones(2, dtype=torch.bool), qpos, torch.zeros(2, sim.mjm.nv))
        sim.ctrl.copy_(qpos[:, 7:])
        for _ in range(10):
            sim.step()
        with pytest.raises(LapWarpError, match=words):
            sim.check_capacity()
        assert sim.world_overflow().all() == (words == "constraint rows")


@pytest.mark.parametrize("batch", [0, 1])
def test_the_a1_rests_on_every_type_in_warp_and_classic_mujoco(terrain_world, batch):
    """Dropped 3 cm above each type's origin (row 1, the harder), the standing A1 comes
    to rest on the surface in both engines, at the same height, no contact deeper than
    the tolerance."""
    world, sim = terrain_world, terrain_world.sim
    cols = list(range(batch * WORLDS, (batch + 1) * WORLDS))
    qpos = start_states(world, [(1, c) for c in cols])
    sim.reset(torch.ones(WORLDS, dtype=torch.bool), qpos, torch.zeros(WORLDS, sim.mjm.nv))
    sim.ctrl.copy_(qpos[:, 7:])
    for _ in range(100):  # 1 s
        sim.step()
    sim.check_capacity()
    warp_height = (sim.qpos[:, 2] - torch.tensor(world.terrain.origins[1, cols, 2])).numpy()
    nacon = int(sim.nacon[0])
    dist = wp.to_torch(sim.data.contact.dist)[:nacon].numpy()
    assert nacon > 0 and dist.min() > -PENETRATION_TOL
    assert np.all(np.abs(sim.qvel[:, :3].numpy()) < 0.05), "the A1 still moves after 1 s"
    for k, col in enumerate(cols):
        d = mujoco.MjData(world.mjm)
        d.qpos[:] = qpos[k].numpy()
        d.ctrl[:] = qpos[k, 7:].numpy()
        for _ in range(500):
            mujoco.mj_step(world.mjm, d)
        kind = world.terrain.types[col]
        assert d.ncon > 0 and min(c.dist for c in d.contact[: d.ncon]) > -PENETRATION_TOL, kind
        classic = d.qpos[2] - world.terrain.origins[1, col, 2]
        assert abs(classic - warp_height[k]) < 0.01, (kind, classic, warp_height[k])
        # Standing, not collapsed: the trunk near its height on the flat floor (0.245 m).
        assert (0.15 if kind == "rough" else 0.22) < warp_height[k] < 0.27, (kind, warp_height[k])


# --------------------------------------------------------------- curriculum
def test_the_curriculum_rule_on_constructed_distances():
    level = torch.tensor([0, 3, 3, 3, 4, 0, 2])
    walked = torch.tensor([5.0, 5.0, 3.0, 0.5, 5.0, 0.0, 1.5])
    commanded = torch.tensor([8.0, 8.0, 8.0, 8.0, 8.0, 8.0, 2.0])
    new = next_levels(level, walked, commanded, half_cell=4.0, rows=5, generator=torch.Generator().manual_seed(0))
    # far enough: up; less than half of 8 m: down (not below 0); between: stays; past the top: 0..4
    assert new[:4].tolist() == [1, 4, 2, 2] and new[5].item() == 0 and new[6].item() == 2
    drawn = [next_levels(torch.tensor([4]), torch.tensor([5.0]), torch.tensor([0.0]), 4.0, 5,
                         torch.Generator().manual_seed(s)).item() for s in range(40)]
    assert set(drawn) == set(range(5))


def fake_task(origins, pos_w, episode_steps, command=None, vel_w=None):
    n = len(pos_w)
    terms = {"velocity": SimpleNamespace(command=command)} if command is not None else {}
    velocity = SimpleNamespace(vel_w=vel_w) if vel_w is not None else None
    base = SimpleNamespace(pos_w=pos_w)
    return SimpleNamespace(terrain=SimpleNamespace(origins=origins, cfg=SimpleNamespace(cell_size=2.0)),
                           device=torch.device("cpu"), num_envs=n, generator=torch.Generator().manual_seed(0),
                           max_episode_length=100, control_dt=0.02, episode_steps=episode_steps,
                           robot=SimpleNamespace(base=base), commands=SimpleNamespace(terms=terms, velocity=velocity))


def test_the_terrain_levels_term_moves_worlds_between_cells():
    origins = np.zeros((3, 2, 3), dtype=np.float32)
    origins[..., 0] = np.arange(3)[:, None] * 2.0 + 1.0
    origins[..., 1] = np.arange(2)[None, :] * 2.0 + 1.0
    origins[..., 2] = np.arange(3)[:, None] * 0.1
    pos = torch.tensor([[1.0, 1.0, 0.3]] * 4)
    # Episodes of 2 s at 1 m/s (body-frame command): 2 m commanded, so under 1 m walked is down.
    task = fake_task(origins, pos, torch.tensor([10, 10, 10, 0]), command=torch.tensor([[1.0, 0.0, 0.3]] * 4))
    levels = terrain_levels(None, task, max_init_level=1)
    levels.level = torch.tensor([1, 1, 1, 1])
    levels.origin_w = levels.origins[levels.level, levels.col]
    start = levels.origin_w.clone()
    # world 0 walked 1.5 m (more than half a cell: up), 1 walked 0.5 m (down), 2 walked 1 m (stays),
    # 3 has taken no step (keeps its level); world 2 is not reset.
    task.robot.base.pos_w = start + torch.tensor([[1.5, 0, 0], [0, 0.5, 0], [0.6, 0.8, 0], [3.0, 0, 0]])
    levels(torch.tensor([True, True, False, True]))
    assert levels.level.tolist() == [2, 0, 1, 1]
    assert torch.equal(levels.origin_w, levels.origins[levels.level, levels.col])
    assert levels.col.tolist() == [0, 1, 0, 1]
    assert levels.log()["Curriculum/terrain_level"].item() == pytest.approx(1.0)
    # Without a 'command' term, the planar-velocity term's world-frame velocity is read: 0.2 m/s is
    # 0.4 m commanded, so 0.5 m walked no longer moves world 1 down.
    task = fake_task(origins, pos, torch.tensor([10] * 4), vel_w=torch.tensor([[0.0, 0.2]] * 4))
    levels = terrain_levels(None, task)
    levels.level = torch.ones(4, dtype=torch.long)
    levels.origin_w = levels.origins[levels.level, levels.col]
    task.robot.base.pos_w = levels.origin_w + torch.tensor([0.0, 0.5, 0.0])
    levels(torch.ones(4, dtype=torch.bool))
    assert levels.level.tolist() == [1, 1, 1, 1]
    with pytest.raises(LapWarpError, match="max_init_level"):
        terrain_levels(None, task, max_init_level=3)
    task.terrain = None
    with pytest.raises(LapWarpError, match="no terrain"):
        terrain_levels(None, task)


def test_the_terrain_levels_state_goes_into_a_checkpoint_and_back():
    origins = np.zeros((3, 2, 3), dtype=np.float32)
    task = fake_task(origins, torch.zeros(4, 3), torch.zeros(4, dtype=torch.long), command=torch.ones(4, 3))
    saved = terrain_levels(None, task)
    saved.level = torch.tensor([2, 1, 0, 1])
    state = saved.state_dict()
    assert state["level"].tolist() == [2, 1, 0, 1] and (state["rows"], state["cols"]) == (3, 2)
    same = terrain_levels(None, task)
    start_origins = same.origin_w.clone()
    same.load_state_dict(state)
    assert same.level.tolist() == [2, 1, 0, 1]
    assert torch.equal(same.origin_w, start_origins)  # the worlds stay on their cells until their resets
    # Another number of worlds: each draws the level of a saved world of its column (0: levels 2 and 0;
    # 1: level 1).
    more = terrain_levels(None, fake_task(origins, torch.zeros(8, 3), torch.zeros(8, dtype=torch.long),
                                          command=torch.ones(8, 3)))
    more.load_state_dict(state)
    assert set(more.level[0::2].tolist()) <= {0, 2} and more.level[1::2].tolist() == [1, 1, 1, 1]
    # A terrain of another shape keeps its start levels: the saved ones name other cells.
    other = terrain_levels(None, task)
    other.load_state_dict(state | {"rows": 5})
    assert other.level.tolist() == [0, 0, 0, 0]


def test_terrain_origin_puts_each_world_on_its_cell(terrain_world):
    world, sim = terrain_world, terrain_world.sim
    cells = [(1, 4), (1, 5), (0, 2), (1, 3)]
    origins = torch.tensor(np.stack([world.terrain.origins[r, c] for r, c in cells]))
    levels = SimpleNamespace(origin_w=origins)
    qpos = start_states(world, [(0, 0)] * WORLDS)
    sim.reset(torch.ones(WORLDS, dtype=torch.bool), qpos, torch.zeros(WORLDS, sim.mjm.nv))
    task = SimpleNamespace(terrain=world.terrain, device=torch.device("cpu"), num_envs=WORLDS, sim=sim,
                           start_bases=[world.base], curriculum=SimpleNamespace(terms=[]),
                           _uniform=lambda shape, half: (torch.rand(shape) * 2 - 1) * half)
    event = terrain_origin(None, task, spread=0.1)
    event.levels = levels  # as the terrain_levels term of the task's curricula
    before = sim.qpos.clone()
    mask = torch.tensor([True, True, True, False])
    event(mask)
    assert torch.all((sim.qpos[:3, :2] - origins[:3, :2]).abs() <= 0.1)
    assert torch.allclose(sim.qpos[:3, 2], before[:3, 2] + origins[:3, 2])  # the start height on the origin's
    assert torch.equal(sim.qpos[3], before[3])
    # Without a curriculum, level 0 of the world's column.
    fixed = terrain_origin(None, task)
    assert torch.equal(fixed.origin_w(), torch.tensor(world.terrain.origins[0, np.arange(WORLDS) % 8]))


# --------------------------------------------------------------- height scan
def test_the_height_scan_matches_classic_mj_ray(terrain_world):
    """Scans of the standing A1 on stairs, slopes and gaps, turned by a yaw, against
    classic MuJoCo's mj_ray from the same points on the same states."""
    world, sim = terrain_world, terrain_world.sim
    cells = [(1, 4), (1, 2), (1, 7), (1, 1)]
    qpos = start_states(world, cells, yaw=0.7)
    qpos[:, 0] += torch.tensor([0.3, -0.2, 0.5, 0.0])  # off the middle: the scan sees steps and a rim
    sim.reset(torch.ones(WORLDS, dtype=torch.bool), qpos, torch.zeros(WORLDS, sim.mjm.nv))
    scan = height_scan()
    robot = SimpleNamespace(base=world.base)
    value = scan(SimpleNamespace(sim=sim), robot, size=(1.6, 1.0), resolution=0.1).numpy()  # [N, P]
    points = scan_points((1.6, 1.0), 0.1)
    assert value.shape == (WORLDS, 17 * 11) and len(scan_layout()["points_b"]) == 17 * 11
    d = mujoco.MjData(world.mjm)
    group = np.zeros(6, dtype=np.uint8)
    group[3] = 1
    geomid = np.zeros(1, dtype=np.int32)
    c, s = math.cos(0.7), math.sin(0.7)
    for k in range(WORLDS):
        d.qpos[:] = qpos[k].numpy()
        mujoco.mj_kinematics(world.mjm, d)
        base = d.qpos[:3]
        expected = []
        for px, py in points:
            start = np.array([base[0] + c * px - s * py, base[1] + s * px + c * py, base[2] + 1.0])
            dist = mujoco.mj_ray(world.mjm, d, start, np.array([0.0, 0.0, -1.0]), group, 1, -1, geomid)
            expected.append(dist - 1.0 if dist >= 0 else MISS_HEIGHT)
        np.testing.assert_allclose(value[k], expected, atol=1e-4)
    assert np.ptp(value[0]) > 0.05 and value[2].max() > 0.5  # steps in view; the gap's depth


def test_the_export_metadata_holds_the_scan_layout():
    from lap_warp.output.metadata import observation_terms

    robot = object()
    cfg = SimpleNamespace(func="height_scan", params={"size": [0.4, 0.2], "resolution": 0.1}, scale=1.0, clip=1.0,
                          noise=0.02, robot="")
    task = SimpleNamespace(cfg=SimpleNamespace(observations=SimpleNamespace(clip=100.0)), robots={"a1": robot},
                           obs_policy=SimpleNamespace(terms=[("scan", None, robot, cfg)],
                                                      slices=lambda: {"scan": slice(3, 18)}))
    (entry,) = observation_terms(task)
    layout = entry["layout"]
    assert layout["shape"] == [5, 3] and len(layout["points_b"]) == entry["slice"][1] - entry["slice"][0]
    assert layout["points_b"][0] == [-0.2, -0.1] and layout["points_b"][1] == [-0.2, 0.0]


# ---------------------------------------------------------- in a task's loop
def test_the_pieces_run_in_a_task_loop():
    """An A1 task on the tiny grid (the rough tasks come with the velocity commands; this one
    puts the robot's model on the terrain in place of its floor): the curriculum, the placement
    at resets, the height scan in the critic's observation and the logged level."""
    from lap_warp.task import LeggedTask
    from lap_warp.task_cfg import CurriculumTermCfg, EventTermCfg, ObsTermCfg
    from tasks.a1_flat import a1_flat_cfg

    class A1OnTerrain(LeggedTask):
        def _build_model(self):
            self.terrain = generate(tiny_cfg())
            return terrain_spec(load_spec("robots/a1/a1.xml"), self.terrain, geoms=FEET, bodies=["trunk"]).compile()

    cfg = a1_flat_cfg()
    cfg.env.num_envs, cfg.env.episode_length = WORLDS, 3
    cfg.curriculum = {"terrain": CurriculumTermCfg("terrain_levels", {"max_init_level": 1})}
    cfg.events["origin"] = EventTermCfg("terrain_origin", params={"spread": 0.2})
    cfg.observations.privileged["scan"] = ObsTermCfg("height_scan", params={"size": [0.4, 0.2]}, clip=1.0)
    task = A1OnTerrain(cfg, "cpu")
    levels = task.curriculum.terms[0]
    cells = levels.origins[levels.level, levels.col]
    assert torch.all((task.base_pos_w[:, :2] - cells[:, :2]).abs() <= 0.2)
    assert torch.allclose(task.base_pos_w[:, 2], cells[:, 2] + cfg.robot.standing_height, atol=0.011)
    action = torch.zeros(WORLDS, task.num_actions)
    for _ in range(3):  # the episodes time out at the third step: every world is placed anew
        obs, *_ = task.step(action)
    cells = levels.origins[levels.level, levels.col]
    assert torch.all((task.base_pos_w[:, :2] - cells[:, :2]).abs() <= 0.2)
    scan = obs["critic"][:, -15:]
    flat = [k for k in range(WORLDS) if task.terrain.types[k] != "rough"]  # the platforms, the rough cell's aside
    assert torch.allclose(scan[flat], (task.base_pos_w[flat, 2:3] - cells[flat, 2:3]).expand(-1, 15), atol=1e-4)
    assert task.pop_episode_log()["Curriculum/terrain_level"].item() == pytest.approx(levels.level.float().mean())
