"""python -m lap_warp.tools.evaluate: a checkpoint's evaluation, as a training run makes it, without training."""

import json

import pytest

from lap_warp.errors import LapWarpError
from lap_warp.tools import evaluate

SHORT = ["eval.num_envs=4", "env.episode_length=40", "eval.velocity_skip_s=0.1"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from lap_warp.cli import run_training

    root = tmp_path_factory.mktemp("logs")
    return run_training(["--task", "a1_velocity", "--device", "cpu", "--num_envs", "2", "--max_iterations", "1",
                         "--seed", "3", "--log_root", str(root), "--set", "runner.num_steps_per_env=4",
                         "runner.hidden_dims=[16, 16]", "eval.at=[1.0]", *SHORT])


def test_a_checkpoint_is_evaluated_as_training_evaluates_it(run, tmp_path, capsys):
    out = tmp_path / "eval.json"
    result = evaluate.main(["--task", "a1_velocity", "--checkpoint", str(run), "--device", "cpu", "--out", str(out),
                            "--set", *SHORT])
    saved = json.loads(out.read_text())
    assert saved["checkpoint"] == str(run / "model_0.pt") and saved["iteration"] == 0
    assert saved["episodes"] == 4 and saved["episode_length"] <= 40
    # The velocity sets, each on its own 4 worlds, with the per-command table.
    for name in ("nominal", "randomised", "push"):
        assert saved["velocity"][name]["episodes"] == 4
    assert saved["velocity"]["nominal"]["by_command"]
    assert "eval it 0: task return" in capsys.readouterr().out
    # The run's seed and curricula: the figures of the training's own evaluation of this checkpoint.
    trained = json.loads((run / "eval.jsonl").read_text().splitlines()[-1])
    for key in ("task_return", "fall_share", "episode_length"):
        assert saved[key] == trained[key], key
    assert saved["velocity"]["push"]["track_rms"] == trained["velocity"]["push"]["track_rms"]
    # Seeded: the same worlds and draws give the same figures.
    again = evaluate.main(["--task", "a1_velocity", "--checkpoint", str(run / "model_0.pt"), "--device", "cpu",
                           "--set", *SHORT, "eval.velocity=off"])
    assert again["task_return"] == result["task_return"] and again["fall_share"] == result["fall_share"]
    assert "velocity" not in again


def test_bad_inputs_are_one_line_and_write_nothing(run, tmp_path):
    out = tmp_path / "eval.json"
    out.write_text("{}")
    base = ["--task", "a1_velocity", "--checkpoint", str(run), "--device", "cpu", "--set", *SHORT]
    with pytest.raises(LapWarpError, match="exists; pass --overwrite"):
        evaluate.main([*base, "--out", str(out)])
    assert out.read_text() == "{}"
    with pytest.raises(LapWarpError, match="eval.num_envs must be at least 1"):
        evaluate.main([*base, "eval.num_envs=0"])
    with pytest.raises(LapWarpError, match="is from task 'a1_velocity', not 'a1_velocity_position'"):
        evaluate.main(["--task", "a1_velocity_position", "--checkpoint", str(run), "--device", "cpu"])
