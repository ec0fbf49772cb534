"""The two-A1 rod task: targets, its reward, success, the joint fall rule and
the target as the policy sees it."""

import math

import pytest
import torch

from lap_warp.math_utils import rpy_to_quat
from lap_warp.registry import get_task
from robots import a1
from tasks.a1x2_rod import SUCCESS_RADIUS, TARGET_ANGLE, TARGET_DISTANCE

WORLDS = 6


@pytest.fixture(scope="module")
def task():
    entry = get_task("a1x2_rod_latent_style")
    cfg = entry.make_cfg()
    cfg.env.num_envs = WORLDS
    return entry.task_class(cfg, "cpu")


def place_rod(task, xy=None, rpy=(0.0, 0.0, 0.0)):
    """Put the rod (and the robots under it) at ``xy`` with orientation ``rpy``, all hinges level."""
    q = task.sim.qpos.clone()
    adr = task.rod_view.qpos_adr
    if xy is not None:
        q[:, adr : adr + 2] = torch.as_tensor(xy, dtype=torch.float32)
    q[:, adr + 2] = a1.STANDING_HEIGHT + 0.1
    q[:, adr + 3 : adr + 7] = rpy_to_quat(torch.tensor([rpy], dtype=torch.float32)).expand(WORLDS, 4)
    for robot in task.robots.values():
        q[:, robot.base.qpos_ids] = 0.0
    task.sim.qpos.copy_(q)
    task.sim.refresh_bodies()


def test_one_policy_for_24_motors_and_the_papers_network(task):
    assert task.sim.mjm.nu == 24 and task.num_actions == 2 * (6 + 12)
    assert task.cfg.runner.hidden_dims == (362, 362) and task.joined_root.name == "rod"
    assert task.rewards.weights == {"task": 0.67, "style": 0.33}


def test_targets_are_a_metre_away_within_45_degrees(task):
    task.reset_all()
    offset = task.target_xy - task.rod_view.pos_w[:, :2]
    assert torch.allclose(torch.linalg.norm(offset, dim=-1), torch.full((WORLDS,), TARGET_DISTANCE), atol=1e-5)
    angle = torch.atan2(offset[:, 1], offset[:, 0])
    assert (angle.abs() <= TARGET_ANGLE).all() and angle.std() > 0.05
    before = task.target_xy.clone()
    mask = torch.zeros(WORLDS, dtype=torch.bool)
    mask[2] = True
    task.reset_worlds(mask)
    assert torch.equal(task.target_xy[~mask], before[~mask]) and not torch.equal(task.target_xy[2], before[2])


def test_reward_success_and_reached_on_constructed_states(task):
    task.reset_all()
    target = task.target_xy.clone()
    place_rod(task, target - torch.tensor([[0.5, 0.0]]))
    torch.testing.assert_close(task.task(), torch.full((WORLDS,), math.exp(-0.5)))
    # World 0 at the target, world 1 just inside the radius, world 2 just outside; worlds 0-2 time out
    # now, world 3 is at the target but falls, worlds 4 and 5 go on.
    xy = target.clone()
    xy[1, 0] -= 0.9 * SUCCESS_RADIUS
    xy[2, 0] -= 1.1 * SUCCESS_RADIUS
    xy[4:, 0] -= 0.5
    place_rod(task, xy)
    task.time_out = torch.tensor([True, True, True, False, False, False])
    done = torch.tensor([True, True, True, True, False, False])
    out = task.episode_outcomes(done)
    assert out["success"].tolist() == [True, True, False, False, False, False]
    assert out["reached"].tolist() == [True, True, False, True, False, False]
    # What the evaluation reads after the step: the ended episodes that came near (4 and 5 go on).
    assert task.last_reached.tolist() == [True, True, False, True, False, False]
    place_rod(task, target + 1.0)  # far from the target: an episode that came near stays reached
    assert task.episode_outcomes(done)["reached"].tolist() == [True, True, False, True, False, False]


def test_the_trunks_heights_apart_end_the_episode(task):
    task.reset_all()
    for roll, falls in ((math.asin(0.09), False), (math.asin(0.11), True)):
        place_rod(task, rpy=(roll, 0.0, 0.0))  # one end up, the other down: the trunks follow, level hinges
        a, b = (task.robots[n].base.pos_w[:, 2] for n in ("a", "b"))
        assert ((a - b).abs() - math.sin(roll)).abs().max() < 1e-4
        assert task.check_terminations().tolist() == [falls] * WORLDS
        # The fall is told apart by its term: the heights apart, no A1 limit.
        causes = dict(zip(task.terminations.names, task.terminations.last_values.T.tolist()))
        assert causes["heights_apart"] == [falls] * WORLDS
        assert not any(any(v) for name, v in causes.items() if name != "heights_apart")


def test_the_policy_sees_the_target_in_the_rods_heading_frame(task):
    from tasks.a1x2_rod import target_in_rod_frame

    task.reset_all()
    place_rod(task, (0.0, 0.0), rpy=(0.0, 0.0, math.pi / 2))  # the rod's heading turned to +y
    task.target_xy = torch.tensor([[1.0, 0.0]]).expand(WORLDS, 2).clone()
    torch.testing.assert_close(target_in_rod_frame(task, None), torch.tensor([[0.0, -1.0]]).expand(WORLDS, 2),
                               atol=1e-5, rtol=0)
    obs = task.compute_observations()["policy"]
    assert torch.isfinite(obs).all() and obs.shape == (WORLDS, 2 * 35 + 11 + 2 + 2)


def test_it_steps_resets_and_logs_its_outcomes(task):
    task.reset_all()
    gen = torch.Generator().manual_seed(0)
    for _ in range(40):
        task.step(torch.rand(WORLDS, task.num_actions, generator=gen) * 4 - 2)
    log = task.pop_episode_log()
    assert log["Episode/count"] > 0 and 0.0 <= float(log["Episode/success"]) <= 1.0 and "Episode/reached" in log


def test_the_rollout_records_the_target_and_the_video_marks_it(task):
    """rollout.npz holds each state's target; the video's scene gets a disc there, seen by the rod's camera."""
    import mujoco
    import numpy as np

    from lap_warp.output.render import MARKER_RADIUS, add_marker
    from lap_warp.output.rollout import run_rollout

    task.reset_all()
    record = run_rollout(task, lambda obs: torch.zeros(task.num_envs, task.num_actions), 3).arrays({})
    assert record["target_xy"].shape == (3, WORLDS, 2)
    assert record["success"].shape == record["reached"].shape == (3, WORLDS)  # what play.py scores the rod by
    assert record["fall_terms"].shape == (3, WORLDS, len(record["fall_term_names"])) and \
        "heights_apart" in record["fall_term_names"].tolist()
    np.testing.assert_allclose(record["target_xy"][-1], task.target_xy.numpy())
    assert record["foot_force"].shape == (3, WORLDS, 8) and record["foot_names"][4].startswith("b/")

    mjm = task.sim.mjm
    data = mujoco.MjData(mjm)
    data.qpos[:] = record["qpos"][0, 0]
    mujoco.mj_forward(mjm, data)
    scene = mujoco.MjvScene(mjm, maxgeom=1000)
    camera = mujoco.MjvCamera()
    camera.type, camera.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, mjm.camera("track").id
    mujoco.mjv_updateScene(mjm, data, mujoco.MjvOption(), None, camera, mujoco.mjtCatBit.mjCAT_ALL, scene)
    before = scene.ngeom
    add_marker(scene, record["target_xy"][0, 0])
    disc = scene.geoms[before]
    assert scene.ngeom == before + 1 and disc.type == mujoco.mjtGeom.mjGEOM_CYLINDER
    np.testing.assert_allclose(disc.pos[:2], record["target_xy"][0, 0], atol=1e-6)
    assert disc.size[0] == pytest.approx(MARKER_RADIUS)
    # The rod's camera looks toward the robots' heading: the target (ahead, within 45 degrees) is in front of it.
    cam_pos, cam_forward = data.cam_xpos[camera.fixedcamid], -data.cam_xmat[camera.fixedcamid].reshape(3, 3)[:, 2]
    to_target = np.append(record["target_xy"][0, 0], 0.0) - cam_pos
    assert to_target @ cam_forward / np.linalg.norm(to_target) > 0.7


def test_a_tilted_start_keeps_the_lower_rod_end_at_its_height(task):
    """Both robots hang from the rod's ends: the lower end starts where an untilted rod's ends are."""
    from lap_warp.math_utils import quat_rotate
    from robots.a1x2_rod import HINGE_ABOVE_TRUNK, ROD_HALF_LENGTH

    torch.manual_seed(0)
    adr = task.rod_view.qpos_adr
    for _ in range(8):
        qpos, _, _ = task.events.terms["start_state"].sample()
        ends = [qpos[:, adr : adr + 3] + quat_rotate(qpos[:, adr + 3 : adr + 7],
                                                      torch.tensor([[0.0, side * ROD_HALF_LENGTH, 0.0]]).expand(WORLDS, 3))
                for side in (-1.0, 1.0)]
        lower = torch.minimum(ends[0][:, 2], ends[1][:, 2])
        nominal = a1.STANDING_HEIGHT + HINGE_ABOVE_TRUNK
        noise = task.cfg.events["start_state"].params["height_noise"]
        assert (lower >= nominal - noise - 1e-5).all() and (lower <= nominal + noise + 1e-5).all()
