"""The rough tasks: built and stepped on a tiny grid, the worlds on their cells, the terrain
curriculum at a real task's resets, the scan in the perceptive actor only, the terrain
evaluation's figures, and the export's scene.xml with its height field.

Every task here runs on one tiny grid (2 rows, every type, 2 m cells) in 2 to 4 worlds;
the a1_rough tasks share one model layout, so MuJoCo Warp compiles its kernels once."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest
import torch

from lap_warp.config import merge
from lap_warp.learn import terrain_eval
from lap_warp.learn.evaluation import Evaluator, cell_set, eval_line, read_evals
from lap_warp.mdp.height_scan import MISS_HEIGHT, scan_points
from lap_warp.mdp.terrain_curriculum import terrain_levels, terrain_origin
from lap_warp.sim.terrain import TERRAIN_TYPES, generate
from tests.conftest import make_task, tensorboard_events

WORLDS = 4
# The test grid: 2 levels of every type in 2 m cells; level 1's stairs are 10 cm and its slopes 20 degrees.
TINY = dict(rows=2, cols=len(TERRAIN_TYPES), cell_size=2.0, border=0.5, platform=0.8, step_width=0.2,
            slope_deg=[5.0, 20.0], step_height=[0.04, 0.10], gap_width=[0.1, 0.3], seed=3)
SCAN_POINTS = len(scan_points((1.6, 1.0), 0.1))


def rough_task(name: str, num_envs: int = WORLDS, **overrides):
    return make_task(name, num_envs, terrain=TINY, curriculum={"terrain": {"params": {"max_init_level": 1}}},
                     **overrides)


@pytest.fixture(scope="module")
def blind():
    return rough_task("a1_rough")


@pytest.fixture(scope="module")
def perceptive():
    return rough_task("a1_rough_perceptive", 2)


def levels_of(task) -> terrain_levels:
    return next(c for c in task.curriculum.terms if isinstance(c, terrain_levels))


def test_the_real_grid_puts_10_cm_stairs_and_20_degree_slopes_on_levels():
    from tasks.a1_rough import rough_terrain

    terrain = generate(rough_terrain())
    assert terrain_eval.climb_levels(terrain) == {"stairs_up": 3, "slope_up": 8}
    stairs, slope = terrain.types.index("stairs_up"), terrain.types.index("slope_up")
    assert terrain.params[3, stairs] == pytest.approx(0.10) and terrain.params[8, slope] == pytest.approx(20.0)


@pytest.mark.parametrize("name", ["a1_rough", "a1_rough_latent", "a1_rough_perceptive"])
def test_each_rough_task_builds_and_steps(name, blind, perceptive):
    task = {"a1_rough": blind, "a1_rough_perceptive": perceptive}.get(name) or rough_task(name, 2)
    assert task.terrain is not None and task.terrain.types == TERRAIN_TYPES
    assert not (task.sim.mjm.geom_type == mujoco.mjtGeom.mjGEOM_PLANE).any()  # the robot file's floor is gone
    assert (task.sim.mjm.geom_type == mujoco.mjtGeom.mjGEOM_HFIELD).sum() == 1
    task.reset_all()
    for _ in range(5):
        obs, reward, done, _ = task.step(torch.zeros(task.num_envs, task.num_actions))
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(obs["critic"]).all() and torch.isfinite(reward).all()
    assert not task.capacity_overflow.any()
    stats = task.sim.stats()
    assert stats["nconmax"] >= 4 * 8  # four contacts a height-field pair, eight pairs (feet and trunk)


def test_the_perceptive_actor_has_the_scan_and_the_blind_one_does_not(blind, perceptive):
    assert perceptive.obs_policy.uses("height_scan") and not blind.obs_policy.uses("height_scan")
    assert blind.obs_privileged.uses("height_scan") and not perceptive.obs_privileged.uses("height_scan")
    policy_b, critic_b = (blind.get_observations()[k].shape[1] for k in ("policy", "critic"))
    policy_p, critic_p = (perceptive.get_observations()[k].shape[1] for k in ("policy", "critic"))
    assert policy_p == policy_b + SCAN_POINTS and critic_p == critic_b  # the critic sees it either way
    # The perceptive policy's scan reads the base's height over the ground round it, with +- 0.1 m of noise.
    perceptive.reset_all()
    at = perceptive.obs_policy.slices()["height_scan"]
    scan = perceptive.get_observations()["policy"][:, at]
    base = perceptive.robot.base.pos_w
    for k in range(perceptive.num_envs):
        middle = scan[k, SCAN_POINTS // 2]  # the point under the base (x and y at 0)
        over = float(base[k, 2]) - perceptive.terrain.height_at(float(base[k, 0]), float(base[k, 1]))
        assert abs(float(middle) - over) <= 0.1 + 1e-4
    assert (scan.abs() <= 1.0).all() and not (scan == MISS_HEIGHT).any()  # clipped at 1 m


def test_the_worlds_start_on_their_cells(blind):
    blind.reset_all()
    levels = levels_of(blind)
    origin = torch.as_tensor(blind.terrain.origins)[levels.level, levels.col]
    base = blind.robot.base.pos_w
    assert torch.equal(levels.col, torch.arange(WORLDS) % len(TERRAIN_TYPES))
    assert ((base[:, :2] - origin[:, :2]).abs() <= 0.5 + 1e-5).all()  # the spread, round the cell's middle
    # On the platform, standing on it: the start height over the origin's.
    height = base[:, 2] - origin[:, 2]
    assert ((height > 0.2) & (height < 0.4)).all(), height


def test_the_curriculum_moves_levels_at_a_real_tasks_resets(blind):
    """World 0 walked past half a cell: up; world 1 stood still under a moving command: down;
    world 2 walked a little under a standing command: kept; world 3 did not step: kept."""
    task, levels = blind, levels_of(blind)
    task.reset_all()
    task.step(torch.zeros(WORLDS, task.num_actions))
    levels.level = torch.tensor([0, 1, 1, 1])
    levels.origin_w = torch.as_tensor(task.terrain.origins)[levels.level, levels.col]
    term = task.commands.terms["velocity"]
    term.hold(torch.tensor([[0.5, 0, 0], [0.5, 0, 0], [0, 0, 0], [0.5, 0, 0]]))
    qpos = task.sim.qpos.clone()
    qpos[:, :2] = levels.origin_w[:, :2]
    qpos[0, 0] += 1.2  # half the 2 m cell is 1 m
    qpos[2, 1] += 0.3
    task.sim.qpos.copy_(qpos)
    task.sim.kinematics()
    task.episode_steps[3] = 0
    try:
        task.reset_worlds(torch.ones(WORLDS, dtype=torch.bool))
    finally:
        term.release()
    assert levels.level.tolist() == [1, 0, 1, 1]
    # The worlds restart on their new levels' cells, and the log says the mean level.
    origin = torch.as_tensor(task.terrain.origins)[levels.level, levels.col]
    assert ((task.robot.base.pos_w[:, :2] - origin[:, :2]).abs() <= 0.5 + 1e-5).all()
    assert task.pop_episode_log()["Curriculum/terrain_level"].item() == pytest.approx(0.75)


def test_a_world_that_leaves_its_cell_crosses_it(blind):
    """The crossing rule on a constructed state: the base past half a cell in the max norm."""
    task = blind
    rows, cols = torch.tensor([1, 1, 0, 0]), torch.tensor([4, 2, 0, 1])
    run = terrain_eval.CellRun(task, rows, cols, 1.0)
    run.start()
    try:
        task.reset_all(keep_place=False)
        assert torch.allclose(terrain_origin_of(task).origin_w(), torch.as_tensor(task.terrain.origins)[rows, cols])
        qpos = task.sim.qpos.clone()
        qpos[:, :2] = run.origin_w[:, :2]
        qpos[0, 0] += 1.05  # out along x
        qpos[1, :2] += torch.tensor([0.9, -1.05])  # out along y
        qpos[2, :2] += 0.95  # 1.34 m away, but inside the cell in the max norm
        qpos[3, 0] += 1.5  # out, but at the step that ended its episode: that state is the next one's start
        task.sim.qpos.copy_(qpos)
        task.sim.kinematics()
        live, done = torch.ones(WORLDS, dtype=torch.bool), torch.tensor([False, False, False, True])
        run.track(0, live, done)
    finally:
        run.release()
    assert run.crossed.tolist() == [True, True, False, False]
    count, crossed = run.shares()
    assert count.sum() == WORLDS and crossed[1, 4] == 1 and crossed[1, 2] == 1 and crossed.sum() == 2
    assert terrain_origin_of(task).held is None and task.commands.terms["velocity"].held is None


def terrain_origin_of(task) -> terrain_origin:
    return next(e for e in task.events.terms.values() if isinstance(e, terrain_origin))


def test_the_terrain_evaluation_figures(blind, tmp_path):
    from torch.utils.tensorboard import SummaryWriter

    cfg = merge(blind.cfg, {"env": {"episode_length": 30}, "eval": {"num_envs": 16, "at": [1.0], "velocity": "off"}})
    evaluator = Evaluator(type(blind), cfg, "cpu")
    nominal = evaluator.terrain_task
    assert nominal is not evaluator.task  # the randomisation off, the placement kept
    assert {type(e).__name__ for e in nominal.events.reset_events} == {"start_state", "terrain_origin"}
    evaluator.log_dir = tmp_path
    evaluator.plan(0, 2)
    act = lambda obs: torch.zeros(obs["policy"].shape[0], blind.num_actions)  # noqa: E731
    writer = SummaryWriter(str(tmp_path))
    levels_of(blind).level = torch.tensor([0, 1, 1, 0])  # the training worlds' levels
    result = evaluator.run(act, 1, env_steps=10, train_time_s=1.0, writer=writer, training_task=blind)
    writer.close()
    t = read_evals(tmp_path)[0]["terrain"]
    assert t == json.loads(json.dumps(result["terrain"]))
    grid = t["grid"]
    assert grid["episodes"] == 16 and set(grid["by_type"]) == set(TERRAIN_TYPES)
    for kind, figures in grid["by_type"].items():
        assert figures["episodes"] == 2 and sum(v["episodes"] for v in figures["levels"].values()) == 2
        for level, v in figures["levels"].items():
            col = TERRAIN_TYPES.index(kind)
            assert v["param"] == pytest.approx(float(blind.terrain.params[int(level), col]))
            assert v["crossed"] == 0.0  # 30 steps of no torque: no world leaves its 2 m cell
    climb = t["climb"]
    assert climb["stairs_up"]["level"] == 1 and climb["stairs_up"]["param"] == pytest.approx(0.10)
    assert climb["slope_up"]["level"] == 1 and climb["slope_up"]["param"] == pytest.approx(20.0)
    assert climb["stairs_up"]["episodes"] == climb["slope_up"]["episodes"] == 8 and climb["episodes"] == 16
    assert climb["crossed"] == 0.0 and climb["ci_low"] == 0.0 and 0.0 < climb["ci_high"] < 0.25
    reached = t["level_reached"]
    assert reached["mean"] == pytest.approx(0.5)
    assert reached["by_type"] == {"flat": 0.0, "rough": 1.0, "slope_up": 1.0, "slope_down": 0.0}
    line = eval_line(result)
    assert "| terrain: crossed 0.0 % | climb 0.0 % [0.0, " in line and "stairs_up 0.1 0.0 %" in line
    assert "| level 0.50" in line
    acc = tensorboard_events(tmp_path)
    tags = acc.Tags()["scalars"]
    for tag in ("Eval/terrain/grid/crossed", "Eval/terrain/grid/by_type/stairs_up/levels/1/crossed",
                "Eval/terrain/climb/crossed", "Eval/terrain/climb/slope_up/crossed", "Eval/terrain/level_reached/mean"):
        assert tag in tags, tag
    # After the sets, the evaluation worlds are back on their curriculum's cells.
    assert terrain_origin_of(nominal).held is None


def test_the_climb_set_puts_every_world_on_a_climb_cell(blind):
    rows, cols = terrain_eval.climb_cells(blind.terrain, WORLDS)
    assert rows.tolist() == [1, 1, 1, 1]
    assert sorted({blind.terrain.types[c] for c in cols.tolist()}) == ["slope_up", "stairs_up"]
    count, _ = cell_set(blind, lambda obs: torch.zeros(WORLDS, blind.num_actions), 0, (rows, cols), 1.0)
    assert count[1, TERRAIN_TYPES.index("stairs_up")] == 2 and count[1, TERRAIN_TYPES.index("slope_up")] == 2


def test_the_export_scene_holds_the_height_field_and_loads_in_classic_mujoco(perceptive, tmp_path):
    from lap_warp.output.metadata import observation_terms
    from lap_warp.output.scene_file import SCENE_FILE, export_scene

    scene = export_scene(perceptive, tmp_path)
    xml = (tmp_path / SCENE_FILE).read_text()
    assert "<hfield" in xml and "elevation=" in xml and scene["assets"] == []  # the samples inline
    m = mujoco.MjModel.from_xml_path(str(tmp_path / SCENE_FILE))
    sim_m = perceptive.sim.mjm
    assert m.nhfield == 1 and np.array_equal(m.hfield_data, sim_m.hfield_data)
    assert np.array_equal(m.hfield_size, sim_m.hfield_size) and np.array_equal(m.geom_conaffinity, sim_m.geom_conaffinity)
    # Classic MuJoCo stands the A1 on the exported terrain: on a flat cell's origin, it rests on the surface.
    d = mujoco.MjData(m)
    flat = perceptive.terrain.origins[0, TERRAIN_TYPES.index("flat")]
    d.qpos[:3] = flat + np.array([0.0, 0.0, 0.35])
    d.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
    mujoco.mj_step(m, d, 200)
    assert 0.03 < d.qpos[2] - flat[2] < 0.35 and math.isfinite(d.qpos[2])
    # The scan's layout goes with the perceptive policy's observation terms.
    scan = [t for t in observation_terms(perceptive) if t["function"] == "height_scan"]
    assert len(scan) == 1 and scan[0]["layout"]["shape"] == [17, 11] and scan[0]["noise"] == 0.1


_FILM = """
import sys
import imageio.v2 as imageio
import mujoco
import numpy as np
from pathlib import Path
from lap_warp.output.render import render_video
m = mujoco.MjModel.from_xml_path(sys.argv[1])
qpos = m.qpos0.copy()
qpos[:3] = [float(v) for v in sys.argv[2:5]]
render_video(m, qpos[None, None], Path(sys.argv[5]), 10, 96, 72)
frame = imageio.get_reader(sys.argv[5]).get_data(0).astype(int)
print(int(frame[-4:, :, 0].mean()))  # red, in the frame's bottom rows
"""


def test_play_films_the_terrain(perceptive, tmp_path):
    """play.py's renderer shows the height field (a geom group MuJoCo hides by default): below
    the robot the frame is the terrain's light grey, not the sky's dark blue."""
    import os
    import subprocess
    import sys

    from lap_warp.output.scene_file import SCENE_FILE, export_scene

    export_scene(perceptive, tmp_path)
    x, y, z = perceptive.terrain.origins[0, TERRAIN_TYPES.index("flat")] + np.array([0.0, 0.0, 0.3])
    env = os.environ | {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    r = subprocess.run([sys.executable, "-c", _FILM, str(tmp_path / SCENE_FILE), str(x), str(y), str(z),
                        str(tmp_path / "frame.mp4")], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    red = int(r.stdout.split()[-1])
    assert red > 100, red  # the terrain's grey: 129 here; the sky there, the terrain hidden, 66


def test_a_trunk_on_the_ground_ends_the_episode_in_warp_and_in_classic_mujoco(blind):
    """body_contact reads the contact pool, which classic MuJoCo playback fills with its own
    contacts: world 0 dropped on its trunk falls in both engines, world 1 standing in neither."""
    from lap_warp.output.classic import ClassicPhysics

    def dropped(task):
        task.reset_all()
        origin = torch.as_tensor(task.terrain.origins)[0, task.terrain.types.index("flat")]
        qpos = task.sim.qpos.clone()
        qpos[:2, :3] = origin + torch.tensor([0.0, 0.0, 0.3])
        qpos[0, 2] = origin[2] + 0.04  # the trunk's box reaches 0.057 m below its centre
        qpos[:2, 3:7] = torch.tensor([1.0, 0.0, 0.0, 0.0])
        task.sim.qpos.copy_(qpos)
        task.sim.qvel.zero_()
        task.sim.kinematics()
        task.step(torch.zeros(task.num_envs, task.num_actions))
        return task.terminations.last_values[:2, task.terminations.names.index("base_contact")].tolist()

    assert dropped(blind) == [True, False]
    classic = rough_task("a1_rough", 2)
    ClassicPhysics(classic)
    assert dropped(classic) == [True, False]


def test_a_bad_terrain_is_refused_in_one_line():
    from lap_warp.cli import check_task_values
    from lap_warp.errors import LapWarpError
    from lap_warp.registry import get_task

    cfg = get_task("a1_rough").make_cfg()
    with pytest.raises(LapWarpError, match=r"terrain.platform \(9.0 m\) must be smaller than cell_size"):
        check_task_values(merge(cfg, {"terrain": {"platform": 9.0}}))
    with pytest.raises(LapWarpError, match="terrain.types"):
        check_task_values(merge(cfg, {"terrain": {"types": ["flat", "lava"]}}))
    rod = merge(get_task("a1x2_rod").make_cfg(), {"terrain": {"rows": 2}, "env": {"num_envs": 2}})
    with pytest.raises(LapWarpError, match="terrain is for a one-robot task"):
        get_task("a1x2_rod").task_class(rod, "cpu")


def test_the_deploy_runner_scans_the_exported_terrain_as_the_trainer(perceptive, tmp_path):
    """The perceptive export in the runner (lap_warp/tools/deploy_mujoco): its first observations,
    height scan included (classic mj_ray on scene.xml, the metadata's layout), are the trainer's."""
    from conftest import actor_network

    from lap_warp.output.export import export_policy
    from lap_warp.output.metadata import deploy_metadata, encode
    from lap_warp.output.scene_file import export_scene
    from lap_warp.tools.deploy_mujoco.cli import parse_args
    from lap_warp.tools.deploy_mujoco.runner import Deployment

    noisy = {name: {"noise": 0.0} for name, term in perceptive.cfg.observations.policy.items() if term.noise}
    task = rough_task("a1_rough_perceptive", 2, observations={"policy": noisy})
    task.reset_all()
    for k, kind in enumerate(("stairs_up", "slope_down")):  # each world half off its platform, over a step or a slope
        origin = task.terrain.origins[1, TERRAIN_TYPES.index(kind)]
        task.sim.qpos[k, :3] = torch.tensor(origin + np.array([0.45, 0.1, 0.35]), dtype=torch.float32)
    task.sim.forward()
    obs = task.get_observations()
    scene = export_scene(task, tmp_path)
    meta = deploy_metadata(task, "a1_rough_perceptive", scene["sha256"])
    export_policy(actor_network(obs, task.num_actions), task, tmp_path, encode(meta))
    np.savez(tmp_path / "start.npz", qpos=task.sim.qpos.numpy()[None], qvel=task.sim.qvel.numpy()[None])
    runner = Deployment(parse_args([str(tmp_path), "--start", str(tmp_path / "start.npz"), "--command", "0", "0", "0"]))
    want = obs["policy"].numpy()
    command, scan = (slice(*next(t["slice"] for t in meta["observation_terms"] if t["function"] == f))
                     for f in ("velocity_command", "height_scan"))
    assert all(np.ptp(want[k, scan]) > 0.05 for k in range(2))  # the ground under each scan rises and falls
    for k in range(task.num_envs):
        mine = runner.observe(k, want[k, command], np.zeros((task.num_envs, task.num_actions), np.float32))
        assert mine.shape == want[k].shape
        np.testing.assert_allclose(mine, want[k], rtol=0, atol=1e-4)
