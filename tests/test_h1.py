"""The H1 humanoid: its model, a PD hold that keeps it standing, its tasks
stepping and resetting, its fall limits and the expert's gait clock."""

import dataclasses
import hashlib
import math

import mujoco
import numpy as np
import pytest
import torch

import robots.h1 as h1
from lap_warp.math_utils import rpy_to_quat
from lap_warp.mdp import rewards as mdp_rewards
from lap_warp.paths import resolve_path
from lap_warp.registry import get_task
from tasks.h1_walk import CONTACT_FORCE, GAIT_CYCLE, STANCE_SHARE
from tasks.h1_walk import DEMO as DEMO_PATH
from tasks.h1_walk import PRIOR as PRIOR_PATH

DEMO, PRIOR = resolve_path(DEMO_PATH), resolve_path(PRIOR_PATH)


def test_model_has_the_papers_motors_and_masses():
    m = mujoco.MjModel.from_xml_path(str(h1.MODEL_XML))
    actuated = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.actuator_trnid[a, 0])) for a in range(m.nu)]
    assert tuple(actuated) == h1.JOINT_NAMES and m.nu == 11
    np.testing.assert_array_equal(m.actuator_gear[:, 0], h1.MOTOR_GEAR)
    assert (m.actuator_ctrlrange == [-1.0, 1.0]).all()
    # A free base and the 11 motor joints: the arms are held, their mass kept (51.4 kg in all).
    assert m.njnt == 12 and m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert m.body("left_elbow_link").mass[0] == pytest.approx(0.669)
    assert m.body_subtreemass[m.body(h1.TRUNK_BODY).id] == pytest.approx(51.437, abs=1e-3)
    assert all(m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH for g in range(m.ngeom))
    assert m.camera("track").id >= 0


def make(name):
    entry = get_task(name)
    cfg = entry.make_cfg()
    cfg.env.num_envs = 3
    return entry.task_class, cfg


def test_a_pd_hold_keeps_it_standing_for_a_second():
    task_class, cfg = make("h1_expert")
    cfg.actions = dataclasses.replace(cfg.actions, kp=h1.HOLD_KP, kd=h1.HOLD_KD)
    cfg.events["start_state"].params.update(joint_pos_noise=0.0, joint_vel_noise=0.0, rpy_noise=0.0,
                                            lin_vel_noise=0.0, ang_vel_noise=0.0)
    task = task_class(cfg, "cpu")
    task.reset_all()
    hold = torch.zeros(task.num_envs, task.num_actions)  # the targets are the standing pose
    for _ in range(100):  # 1 s at 100 Hz
        _, _, done, _ = task.step(hold)
        assert not done.any()
    z = task.robot.base.pos_w[:, 2]
    assert ((z - h1.STANDING_HEIGHT).abs() < 0.02).all()
    assert (task.robot.base.quat_w[:, 0] > math.cos(0.05 / 2)).all()  # tilted less than 0.05 rad
    assert mdp_rewards.foot_contact(task.robot, CONTACT_FORCE).all()


@pytest.mark.parametrize("name", ["h1_walk", "h1_walk_style", "h1_walk_latent", "h1_walk_latent_style", "h1_expert"])
def test_tasks_step_and_reset(name):
    task_class, cfg = make(name)
    task = task_class(cfg, "cpu")
    obs = task.reset_all()
    per_robot = 1 + 4 + 11 + 17 + 2 + (2 if "style" in name or name == "h1_expert" else 0)
    assert obs["policy"].shape == (3, per_robot)
    assert task.num_actions == (6 + 11 if "latent" in name else 11)  # latent size 6 and the residual
    gen = torch.Generator().manual_seed(0)
    ended = torch.zeros(3, dtype=torch.bool)
    for _ in range(60):
        obs, reward, done, _ = task.step(torch.rand(3, task.num_actions, generator=gen) * 2 - 1)
        ended |= done
        assert torch.isfinite(obs["policy"]).all() and torch.isfinite(reward).all()
    assert ended.any()  # random actions topple it; the world started again
    assert (task.episode_steps < 60).any()


def test_fall_limits_on_constructed_states():
    task_class, cfg = make("h1_walk")
    task = task_class(cfg, "cpu")
    task.reset_all()
    base = task.robot.base.qpos_adr
    rad = math.radians
    cases = [  # (height, roll, pitch, yaw) -> falls
        ((h1.STANDING_HEIGHT, 0.0, 0.0, 0.0), False),
        ((h1.STANDING_HEIGHT - 0.29, 0.0, 0.0, 0.0), False),
        ((h1.STANDING_HEIGHT - 0.31, 0.0, 0.0, 0.0), True),
        ((h1.STANDING_HEIGHT + 0.11, 0.0, 0.0, 0.0), True),
        ((h1.STANDING_HEIGHT, 0.0, rad(38), 0.0), False),  # leaning forward
        ((h1.STANDING_HEIGHT, 0.0, rad(42), 0.0), True),
        ((h1.STANDING_HEIGHT, 0.0, rad(-17), 0.0), True),  # leaning back
        ((h1.STANDING_HEIGHT, rad(20), 0.0, 0.0), False),
        ((h1.STANDING_HEIGHT, rad(-17), 0.0, 0.0), True),
        ((h1.STANDING_HEIGHT, 0.0, 0.0, rad(25)), True),
    ]
    for (z, roll, pitch, yaw), falls in cases:
        q = task.sim.qpos.clone()
        q[:, base + 2] = z
        q[:, base + 3 : base + 7] = rpy_to_quat(torch.tensor([[roll, pitch, yaw]])).expand(3, 4)
        task.sim.qpos.copy_(q)
        assert task.check_terminations().tolist() == [falls] * 3, (z, roll, pitch, yaw)


def test_the_experts_gait_clock():
    task_class, cfg = make("h1_expert")
    assert cfg.commands["phase"].func == "phase_clock"  # its clock is a command term
    task = task_class(cfg, "cpu")
    assert task.cycle_length == GAIT_CYCLE
    start = task.phase.clone()  # drawn per world at the reset
    assert ((start >= 0) & (start < GAIT_CYCLE)).all() and start.unique().numel() > 1
    task.step(torch.zeros(3, task.num_actions))
    torch.testing.assert_close(task.phase, (start + 1) % GAIT_CYCLE)  # one step of the cycle a control step
    mask = torch.tensor([False, True, False])
    before = task.phase.clone()
    task.commands.reset(mask)
    torch.testing.assert_close(task.phase[~mask], before[~mask])
    schedule = []
    for p in range(GAIT_CYCLE):
        task.phase = torch.full((3,), p)
        schedule.append(mdp_rewards.stance_schedule(task, STANCE_SHARE, (0.0, 0.5))[0].tolist())
    schedule = np.array(schedule)
    assert schedule.mean(0) == pytest.approx([STANCE_SHARE, STANCE_SHARE], abs=1 / GAIT_CYCLE)
    np.testing.assert_array_equal(np.roll(schedule[:, 0], GAIT_CYCLE // 2), schedule[:, 1])  # half a cycle apart
    assert (schedule.any(1)).all()  # never both feet in the air


def test_the_demo_cycle_starts_at_phase_zero_after_settling():
    from robots.h1.expert import cut_cycle, phase_index

    cycle, steps = 8, 40
    phase = (np.arange(steps)[:, None] + np.array([3, 5])) % cycle  # two worlds on their own clocks
    angle = 2 * math.pi * phase / cycle
    record = {"obs": np.stack((np.zeros_like(angle), np.sin(angle), np.cos(angle)), -1),
              "done": np.zeros((steps, 2), dtype=bool)}
    np.testing.assert_array_equal(phase_index(record["obs"][..., 1:], cycle), phase)
    cut = cut_cycle(record, 1, 10, cycle, slice(1, 3))
    assert cut == slice(11, 19) and phase[11, 1] == 0
    record["done"][13, 1] = True  # an episode ended inside that cycle: the next one
    assert cut_cycle(record, 1, 10, cycle, slice(1, 3)) == slice(19, 27)
    with pytest.raises(Exception, match="no whole gait cycle"):
        cut_cycle(record, 1, 35, cycle, slice(1, 3))


def test_the_recorder_refuses_an_expert_that_does_not_walk(tmp_path):
    from lap_warp.cli import run_training
    from robots.h1 import expert

    run = run_training(["--task", "h1_expert", "--device", "cpu", "--num_envs", "2", "--max_iterations", "1",
                         "--set", "runner.num_steps_per_env=4", "runner.hidden_dims=[16, 16]", "eval.num_envs=0",
                         "--log_root", str(tmp_path)])
    out = tmp_path / "demo.npz"
    with pytest.raises(Exception, match="the expert does not walk|the expert walks at"):
        expert.main(["--checkpoint", str(run), "--out", str(out), "--device", "cpu", "--worlds", "2",
                     "--steps", "120", "--settle", "20"])
    assert not out.exists()


def test_the_recorder_tries_the_newest_checkpoints_in_turn(tmp_path, capsys):
    from lap_warp.cli import run_training
    from lap_warp.errors import LapWarpError
    from robots.h1 import expert
    from robots.policy_expert import candidate_checkpoints

    run = run_training(["--task", "h1_expert", "--device", "cpu", "--num_envs", "2", "--max_iterations", "3",
                         "--set", "runner.num_steps_per_env=4", "runner.hidden_dims=[16, 16]", "eval.num_envs=0",
                         "runner.save_interval=1", "--log_root", str(tmp_path)])
    saved = sorted(run.glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1]), reverse=True)
    assert len(saved) >= 3
    assert candidate_checkpoints(str(run), tmp_path, "h1_expert", 2) == saved[:2]
    assert candidate_checkpoints("latest", tmp_path, "h1_expert", 99) == saved
    assert candidate_checkpoints(str(saved[1]), tmp_path, "h1_expert", 1) == [saved[1]]
    with pytest.raises(LapWarpError, match="needs --checkpoint to be a run folder"):
        candidate_checkpoints(str(saved[1]), tmp_path, "h1_expert", 2)
    out = tmp_path / "demo.npz"
    with pytest.raises(LapWarpError, match=f"none of the 2 candidate checkpoints passes; the last, {saved[1].name}: "):
        expert.main(["--checkpoint", str(run), "--candidates", "2", "--out", str(out), "--device", "cpu",
                     "--worlds", "2", "--steps", "120", "--settle", "20"])
    printed = capsys.readouterr().out
    assert f"{saved[0].name}: the expert" in printed and "trying the next" in printed  # the newest was tried first
    assert not out.exists()


def test_the_recorder_tries_the_evaluated_checkpoints_with_fewest_falls_first(tmp_path):
    import json

    from lap_warp.cli import run_training
    from robots.policy_expert import candidate_checkpoints

    run = run_training(["--task", "h1_expert", "--device", "cpu", "--num_envs", "2", "--max_iterations", "4",
                         "--set", "runner.num_steps_per_env=4", "runner.hidden_dims=[16, 16]", "eval.num_envs=0",
                         "runner.save_interval=1", "--log_root", str(tmp_path)])
    by_it = {int(p.stem.split("_")[1]): p for p in run.glob("model_*.pt")}
    assert set(by_it) >= {0, 1, 2, 3}
    evals = [{"iteration": 1, "fall_share": 0.2, "task_return": 900.0},
             {"iteration": 2, "fall_share": 0.0, "task_return": 500.0},
             {"iteration": 0, "fall_share": 0.0, "task_return": 700.0}]
    (run / "eval.jsonl").write_text("".join(json.dumps(e) + "\n" for e in evals))
    newest = max(by_it)
    others = sorted((it for it in by_it if it not in (0, 1, 2)), reverse=True)
    expected = [by_it[0], by_it[2], by_it[1]] + [by_it[it] for it in others]  # no falls: higher return first
    assert candidate_checkpoints(str(run), tmp_path, "h1_expert", 99) == expected
    assert candidate_checkpoints(str(run), tmp_path, "h1_expert", 2) == expected[:2]
    assert candidate_checkpoints(str(run), tmp_path, "h1_expert", 1) == [by_it[newest]]  # one: the newest


def test_every_evaluation_has_the_checkpoint_it_evaluated(tmp_path):
    from lap_warp.cli import run_training
    from lap_warp.learn.evaluation import read_evals

    run = run_training(["--task", "h1_expert", "--device", "cpu", "--num_envs", "2", "--max_iterations", "5",
                         "--set", "runner.num_steps_per_env=4", "runner.hidden_dims=[16, 16]", "eval.num_envs=2",
                         "env.episode_length=8", "runner.save_interval=1000", "--eval_every", "2",
                         "--log_root", str(tmp_path)])
    evaluated = {e["iteration"] for e in read_evals(run)}
    saved = {int(p.stem.split("_")[1]) for p in run.glob("model_*.pt")}
    assert {1, 3} <= evaluated  # every 2nd iteration, besides the fractions of the run
    assert evaluated <= saved  # rsl-rl's own interval (1000) would have saved only 0 and the last


@pytest.mark.parametrize("flags, message", [
    (["--candidates", "0"], "--candidates must be >= 1, got 0"),
    (["--settle", "-5"], "--settle must be >= 0, got -5"),
    (["--worlds", "0"], "--worlds must be >= 1, got 0"),
    (["--speed_tolerance", "0"], "--speed_tolerance must be > 0 m/s"),
    (["--out", "{tmp}"], "a folder, not a file"),
])
def test_the_recorder_refuses_bad_arguments_before_any_rollout(tmp_path, flags, message):
    from lap_warp.errors import LapWarpError
    from robots.h1 import expert

    flags = [f.format(tmp=tmp_path / "x.npz") for f in flags]
    (tmp_path / "x.npz").mkdir()  # a folder where the demo file is to go
    argv = ["--checkpoint", "latest", "--log_root", str(tmp_path / "none"), "--device", "cpu"]
    with pytest.raises(LapWarpError, match=message):  # before the checkpoint is looked for
        expert.main(argv + (flags if "--out" in flags else flags + ["--out", str(tmp_path / "demo.npz")]))
    assert not (tmp_path / "demo.npz").exists()


def test_the_committed_demo_is_a_stable_walk_of_the_expert_that_fits_the_robot():
    from lap_warp.prior.demos import load_demo, model_checksum

    demo = load_demo(DEMO, joint_names=h1.JOINT_NAMES, nq=18, nv=17)
    assert demo.rate_hz == 100.0 and demo.num_steps == GAIT_CYCLE  # one whole cycle of the expert's clock
    meta = demo.metadata
    assert meta["model_sha256"] == model_checksum(h1.MODEL_XML)
    rollout = meta["rollout"]  # the recorder's check: 64 worlds, 1000 steps, no fall, at the target speed
    assert rollout["worlds"] >= 64 and rollout["falls"] == rollout["diverged"] == rollout["capacity_resets"] == 0
    assert abs(rollout["speed_mean_mps"] - h1.TARGET_SPEED) <= 0.1
    assert abs(meta["speed_mps"] - h1.TARGET_SPEED) <= 0.1
    assert np.abs(demo.actions).max() <= 1.0 and np.isfinite(demo.qpos).all()
    # One cycle of a walk: the pelvis stays near its standing height and the robot moves forward.
    assert (np.abs(demo.trunk_height - h1.STANDING_HEIGHT) < 0.15).all()
    assert demo.qpos[-1, 0] - demo.qpos[0, 0] > 0.8 * h1.TARGET_SPEED * GAIT_CYCLE / 100.0


def test_the_committed_prior_fits_the_demo_and_its_pca_report_holds():
    from lap_warp.prior.autoencoder import load_decoder, pca_report
    from lap_warp.prior.demos import load_demo

    demo = load_demo(DEMO, joint_names=h1.JOINT_NAMES)
    decoder, meta = load_decoder(PRIOR, action_dim=11, joint_names=h1.JOINT_NAMES)
    assert meta["latent_dim"] == 6 and meta["demo_sha256"] == hashlib.sha256(DEMO.read_bytes()).hexdigest()
    pca = pca_report(demo.actions)
    np.testing.assert_allclose(pca["cumulative"], meta["pca"]["cumulative"], atol=1e-9)
    assert pca["components_for_target"] == meta["pca"]["components_for_target"] <= 6  # C1 for the H1
    assert meta["final_mse"] < 1e-3


def test_the_style_reward_is_one_on_the_demos_states_at_their_phase():
    task_class, cfg = make("h1_walk_style")
    task = task_class(cfg, "cpu")
    task.reset_all()
    demo = task.demo
    phase = torch.tensor([0, GAIT_CYCLE // 3, GAIT_CYCLE - 1])
    qpos, qvel = demo.start_states(phase, task.base_pos_w[:, :2].clone())
    task.sim.reset(torch.ones(3, dtype=torch.bool), qpos, qvel)
    task.phase = phase
    torch.testing.assert_close(task.rewards.terms["style"](), torch.ones(3), atol=1e-4, rtol=0)
    task.phase = (phase + GAIT_CYCLE // 2) % GAIT_CYCLE  # half a cycle off: the other leg leads
    assert (task.rewards.terms["style"]() < 0.9).all()
