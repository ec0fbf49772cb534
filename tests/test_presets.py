"""The paper learner preset: chosen from the command line or the config, laid under the user's
values, refused by name in one line, and trained with for two CPU iterations."""

import subprocess
import sys
from pathlib import Path

import pytest
import torch
import yaml

from lap_warp.cli import resolve_task_cfg
from lap_warp.config import parse_overrides
from lap_warp.errors import LapWarpError
from lap_warp.learn.rl import NETWORK_FIELDS, apply_run_networks, check_runner_cfg, runner_dict
from lap_warp.learn.train_args import parse_args
from lap_warp.registry import get_task
from lap_warp.task_cfg import RunnerCfg, configured

ROOT = Path(__file__).resolve().parent.parent
# stable-baselines3's PPO defaults as the paper ran them (its table and /work/shared/reference).
PAPER = dict(num_learning_epochs=10, learning_rate=3e-4, schedule="fixed", clip_param=0.2, lam=0.95, gamma=0.99,
             entropy_coef=0.0, value_loss_coef=0.5, max_grad_norm=0.5, activation="tanh", obs_normalization=True,
             init_std=1.0, privileged_critic=False, clipped_value_loss=False, advantage_per_minibatch=True,
             log_std=True, orthogonal_init=True, adam_eps=1e-5, init_at_random_ep_len=False)


def resolved(*argv):
    return resolve_task_cfg(parse_args(["--device", "cpu", *argv]), notify=lambda _: None)[2]


@pytest.mark.parametrize("choose", [["--preset", "paper"], ["--set", "runner.preset=paper"]])
def test_the_paper_preset_lands_in_the_runner_config_and_rsl_rls(choose):
    cfg = resolved("--task", "a1_flat", *choose)
    for name, value in PAPER.items():
        assert getattr(cfg.runner, name) == pytest.approx(value), name
    # 4,096 transitions per update (the paper's 2 x 2048) in minibatches of 64: 64 of them per epoch.
    assert (cfg.env.num_envs, cfg.runner.num_steps_per_env, cfg.runner.num_mini_batches) == (16, 256, 64)
    assert cfg.env.num_envs * cfg.runner.num_steps_per_env / cfg.runner.num_mini_batches == 64
    assert cfg.runner.hidden_dims == (256, 256) and cfg.runner.preset == "paper"
    rsl = runner_dict(cfg.runner)
    assert rsl["num_steps_per_env"] == 256 and rsl["obs_groups"]["critic"] == ["policy"]
    assert rsl["actor"]["activation"] == rsl["critic"]["activation"] == "tanh"
    assert rsl["actor"]["distribution_cfg"]["std_type"] == "log" and rsl["orthogonal_init"]
    algorithm = rsl["algorithm"]
    assert (algorithm["num_mini_batches"], algorithm["num_learning_epochs"], algorithm["learning_rate"]) == (64, 10, 3e-4)
    assert algorithm["schedule"] == "fixed" and algorithm["adam_eps"] == 1e-5
    assert not algorithm["use_clipped_value_loss"] and algorithm["normalize_advantage_per_mini_batch"]
    assert (algorithm["entropy_coef"], algorithm["value_loss_coef"], algorithm["max_grad_norm"]) == (0.0, 0.5, 0.5)


def test_the_paper_rollout_and_networks_are_the_tasks():
    for task, rollout, hidden in (("a1_flat_latent", 4096, (256, 256)), ("h1_walk", 8192, (512, 512)),
                                  ("a1x2_rod_latent_style", 8192, (362, 362))):
        cfg = configured(get_task(task).make_cfg(), [{"runner": {"preset": "paper"}}])
        assert cfg.env.num_envs * cfg.runner.num_steps_per_env == rollout, task
        assert rollout // cfg.runner.num_mini_batches == 64 and cfg.runner.hidden_dims == hidden, task


def test_the_users_values_win_over_the_preset(tmp_path):
    config = tmp_path / "lr.yaml"
    config.write_text("runner:\n  learning_rate: 0.001\n")
    cfg = resolved("--task", "a1_flat", "--preset", "paper", "--config", str(config), "--num_envs", "32",
                   "--set", "runner.num_learning_epochs=5")
    assert (cfg.runner.learning_rate, cfg.runner.num_learning_epochs, cfg.env.num_envs) == (1e-3, 5, 32)
    assert cfg.runner.max_grad_norm == 0.5  # the rest is the preset's
    # The preset named in a YAML file works as on the command line; --set runner.preset= undoes it.
    config.write_text("runner:\n  preset: paper\n")
    assert resolved("--task", "a1_flat", "--config", str(config)).runner.entropy_coef == 0.0
    default = resolved("--task", "a1_flat", "--preset", "paper", "--set", "runner.preset=")
    assert default.runner == get_task("a1_flat").make_cfg().runner


def test_without_a_preset_the_runner_is_rsl_rls_as_before():
    cfg = resolved("--task", "a1_flat")
    assert cfg.runner == RunnerCfg()
    rsl = runner_dict(cfg.runner)
    assert rsl["obs_groups"]["critic"] == ["critic"] and not rsl["orthogonal_init"]
    assert rsl["actor"]["distribution_cfg"]["std_type"] == "scalar"
    assert rsl["algorithm"]["use_clipped_value_loss"] and not rsl["algorithm"]["normalize_advantage_per_mini_batch"]


def test_a_bad_preset_or_setting_is_one_line():
    for argv in (["--preset", "sb3"], ["--set", "runner.preset=sb3"]):
        with pytest.raises(LapWarpError) as e:
            resolved("--task", "a1_flat", *argv)
        assert "unknown runner.preset 'sb3'" in str(e.value) and "paper" in str(e.value)
        assert "\n" not in str(e.value)
    # rsl-rl's own update keeps Adam's epsilon: the preset's is refused there, not dropped.
    cfg = configured(get_task("a1_flat").make_cfg(), [parse_overrides(["runner.preset=paper",
                                                                        "runner.graph_update=false"])])
    with pytest.raises(LapWarpError, match="runner.adam_eps 1e-05 needs lap_warp's update"):
        check_runner_cfg(cfg.runner, cfg.env.num_envs)
    # Advantages normalised per minibatch need two samples in each: 1 world x 100 steps in 64 minibatches do not.
    cfg = configured(get_task("a1_flat").make_cfg(), [parse_overrides(["runner.preset=paper",
                                                                        "runner.num_steps_per_env=100"])])
    check_runner_cfg(cfg.runner, 2)
    with pytest.raises(LapWarpError, match="2 samples a minibatch"):
        check_runner_cfg(cfg.runner, 1)


def test_two_cpu_iterations_with_the_paper_preset_train_and_play_back(tmp_path):
    """train.py --preset paper on few worlds and a short rollout; the run's networks (a critic on the
    policy's observations, a log std) are rebuilt from its config.yaml, as play.py does."""
    small = ["runner.num_steps_per_env=16", "runner.num_mini_batches=4", "runner.hidden_dims=[32, 32]",
             "eval.num_envs=0"]
    run = subprocess.run([sys.executable, str(ROOT / "train.py"), "--task", "a1_flat", "--preset", "paper",
                          "--device", "cpu", "--num_envs", "4", "--max_iterations", "2", "--log_root", str(tmp_path),
                          "--set", *small], capture_output=True, text=True, cwd=ROOT, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    assert [line[:8] for line in run.stdout.splitlines() if line.startswith("it ")] == ["it 0/2 |", "it 1/2 |"]
    run_dir = next((tmp_path / "a1_flat").iterdir())
    saved = yaml.safe_load((run_dir / "config.yaml").read_text())["runner"]
    assert saved["preset"] == "paper" and saved["activation"] == "tanh" and not saved["privileged_critic"]
    state = torch.load(run_dir / "model_1.pt", weights_only=False)
    actor, critic = state["actor_state_dict"], state["critic_state_dict"]
    assert "distribution.log_std_param" in actor and "distribution.std_param" not in actor
    assert critic["mlp.0.weight"].shape[1] == actor["mlp.0.weight"].shape[1]  # the critic sees the actor's inputs

    cfg = get_task("a1_flat").make_cfg()  # play's config: the task's own, no preset given
    apply_run_networks(cfg, run_dir / "model_1.pt", [])
    assert {name: getattr(cfg.runner, name) for name in NETWORK_FIELDS} == {
        "hidden_dims": (32, 32), "activation": "tanh", "obs_normalization": True, "privileged_critic": False,
        "log_std": True}
