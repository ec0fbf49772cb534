"""lap_warp.ppo's update is rsl-rl's PPO update, computed without host reads."""

import copy

import pytest
import torch
from rsl_rl.algorithms import PPO

from lap_warp.config import to_dict
from lap_warp.ppo import SyncFreePPO
from lap_warp.rl import RslRlVecEnv, Runner, runner_dict
from tests.conftest import make_task


@pytest.fixture(scope="module")
def env():
    task = make_task("a1_flat_latent")
    return RslRlVecEnv(task, to_dict(task.cfg))


def make_runner(env, sync_free: bool, **algorithm):
    cfg = copy.deepcopy(env.task.cfg.runner)
    cfg.hidden_dims, cfg.num_steps_per_env, cfg.sync_free_update = (32, 32), 8, sync_free
    train_cfg = runner_dict(cfg)
    train_cfg["algorithm"] |= algorithm
    torch.manual_seed(0)  # the same initial networks for both
    return Runner(env, train_cfg, log_dir=None, device="cpu")


def collect(runner):
    obs = runner.env.get_observations()
    with torch.inference_mode():
        for _ in range(runner.cfg["num_steps_per_env"]):
            actions = runner.alg.act(obs)
            obs, rewards, dones, extras = runner.env.step(actions)
            runner.alg.process_env_step(obs, rewards, dones, extras)
        runner.alg.compute_returns(obs)


def params(alg):
    return torch.cat([p.detach().flatten() for p in (*alg.actor.parameters(), *alg.critic.parameters())])


@pytest.mark.parametrize("desired_kl", [0.01, 1e-7, 10.0])  # adaptive as it comes, always down, always up
def test_one_update_equals_rsl_rl(env, desired_kl):
    theirs, ours = make_runner(env, False, desired_kl=desired_kl), make_runner(env, True, desired_kl=desired_kl)
    assert type(theirs.alg) is PPO and isinstance(ours.alg, SyncFreePPO) and ours.alg.device_update
    start = params(theirs.alg)
    assert torch.equal(start, params(ours.alg))
    collect(theirs)
    ours.alg.storage = copy.deepcopy(theirs.alg.storage)  # the same rollout for both
    torch.manual_seed(1)  # the same minibatch order
    their_losses = theirs.alg.update()
    torch.manual_seed(1)
    our_losses = ours.alg.update()

    assert not torch.allclose(params(theirs.alg), start)  # the update did something
    torch.testing.assert_close(params(ours.alg), params(theirs.alg), rtol=1e-4, atol=1e-5)
    assert our_losses.keys() == their_losses.keys()
    for key, value in their_losses.items():
        assert our_losses[key] == pytest.approx(value, rel=1e-4, abs=1e-6), key
    assert ours.alg.learning_rate == pytest.approx(theirs.alg.learning_rate, rel=1e-5)
    assert isinstance(ours.alg.learning_rate, float)
    if desired_kl == 1e-7:
        assert theirs.alg.learning_rate == pytest.approx(1e-5)  # the schedule's floor
    if desired_kl == 10.0:
        assert theirs.alg.learning_rate == pytest.approx(1e-2)  # and its cap
    for group in ours.alg.optimizer.param_groups:
        assert group["lr"] is ours.alg.lr_tensor


def test_checkpoint_keeps_the_device_learning_rate(env, tmp_path):
    trained = make_runner(env, True, desired_kl=1e-7)
    collect(trained)
    trained.alg.update()
    trained.save(str(tmp_path / "model_0.pt"))
    for source in (trained, make_runner(env, False)):  # ours, and a checkpoint of rsl-rl's own PPO
        source.save(str(tmp_path / "model_0.pt"))
        resumed = make_runner(env, True)
        resumed.load_checkpoint(tmp_path / "model_0.pt")
        assert resumed.alg.learning_rate == pytest.approx(source.alg.learning_rate, rel=1e-6)
        assert all(g["lr"] is resumed.alg.lr_tensor for g in resumed.alg.optimizer.param_groups)
        collect(resumed)
        resumed.alg.update()  # the schedule still drives the optimiser after loading
        assert resumed.alg.optimizer.param_groups[0]["lr"].item() == pytest.approx(resumed.alg.learning_rate)
