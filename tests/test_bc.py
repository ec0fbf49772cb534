"""Behavioural cloning: pairs built from the demo's states as the task builds
observations, a run folder play.py can load, a whole-episode evaluation."""

import json

import pytest
import torch

from lap_warp.errors import LapWarpError
from lap_warp.learn import bc
from lap_warp.learn.rl import find_checkpoint, load_runner
from lap_warp.registry import get_task
from lap_warp.tools import bc as bc_command


def test_pairs_are_the_demos_states_as_the_task_observes_them():
    entry = get_task("a1_flat_style")
    cfg = entry.make_cfg()
    cfg.env.num_envs = 50  # the A1 demo's length
    task = entry.task_class(cfg, "cpu")
    obs, target = bc.demo_pairs(task)
    demo = task.demo
    where = task.obs_policy.slices()
    policy = obs["policy"]
    torch.testing.assert_close(policy[:, where["joint_pos"]], demo.qpos[:, 7:] - task.robot.standing_joint_pos)
    torch.testing.assert_close(policy[:, where["base_height"]], demo.qpos[:, 2:3])
    angle = 2 * torch.pi * torch.arange(50) / 50
    torch.testing.assert_close(policy[:, where["phase"]], torch.stack((torch.sin(angle), torch.cos(angle)), -1))
    torch.testing.assert_close(target, demo.actions)
    cfg.env.num_envs = 7
    with pytest.raises(LapWarpError, match="one world per step"):
        bc.demo_pairs(entry.task_class(cfg, "cpu"))


def test_a_cloned_policy_is_a_run_that_plays_and_is_evaluated(tmp_path):
    run = bc_command.main(["--task", "a1_flat_style", "--device", "cpu", "--epochs", "300", "--log_root", str(tmp_path),
                   "--set", "eval.num_envs=3", "env.episode_length=30", "runner.hidden_dims=[64, 64]"])
    assert (run / "config.yaml").is_file() and (run / "model_300.pt").is_file()
    (result,) = [json.loads(line) for line in (run / "eval.jsonl").read_text().splitlines()]
    assert result["episodes"] == 3 and result["episode_length"] <= 30
    entry = get_task("a1_flat_style")
    cfg = entry.make_cfg()
    cfg.env.num_envs, cfg.runner.hidden_dims = 50, (64, 64)
    checkpoint = find_checkpoint(str(run), tmp_path, "a1_flat_style")
    task, runner = load_runner(entry.task_class, cfg, "cpu", checkpoint, "a1_flat_style")
    obs, target = bc.demo_pairs(task)
    with torch.no_grad():
        got = runner.get_inference_policy("cpu")(obs)
    assert torch.nn.functional.mse_loss(got, target) < 1e-3  # it reproduces the demo's commands


def test_it_refuses_tasks_that_do_not_act_in_torques(tmp_path):
    with pytest.raises(LapWarpError, match="regresses torque commands"):
        bc_command.main(["--task", "a1_flat_latent", "--device", "cpu", "--log_root", str(tmp_path)])
    assert not any(tmp_path.iterdir())
