"""lap_warp.learn.ppo's update is rsl-rl's PPO update, computed without host reads."""

import contextlib
import copy
import types

import pytest
import torch
from rsl_rl.algorithms import PPO
from tensordict import TensorDict

from lap_warp.config import to_dict
from lap_warp.errors import LapWarpError
from lap_warp.learn import ppo as ppo_module
from lap_warp.learn.ppo import GraphedPPO, SyncFreePPO
from lap_warp.learn.rl import RslRlVecEnv, Runner, runner_dict
from lap_warp.task_cfg import RunnerCfg, configured
from tests.conftest import make_task


@pytest.fixture(scope="module")
def env():
    task = make_task("a1_flat_latent")
    return RslRlVecEnv(task, to_dict(task.cfg))


def make_runner(env, sync_free: bool, graphed: bool = False, **algorithm):
    cfg = copy.deepcopy(env.task.cfg.runner)
    cfg.hidden_dims, cfg.num_steps_per_env, cfg.sync_free_update, cfg.graph_update = (32, 32), 8, sync_free, graphed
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


def normaliser_buffers(alg):
    return [b for model in (alg.actor, alg.critic) for b in model.obs_normalizer.buffers()]


def test_graphed_update_equals_rsl_rl_over_updates(env):
    """The graphed update's own path (the rollout copied into fixed buffers,
    minibatches chosen through a fixed index buffer, the normaliser's buffers
    kept in place), run eagerly as on the CPU, against rsl-rl's over three
    updates, so that the buffers are refilled from later rollouts. A fixed
    learning rate: over several updates the adaptive schedule's thresholds
    amplify float rounding (a float on the host, a float32 on the device)
    into different branches; one update of it is checked above."""
    theirs, ours = make_runner(env, False, schedule="fixed"), make_runner(env, True, graphed=True, schedule="fixed")
    assert type(ours.alg) is GraphedPPO and ours.alg.device_update and not ours.alg.graphs
    buffers = normaliser_buffers(ours.alg)
    before = [b.clone() for b in buffers]
    for k in range(3):
        collect(theirs)
        ours.alg.storage = copy.deepcopy(theirs.alg.storage)
        torch.manual_seed(10 + k)
        their_losses = theirs.alg.update()
        torch.manual_seed(10 + k)
        our_losses = ours.alg.update()
        torch.testing.assert_close(params(ours.alg), params(theirs.alg), rtol=1e-4, atol=1e-5)
        for key, value in their_losses.items():
            assert our_losses[key] == pytest.approx(value, rel=1e-4, abs=1e-6), key
        assert ours.alg.learning_rate == pytest.approx(theirs.alg.learning_rate, rel=1e-5)
    # The normaliser learnt (its values changed) in the tensors a graph would read.
    now = normaliser_buffers(ours.alg)
    assert all(a is b for a, b in zip(now, buffers))
    assert not all(torch.equal(a, b) for a, b in zip(now, before))
    for theirs_b, ours_b in zip(normaliser_buffers(theirs.alg), now):
        torch.testing.assert_close(ours_b, theirs_b)


def synthetic_algorithm(cls_name: str, device: str, num_envs: int = 1024, steps: int = 8):
    """PPO on a filled rollout storage without a simulation: for the GPU check
    of the captured step against the eager one."""
    cfg = RunnerCfg(num_steps_per_env=steps, hidden_dims=(64, 64))
    train_cfg = runner_dict(cfg) | {"multi_gpu": None}
    train_cfg["algorithm"]["class_name"] = cls_name
    obs = TensorDict({"policy": torch.zeros(num_envs, 37), "critic": torch.zeros(num_envs, 41)},
                     batch_size=[num_envs], device=device)
    fake_env = types.SimpleNamespace(num_envs=num_envs, num_actions=18)
    torch.manual_seed(0)
    alg = PPO.construct_algorithm(obs, fake_env, train_cfg, device)
    return alg


def fill(storage, seed: int):
    g = torch.Generator().manual_seed(seed)
    T, N = storage.num_transitions_per_env, storage.num_envs

    def rand(*shape):
        return torch.randn(*shape, generator=g).to(storage.device)

    for key in storage.observations.keys():
        storage.observations[key].copy_(rand(*storage.observations[key].shape))
    storage.actions.copy_(rand(T, N, 18))
    storage.values.copy_(rand(T, N, 1))
    storage.returns.copy_(rand(T, N, 1))
    storage.advantages = rand(T, N, 1)  # a new tensor each update, as rsl-rl's compute_returns makes
    storage.actions_log_prob.copy_(rand(T, N, 1) - 20.0)
    storage.distribution_params = (rand(T, N, 18) * 0.1, torch.ones(T, N, 18, device=storage.device))
    storage.step = T


class StandInGraph:
    """A CUDA graph's contract, on the CPU: capturing records the step without
    running it, each replay runs it on the same (captured) inputs."""

    def __init__(self, step):
        self.step = step

    def replay(self):
        self.step()


def random_obs(seed: int, device: str, num_envs: int = 1024) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    return TensorDict({"policy": torch.randn(num_envs, 37, generator=g).to(device),
                       "critic": torch.randn(num_envs, 41, generator=g).to(device)}, batch_size=[num_envs])


@pytest.mark.parametrize("device", ["cpu", "cpu-stand-in", pytest.param("cuda", marks=pytest.mark.skipif(
    not torch.cuda.is_available(), reason="the captured steps need a GPU"))])
def test_captured_steps_equal_the_eager_ones(device, monkeypatch):
    """GraphedPPO's act and update against SyncFreePPO's. On the CPU the
    steps run eagerly; with a stand-in for the graph, the capture and replay
    plumbing (fixed inputs, outputs read after the replay, warm-up before
    capture) runs too; on a GPU, real graphs."""
    stand_in = device == "cpu-stand-in"
    if stand_in:
        device = "cpu"
        monkeypatch.setattr(ppo_module, "_captured", lambda what, step: StandInGraph(step))
    # On a GPU, torch on a stream of its own, as training runs it (lap_warp.sim.streams):
    # GraphedPPO refuses to capture on the legacy default stream.
    with torch.cuda.stream(torch.cuda.Stream()) if device == "cuda" else contextlib.nullcontext():
        check_captured_steps(device, stand_in)


def check_captured_steps(device: str, stand_in: bool) -> None:
    eager = synthetic_algorithm("lap_warp.learn.ppo:SyncFreePPO", device)
    graphed = synthetic_algorithm("lap_warp.learn.ppo:GraphedPPO", device)
    graphed.graphs = graphed.graphs or stand_in
    assert torch.equal(params(eager), params(graphed))
    if device == "cuda":  # a step that synchronises cannot be captured: say where, eagerly, first
        probe = synthetic_algorithm("lap_warp.learn.ppo:GraphedPPO", device)
        fill(probe.storage, seed=0)
        probe._load_rollout()["index"].copy_(torch.arange(probe._flat["index"].shape[0], device=device))
        probe._step_on_index()
        obs = random_obs(0, device)
        torch.cuda.synchronize()
        torch.cuda.set_sync_debug_mode("error")
        try:
            probe._step_on_index()
            with torch.inference_mode():
                probe.act(obs)  # the collection step's policy, eagerly (its first call)
        finally:
            torch.cuda.set_sync_debug_mode(0)

    # act: eager warm-up, capture and replay, replays; each on new observations.
    sampled = []
    for k in range(4):
        obs = random_obs(10 + k, device)
        steps = []
        for alg in (eager, graphed):
            torch.manual_seed(200 + k)
            with torch.inference_mode():
                actions = alg.act(obs)
            t = alg.transition
            steps.append((actions, t.values, t.actions_log_prob, t.distribution_params, t.observations))
            alg.transition.clear()
        (a_e, v_e, lp_e, dp_e, o_e), (a_g, v_g, lp_g, dp_g, o_g) = steps
        torch.testing.assert_close(v_g, v_e)
        for mine, theirs in zip(dp_g, dp_e):
            torch.testing.assert_close(mine, theirs)
        assert o_g is obs
        mean, std = dp_g
        torch.testing.assert_close(lp_g, torch.distributions.Normal(mean, std).log_prob(a_g).sum(-1))
        if device == "cpu":  # the same draws in the same order (a GPU graph draws its own)
            torch.testing.assert_close(a_g, a_e)
        sampled.append(a_g)
    assert not torch.equal(sampled[-1], sampled[-2])  # a replay draws a new sample
    assert graphed.act_graph_captured == (device == "cuda" or stand_in)

    for k in range(4):  # update: eager warm-up, capture and replay, two replays
        for alg in (eager, graphed):
            fill(alg.storage, seed=k)
            torch.manual_seed(100 + k)
            alg.update()
        torch.testing.assert_close(params(graphed), params(eager), rtol=1e-4, atol=1e-5)
        assert graphed.learning_rate == pytest.approx(eager.learning_rate, rel=1e-5)
    assert graphed.graph_captured == (device == "cuda" or stand_in)


def test_a_failed_capture_is_an_error_that_names_the_setting(monkeypatch):
    alg = synthetic_algorithm("lap_warp.learn.ppo:GraphedPPO", "cpu", num_envs=64)

    class FailingCapture:
        def __init__(self, graph, stream=None):
            pass

        def __enter__(self):
            raise RuntimeError("operation not permitted when stream is capturing")

        def __exit__(self, *exc):
            return False

    monkeypatch.setattr(torch.cuda, "current_stream", lambda *a: "a stream of its own")
    monkeypatch.setattr(torch.cuda, "default_stream", lambda *a: "the legacy default stream")
    monkeypatch.setattr(torch.cuda, "CUDAGraph", lambda: object())
    monkeypatch.setattr(torch.cuda, "graph", FailingCapture)
    with pytest.raises(LapWarpError, match="minibatch step.*\n.*runner.graph_update=false"):
        alg._capture()
    assert not alg.graph_captured
    with pytest.raises(LapWarpError, match="act.*\n.*runner.graph_update=false"):
        with torch.inference_mode():
            alg._capture_act(random_obs(0, "cpu", num_envs=64))
    assert not alg.act_graph_captured


def test_a_capture_on_the_legacy_default_stream_is_refused_before_it_starts(monkeypatch):
    """Torch's legacy default stream (where torch runs unless a task moved it
    onto Warp's stream) cannot take part in a capture: a clear error, and no
    capture begun."""
    alg = synthetic_algorithm("lap_warp.learn.ppo:GraphedPPO", "cpu", num_envs=64)
    legacy = object()
    monkeypatch.setattr(torch.cuda, "current_stream", lambda *a: legacy)
    monkeypatch.setattr(torch.cuda, "default_stream", lambda *a: legacy)
    monkeypatch.setattr(torch.cuda, "graph", lambda graph: pytest.fail("a capture was begun"))
    with pytest.raises(LapWarpError, match="legacy default stream.*use_warp_stream.*\n.*runner.graph_update=false"):
        alg._capture()
    assert not alg.graph_captured


def test_the_sample_of_act_is_rsl_rls_distribution_without_a_host_check():
    """SyncFreePPO.act draws mean + std * N(0, 1) instead of torch.normal (which
    reads the device to check its scale); everything else is rsl-rl's act."""
    theirs = synthetic_algorithm("rsl_rl.algorithms.PPO", "cpu")
    ours = synthetic_algorithm("lap_warp.learn.ppo:SyncFreePPO", "cpu")
    obs = random_obs(3, "cpu")
    with torch.inference_mode():
        their_actions, our_actions = theirs.act(obs), ours.act(obs)
    t, o = theirs.transition, ours.transition
    torch.testing.assert_close(o.values, t.values)
    for mine, theirs_p in zip(o.distribution_params, t.distribution_params):
        torch.testing.assert_close(mine, theirs_p)
    mean, std = o.distribution_params
    assert torch.all(std > 0)
    expected_log_prob = torch.distributions.Normal(mean, std).log_prob(our_actions).sum(-1)
    torch.testing.assert_close(o.actions_log_prob, expected_log_prob)
    assert o.observations is obs and torch.equal(o.actions, our_actions)
    z = (our_actions - mean) / std  # standard normal, if the sample is right
    assert abs(z.mean().item()) < 0.03 and abs(z.std().item() - 1.0) < 0.03
    assert abs(z.pow(3).mean().item()) < 0.1 and not torch.allclose(our_actions, mean)
    zt = (their_actions - mean) / std
    assert abs(zt.std().item() - z.std().item()) < 0.05


def test_tf32_matmul_follows_each_runs_config(env):
    cfg = copy.deepcopy(env.task.cfg.runner)
    cfg.hidden_dims, cfg.num_steps_per_env = (32, 32), 8
    try:
        for wanted in (True, False):  # the second run must not inherit the first one's setting
            cfg.tf32_matmul = wanted
            Runner(env, runner_dict(cfg), log_dir=None, device="cpu")
            assert torch.backends.cuda.matmul.allow_tf32 is wanted
    finally:
        torch.backends.cuda.matmul.allow_tf32 = False


def paper_runner(env, sync_free: bool, graphed: bool):
    """A runner of the paper preset (small networks, a short rollout of 4 minibatches of 8)."""
    small = {"preset": "paper", "hidden_dims": [32, 32], "num_steps_per_env": 8, "num_mini_batches": 4,
             "sync_free_update": sync_free, "graph_update": graphed}
    cfg = configured(env.task.cfg, [{"runner": small}]).runner
    torch.manual_seed(0)
    return Runner(env, runner_dict(cfg), log_dir=None, device="cpu")


@pytest.mark.parametrize("graphed", [False, True])
def test_the_paper_presets_updates_are_rsl_rls_with_its_settings(env, graphed):
    """The paper preset reaches rsl-rl's PPO (no value clipping, advantages per minibatch, a fixed rate,
    a log std, the critic on the actor's observations), and lap_warp's two update paths compute
    rsl-rl's update with it, over two updates."""
    theirs, ours = paper_runner(env, False, False), paper_runner(env, True, graphed)
    assert type(theirs.alg) is PPO and type(ours.alg) is (GraphedPPO if graphed else SyncFreePPO)
    for alg in (theirs.alg, ours.alg):
        assert not alg.use_clipped_value_loss and alg.normalize_advantage_per_mini_batch
        assert alg.schedule == "fixed" and alg.learning_rate == pytest.approx(3e-4)
        assert (alg.num_learning_epochs, alg.entropy_coef, alg.value_loss_coef, alg.max_grad_norm) == (10, 0.0, 0.5, 0.5)
        assert alg.actor.distribution.std_type == "log" and hasattr(alg.actor.distribution, "log_std_param")
        assert alg.critic.obs_groups == alg.actor.obs_groups == ["policy"]
        assert isinstance(alg.actor.mlp[1], torch.nn.Tanh)
    assert ours.alg.device_update and ours.alg.optimizer.param_groups[0]["eps"] == pytest.approx(1e-5)
    for group in theirs.alg.optimizer.param_groups:  # rsl-rl's own update keeps torch's epsilon: matched by hand
        assert group["eps"] == pytest.approx(1e-8)
        group["eps"] = 1e-5
    assert torch.equal(params(theirs.alg), params(ours.alg))
    start = params(theirs.alg)
    for k in range(2):
        collect(theirs)
        ours.alg.storage = copy.deepcopy(theirs.alg.storage)
        torch.manual_seed(20 + k)
        their_losses = theirs.alg.update()
        torch.manual_seed(20 + k)
        our_losses = ours.alg.update()
        torch.testing.assert_close(params(ours.alg), params(theirs.alg), rtol=1e-4, atol=1e-5)
        for key, value in their_losses.items():
            assert our_losses[key] == pytest.approx(value, rel=1e-4, abs=1e-6), key
    assert not torch.allclose(params(theirs.alg), start)
    assert ours.alg.learning_rate == pytest.approx(3e-4)  # constant


def test_the_paper_preset_initialises_as_stable_baselines3(env):
    """Orthogonal weights: hidden layers of gain sqrt 2, the actor's output 0.01, the critic's 1; zero
    biases; std 1. The task's default networks are not re-initialised."""
    runner = paper_runner(env, True, False)
    for model, out_gain in ((runner.alg.actor, 0.01), (runner.alg.critic, 1.0)):
        linears = [m for m in model.mlp if isinstance(m, torch.nn.Linear)]
        for i, layer in enumerate(linears):
            w, gain = layer.weight.detach(), out_gain if i == len(linears) - 1 else 2 ** 0.5
            small = min(w.shape)
            gram = w @ w.T if w.shape[0] == small else w.T @ w  # orthogonal rows or columns, scaled by the gain
            torch.testing.assert_close(gram, gain ** 2 * torch.eye(small), atol=1e-5, rtol=1e-4)
            assert torch.count_nonzero(layer.bias) == 0
    torch.testing.assert_close(runner.alg.actor.distribution.log_std_param.detach().exp(), torch.ones(env.num_actions))
    default = make_runner(env, True)
    assert torch.count_nonzero(default.alg.actor.mlp[0].bias) > 0  # torch's own initialisation
