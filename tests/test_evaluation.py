"""Whole-episode evaluation in the paper's metric: returns on constructed
episodes, the evaluation of a task's mean action, and a training run's
evaluations (which leave its training untouched)."""

import json

import pytest
import torch
from conftest import tensorboard_events

from lap_warp.errors import LapWarpError
from lap_warp.learn.evaluation import (
    ENDED_CHECK_EVERY,
    EVAL_FILE,
    EpisodeScores,
    Evaluator,
    eval_iterations,
    eval_line,
    evaluate,
    read_evals,
)
from lap_warp.registry import get_task

F, T = False, True


def test_returns_of_constructed_episodes_equal_hand_sums():
    """World 0 reaches its time-out at step 4; world 1 falls at step 2 and is reset;
    world 2 diverges at step 1; world 3 is still running at the end. What a world
    does after its first episode ends is never counted."""
    task = torch.tensor([[1.0, 0.5, 0.2, 0.3], [1.0, 0.5, 0.2, 0.3], [1.0, 0.5, 0.2, 0.3],
                         [1.0, 0.9, 0.2, 0.3], [1.0, 0.9, 0.2, 0.3], [7.0, 7.0, 7.0, 7.0]])
    style = task / 2
    done = torch.tensor([[F, F, F, F], [F, F, T, F], [F, T, F, F], [F, F, F, F], [T, F, F, F], [T, T, T, F]])
    fell = torch.tensor([[F, F, F, F], [F, F, F, F], [F, T, F, F], [F, F, F, F], [F, F, F, F], [F, T, F, F]])
    time_out = torch.tensor([[F] * 4, [F] * 4, [F] * 4, [F] * 4, [T, F, F, F], [T, F, T, F]])
    diverged = torch.tensor([[F] * 4, [F, F, T, F], [F] * 4, [F] * 4, [F] * 4, [F] * 4])
    scores = EpisodeScores(4, "cpu")
    for t in range(6):
        scores.add(done=done[t], fell=fell[t], time_out=time_out[t], diverged=diverged[t], reward=2 * task[t],
                   task=task[t], style=style[t])
    r = scores.result()
    returns = [1.0 * 5, 0.5 * 3, 0.2 * 2]  # worlds 0, 1, 2: steps up to and including the end
    lengths = [5, 3, 2]
    assert r["episodes"] == 3 and r["running"] == 1
    assert r["task_return"] == pytest.approx(sum(returns) / 3)
    assert r["task_return_std"] == pytest.approx(float(torch.tensor(returns).std(unbiased=False)))
    assert r["style_return"] == pytest.approx(sum(returns) / 6)
    assert r["return"] == pytest.approx(2 * sum(returns) / 3)
    assert r["fall_share"] == pytest.approx(1 / 3) and r["time_out_share"] == pytest.approx(1 / 3)
    assert r["diverged_share"] == pytest.approx(1 / 3)
    assert r["episode_length"] == pytest.approx(sum(lengths) / 3)
    assert r["task_per_step"] == pytest.approx(sum(returns) / sum(lengths))
    assert r["walks"] is False


def test_a_falls_causes_are_the_terms_true_when_it_fell():
    """World 0 falls by term a, world 1 by a and b at once, world 2 times out; world 0's later fall
    (by b, after its first episode) is not counted."""
    scores = EpisodeScores(3, "cpu")
    no = torch.zeros(3, dtype=torch.bool)
    steps = [  # done, fell, time_out, causes [world, term]
        ([T, F, F], [T, F, F], [F, F, F], [[T, F], [F, F], [F, F]]),
        ([T, T, T], [T, T, F], [F, F, T], [[F, T], [T, T], [F, F]]),
    ]
    for done, fell, time_out, causes in steps:
        scores.add(done=torch.tensor(done), fell=torch.tensor(fell), time_out=torch.tensor(time_out), diverged=no,
                   reward=torch.ones(3), causes=torch.tensor(causes), cause_names=["a", "b"])
    r = scores.result()
    assert r["fall_share"] == pytest.approx(2 / 3)
    assert r["fall_causes"] == pytest.approx({"a": 2 / 3, "b": 1 / 3})
    assert "falls 66.7 % (a 66.7, b 33.3)," in eval_line(r | {"iteration": 3, "time_s": 1.0})
    plain = EpisodeScores(3, "cpu")
    plain.add(done=torch.ones(3, dtype=torch.bool), fell=no, time_out=~no, diverged=no, reward=torch.ones(3))
    assert "fall_causes" not in plain.result()  # no terms given: nothing to tell


def test_walks_needs_95_percent_time_outs():
    for time_outs, walks in ((19, True), (18, False)):
        scores = EpisodeScores(20, "cpu")
        reached = torch.arange(20) < time_outs
        scores.add(done=torch.ones(20, dtype=torch.bool), fell=~reached, time_out=reached,
                   diverged=torch.zeros(20, dtype=torch.bool), reward=torch.ones(20))
        r = scores.result()
        assert r["walks"] is walks and r["task_return"] is None  # no task term given


def test_a_task_that_cannot_fall_is_not_said_to_walk():
    """No termination term (the half-cheetah): every episode times out, and that says nothing."""
    for terms, walks in ((0, None), (1, True)):
        scores = EpisodeScores(4, "cpu")
        yes = torch.ones(4, dtype=torch.bool)
        scores.add(done=yes, fell=~yes, time_out=yes, diverged=~yes, reward=torch.ones(4),
                   causes=torch.zeros(4, terms, dtype=torch.bool), cause_names=["low"][:terms])
        r = scores.result()
        assert r["walks"] is walks and r["time_out_share"] == 1.0
        assert ("(walks)" in eval_line(r | {"iteration": 0})) is bool(walks)


def test_a_tasks_success_is_counted_once_per_episode():
    scores = EpisodeScores(3, "cpu")
    no = torch.zeros(3, dtype=torch.bool)
    ends = torch.tensor([True, True, False])
    scores.add(done=ends, fell=no, time_out=ends, diverged=no, reward=torch.ones(3), success=torch.tensor([T, F, F]))
    scores.add(done=torch.ones(3, dtype=torch.bool), fell=no, time_out=torch.ones(3, dtype=torch.bool), diverged=no,
               reward=torch.ones(3), success=torch.tensor([F, T, T]))  # world 1 is past its first episode
    r = scores.result()
    assert r["episodes"] == 3 and r["success_share"] == pytest.approx(2 / 3)
    assert r["reached_share"] is None  # no task that reports it


def test_a_goal_reached_at_some_step_counts_for_the_first_episode_only():
    scores = EpisodeScores(3, "cpu")
    no = torch.zeros(3, dtype=torch.bool)
    ends = torch.tensor([True, True, False])
    scores.add(done=ends, fell=ends, time_out=no, diverged=no, reward=torch.ones(3), success=no,
               reached=torch.tensor([T, F, F]))  # world 0 came near and then fell: reached, no success
    scores.add(done=torch.ones(3, dtype=torch.bool), fell=no, time_out=torch.ones(3, dtype=torch.bool), diverged=no,
               reward=torch.ones(3), success=no, reached=torch.tensor([F, T, T]))  # world 1's second episode
    r = scores.result()
    assert r["reached_share"] == pytest.approx(2 / 3) and r["success_share"] == 0.0
    assert EpisodeScores(1, "cpu").result() == {"episodes": 0, "running": 1}


def test_evaluation_points():
    assert eval_iterations(0, 300, (0.1, 0.25, 0.5, 1.0), 0) == {29, 74, 149, 299}
    assert eval_iterations(0, 300, (1.0,), 100) == {99, 199, 299}
    assert eval_iterations(300, 10, (0.1, 0.5, 1.0), 0) == {300, 304, 309}  # a resumed run: its own iterations
    # A run cut after 150 of 300 iterations and finished (--until 300): the whole budget's points left.
    assert eval_iterations(150, 150, (0.1, 0.25, 0.5, 1.0), 0, budget_start=0) == {299}
    assert eval_iterations(50, 250, (0.1, 0.25, 0.5, 1.0), 0, budget_start=0) == {74, 149, 299}
    assert eval_iterations(0, 2, (0.1, 0.25), 0) == {0}  # at least one iteration in


def test_the_evaluations_still_planned_are_timed_as_the_past_ones_of_their_kind():
    from types import SimpleNamespace

    from lap_warp.learn.evaluation import Evaluator

    ev = Evaluator.__new__(Evaluator)  # the planning alone: no worlds
    ev.cfg, ev.velocity_tasks, ev.terrain_task = SimpleNamespace(velocity="final", terrain="final"), {"nominal": 1}, None
    ev.iterations, ev.times_s = {29, 74, 149, 299}, {}
    assert ev.expected_left_s(0) == 0.0  # nothing to go by yet
    ev.times_s = {(False, False): [10.0, 20.0]}  # the early points, without the velocity sets
    assert ev.expected_left_s(30) == pytest.approx(15.0 * 3)  # the last one, with them, as any past one
    ev.times_s[(True, False)] = [70.0]
    assert ev.expected_left_s(30) == pytest.approx(15.0 + 15.0 + 70.0)
    assert ev.expected_left_s(299) == pytest.approx(70.0)  # the one after the iteration being logged
    assert ev.expected_left_s(300) == 0.0


@pytest.fixture(scope="module")
def small_cfg():
    cfg = get_task("a1_flat_latent_style").make_cfg()
    cfg.env.num_envs = 3
    cfg.env.episode_length = 25
    cfg.eval.num_envs = 4
    return cfg


def test_evaluation_is_deterministic_and_runs_whole_episodes(small_cfg):
    task = get_task("a1_flat_latent_style").task_class(small_cfg, "cpu")
    torch.manual_seed(0)
    policy = torch.nn.Linear(task.get_observations()["policy"].shape[1], task.num_actions)
    act = lambda obs: 3.0 * policy(obs["policy"])  # noqa: E731  (strong enough for some falls)
    first, second = evaluate(task, act, seed=5), evaluate(task, act, seed=5)
    first.pop("time_s"), second.pop("time_s")
    assert first == second
    assert first["episodes"] == task.num_envs and first["running"] == 0
    assert first["fall_share"] + first["time_out_share"] + first["diverged_share"] == pytest.approx(1.0)
    assert 0 < first["episode_length"] <= 25 and 0 < first["task_return"] <= first["episode_length"]
    other = evaluate(task, act, seed=6)
    assert other["task_return"] != first["task_return"]  # other start states


def test_evaluation_stops_once_every_episode_has_ended(small_cfg):
    import copy

    cfg = copy.deepcopy(small_cfg)
    cfg.env.episode_length = 400
    task = get_task("a1_flat_latent_style").task_class(cfg, "cpu")
    gen = torch.Generator().manual_seed(0)
    calls = []

    def act(obs):  # torques strong enough to topple every world within a few dozen steps
        calls.append(1)
        return 5.0 * torch.randn(task.num_envs, task.num_actions, generator=gen)

    result = evaluate(task, act, seed=5)
    assert result["running"] == 0 and result["time_out_share"] == 0.0
    assert len(calls) < 400 and len(calls) % ENDED_CHECK_EVERY == 0  # stopped at a check, early


def test_bad_eval_settings_are_one_line_errors(small_cfg):
    import copy

    cfg = copy.deepcopy(small_cfg)
    cfg.eval.at = (0.5, 1.5)
    with pytest.raises(LapWarpError, match=r"eval.at .* \(0, 1\], got \[1.5\]"):
        Evaluator.wanted(cfg)
    cfg.eval.at, cfg.eval.num_envs = (), 4
    assert not Evaluator.wanted(cfg)


def test_training_with_evaluations_learns_as_without(tmp_path):
    """The evaluations go to eval.jsonl and TensorBoard, and change nothing of
    training: the checkpoints of a run with them equal those of one without."""
    from lap_warp.cli import run_training

    base = ["--task", "a1_flat", "--device", "cpu", "--num_envs", "4", "--max_iterations", "3",
            "--set", "runner.num_steps_per_env=4", "runner.hidden_dims=[16, 16]", "env.episode_length=12",
            "eval.num_envs=3", "eval.at=[0.5, 1.0]"]
    with_eval = run_training([*base, "--eval_every", "1", "--log_root", str(tmp_path / "a")])
    without = run_training([*base, "eval.num_envs=0", "--log_root", str(tmp_path / "b")])
    evals = read_evals(with_eval)
    assert [e["iteration"] for e in evals] == [0, 1, 2]
    assert evals[-1]["env_steps"] == 3 * 4 * 4 and evals[0]["num_envs"] == 3
    assert all(e["episodes"] == 3 and e["episode_length"] <= 12 for e in evals)
    assert evals[-1]["eval_time_total_s"] == pytest.approx(sum(e["time_s"] for e in evals))
    assert not (without / EVAL_FILE).exists()
    acc = tensorboard_events(with_eval)
    assert [e.step for e in acc.Scalars("Eval/task_return")] == [0, 1, 2]
    assert "Eval/fall_share" in acc.Tags()["scalars"]
    a, b = (torch.load(d / "model_2.pt", weights_only=False) for d in (with_eval, without))
    for key in a["actor_state_dict"]:
        torch.testing.assert_close(a["actor_state_dict"][key], b["actor_state_dict"][key], rtol=0, atol=0)
    json.dumps(evals)  # plain JSON all through
