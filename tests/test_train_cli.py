"""train.py end to end on the CPU: runs, checkpoints, resumes, rejects bad input."""

import argparse
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from lap_warp.learn.progress import last_record

ROOT = Path(__file__).resolve().parent.parent
FAST = ["--device", "cpu", "--num_envs", "4", "--set", "runner.num_steps_per_env=4", "runner.hidden_dims=[32, 32]", "eval.num_envs=0"]


def train(*args, log_root):
    return subprocess.run(
        [sys.executable, str(ROOT / "train.py"), *args, "--log_root", str(log_root)],
        capture_output=True, text=True, cwd=ROOT, timeout=600,
    )


def test_train_checkpoint_and_resume(tmp_path, capsys):
    first = train("--task", "a1_flat", "--max_iterations", "2", "--run_name", "t", *FAST, log_root=tmp_path)
    assert first.returncode == 0, first.stderr[-3000:]
    run_dir = next((tmp_path / "a1_flat").iterdir())
    assert (run_dir / "config.yaml").is_file()
    ckpt = run_dir / "model_1.pt"
    assert ckpt.is_file()
    state = torch.load(ckpt, weights_only=False)
    assert state["iter"] == 1 and state["infos"]["task"] == "a1_flat"
    # One line per iteration, not rsl-rl's block
    assert [line[:8] for line in first.stdout.splitlines() if line.startswith("it ")] == ["it 0/2 |", "it 1/2 |"]
    assert "Learning iteration" not in first.stdout and "Actor Model" not in first.stdout
    # The same progress as records, one per iteration, for a grid's scheduler (lap_warp.learn.progress)
    records = [json.loads(line) for line in (run_dir / "progress.jsonl").read_text().splitlines()]
    assert [(r["iteration"], r["iterations"]) for r in records] == [(0, 2), (1, 2)]
    assert records[-1]["eta_s"] == 0 and records[0]["steps_per_s"] > 0

    resumed = train("--task", "a1_flat", "--max_iterations", "2", "--resume", "latest", *FAST, log_root=tmp_path)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert "resumed from" in resumed.stdout and "at iteration 2" in resumed.stdout
    assert "it 3/4 | " in resumed.stdout
    assert last_record(run_dir)["iteration"] == 3 and last_record(run_dir)["iterations"] == 4
    assert (run_dir / "model_3.pt").is_file()
    assert not list(run_dir.glob("*.tmp*"))

    # --until N: until the run has N iterations in all; refused where it has them, or without a checkpoint.
    until = train("--task", "a1_flat", "--until", "5", "--resume", "latest", *FAST, log_root=tmp_path)
    assert until.returncode == 0, until.stderr[-3000:]
    assert "it 4/5 | " in until.stdout and (run_dir / "model_4.pt").is_file()
    again = _one_line_error(["--task", "a1_flat", "--until", "5", "--resume", "latest", *FAST,
                             "--log_root", str(tmp_path)], capsys)
    assert "at iteration 5 already" in again
    alone = _one_line_error(["--task", "a1_flat", "--until", "5", *FAST, "--log_root", str(tmp_path)], capsys)
    assert "--until N needs --resume" in alone


def test_unknown_task_fails_clearly(tmp_path):
    r = train("--task", "a1_moon", *FAST, log_root=tmp_path)
    assert r.returncode == 2
    assert "unknown task 'a1_moon'" in r.stderr and "--list shows the" in r.stderr
    assert "Traceback" not in r.stderr


def test_unknown_config_key_fails_clearly(tmp_path, capsys):
    err = _one_line_error(["--task", "a1_flat", "--set", "rewards_task=1", *FAST, "--log_root", str(tmp_path)], capsys)
    assert "unknown config key 'rewards_task'" in err and "rewards" in err


def test_bad_reward_name_fails_clearly(tmp_path, capsys):
    err = _one_line_error(["--task", "a1_flat", *FAST[:4], "--set", "rewards.speedy=1.0", "--log_root", str(tmp_path)],
                          capsys)
    assert "unknown reward term" in err


def test_list_tasks(capsys):
    with pytest.raises(SystemExit) as e:
        _train_module().main(["--list"])
    assert e.value.code == 0 and "a1_flat" in capsys.readouterr().out


@pytest.mark.parametrize("front_end, malformed", [
    (["train.py"], ["--num_envs", "many"]),
    (["play.py"], ["--num_envs", "many"]),
    (["-m", "lap_warp.reproduce"], ["--out", "x", "--time_limit", "many"]),
    (["-m", "lap_warp.tools.bench"], ["--steps", "many"]),
    (["-m", "lap_warp.tools.sweep"], ["--tasks", "a1_flat", "--num_envs", "many", "--max_iterations", "1", "--out", "x"]),
    (["-m", "lap_warp.tools.standing_torques"], ["--task", "a1_flat", "--kp", "many", "--kd", "1", "--out", "x"]),
    (["-m", "lap_warp.tools.gait_diagram"], ["x.npz", "--start", "many"]),
])
def test_help_and_a_malformed_argument_answer_before_torch_is_imported(front_end, malformed):
    """--help and argparse's own errors need no simulation: they must not wait for its imports."""
    probe = ("import runpy, sys\n"
             "module = sys.argv[1] == '-m'\n"
             "target = sys.argv[2] if module else sys.argv[1]\n"
             "sys.argv = [target, *sys.argv[3 if module else 2:]]\n"
             "try:\n"
             "    (runpy.run_module if module else runpy.run_path)(target, run_name='__main__')\n"
             "finally:\n"
             "    print('heavy:', sorted(m for m in ('torch', 'mujoco', 'mujoco_warp', 'tasks') if m in sys.modules))\n")
    for argv, code in (["--help"], 0), (malformed, 2):
        r = subprocess.run([sys.executable, "-c", probe, *front_end, *argv],
                           capture_output=True, text=True, cwd=ROOT, timeout=120)
        assert r.returncode == code, r.stderr[-2000:]
        assert r.stdout.strip().endswith("heavy: []"), r.stdout[-2000:]
    assert "usage:" in r.stderr and "invalid" in r.stderr and "'many'" in r.stderr, r.stderr


def readme_task_module() -> str:
    """The README's "A task of your own" example, as written there."""
    readme = (ROOT / "README.md").read_text()
    start = readme.index("```python\n# my_tasks.py") + len("```python\n")
    return readme[start : readme.index("```", start)]


def test_the_readme_tasks_of_your_own_train_and_export(tmp_path):
    """Both of the README's ways: a subclass with a reward term and a stateful command term of its own,
    and a config-only variant."""
    module = tmp_path / "my_tasks.py"
    module.write_text(readme_task_module())
    r = train("--import", str(module), "--task", "a1_tall", "--max_iterations", "2", "--verbose", *FAST,
              log_root=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "method A1Tall.height" in r.stdout and "joint_vel_l2" in r.stdout  # the reward table lists both terms
    # rsl-rl's block ("Mean episode length" only where an episode ended, which 8 steps a world may not see)
    assert "Learning iteration 1/2" in r.stdout and "Mean value loss" in r.stdout
    assert "Actor Model" in r.stdout  # and its networks
    r = train("--import", str(module), "--task", "a1_sharp", "--max_iterations", "2", *FAST, log_root=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "planar_velocity_tracking(sharpness=8.0)" in r.stdout
    for task in ("a1_tall", "a1_sharp"):
        out = tmp_path / "exports" / task
        played = subprocess.run([sys.executable, str(ROOT / "play.py"), "--import", str(module), "--task", task,
                                 "--device", "cpu", "--num_envs", "2", "--steps", "20", "--no_video",
                                 "--log_root", str(tmp_path), "--out", str(out),
                                 "--set", "runner.hidden_dims=[32, 32]"],
                                capture_output=True, text=True, cwd=ROOT, timeout=600)
        assert played.returncode == 0, played.stderr[-3000:]
        assert (out / "policy.onnx").is_file() and (out / "summary.json").is_file()
    # a1_tall's command: a target height per world in [0.25, 0.3], the policy's last observation, rewarded.
    saved = yaml.safe_load(next((tmp_path / "a1_tall").iterdir()).joinpath("config.yaml").read_text())
    assert saved["commands"]["height"]["func"] == "my_tasks:trunk_height"
    record = np.load(tmp_path / "exports" / "a1_tall" / "rollout.npz")
    target = record["obs"][..., -1]
    assert ((target >= 0.25) & (target <= 0.3)).all() and len(np.unique(target[0])) == 2  # drawn per world
    going_on = ~record["done"][:-1]  # a step's reward reads the state it ends in, before any reset
    expected = np.exp(-np.abs(record["qpos"][1:, :, 2] - target[:-1]))
    np.testing.assert_allclose(record["reward_height"][:-1][going_on], expected[going_on], rtol=1e-5)


def test_runs_started_in_the_same_second_get_folders_of_their_own(tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    from lap_warp.learn.rl import new_run_dir

    # A sweep's parallel jobs start together and stamp the same second: each must log apart.
    with ThreadPoolExecutor(8) as pool:
        dirs = list(pool.map(lambda _: new_run_dir(tmp_path / "a1_flat", "2026-12-15_15-35-40_s0"), range(16)))
    assert len(set(dirs)) == 16 and all(d.is_dir() for d in dirs)
    assert sorted(d.name for d in dirs)[:2] == ["2026-12-15_15-35-40_s0", "2026-12-15_15-35-40_s0_10"]
    assert new_run_dir(tmp_path / "a1_flat", "other").name == "other"


def _train_module():
    spec = importlib.util.spec_from_file_location("train_cli", ROOT / "train.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _one_line_error(argv, capsys) -> str:
    """train.main(argv) through the front end: exit code 2 and one line on stderr."""
    from lap_warp.cli_args import run_main

    train_main = _train_module().main
    with pytest.raises(SystemExit) as e:
        run_main(lambda: train_main(argv))
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2, err
    assert err.startswith("error: ") and len(err.splitlines()) == 1, err
    return err


def _tree(folder: Path) -> dict:
    """Every file under ``folder`` with its bytes and modification time."""
    return {p.relative_to(folder): (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def latent_run(tmp_path_factory):
    """A finished a1_flat_latent run of one iteration, small networks."""
    root = tmp_path_factory.mktemp("latent_logs")
    r = train("--task", "a1_flat_latent", "--max_iterations", "1", *FAST, log_root=root)
    assert r.returncode == 0, r.stderr[-3000:]
    return root, next((root / "a1_flat_latent").iterdir())


def test_a_refused_resume_writes_nothing(latent_run, tmp_path, capsys):
    root, run_dir = latent_run
    before = _tree(root)
    # Another task's checkpoint, with another action term: refused, and its run untouched.
    err = _one_line_error(["--task", "a1_flat", "--resume", str(run_dir / "model_0.pt"), *FAST[:4],
                           "--log_root", str(root)], capsys)
    assert "is from task 'a1_flat_latent', not 'a1_flat'" in err
    # Its own task, but networks of another size: refused when the weights do not fit.
    err = _one_line_error(["--task", "a1_flat_latent", "--resume", str(run_dir), *FAST[:5], "runner.hidden_dims=[16, 16]",
                           "--log_root", str(root)], capsys)
    assert "does not fit this task's networks: size mismatch for " in err  # torch's first tensor, not its block
    assert "torch.Size([16, " in err and err.endswith(" more)")
    assert _tree(root) == before  # no config.yaml rewritten, no folder made (not logs/a1_flat either)
    saved = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert saved["task"] == "a1_flat_latent" and saved["runner"]["hidden_dims"] == [32, 32]


def test_failed_starts_leave_no_run_folder(tmp_path, capsys):
    # A bad reward name is found when the task is built, after the overrides are read.
    _one_line_error(["--task", "a1_flat", *FAST, "rewards.speedy=1.0", "--log_root", str(tmp_path)], capsys)
    _one_line_error(["--task", "a1_flat", *FAST, "--resume", "latest", "--log_root", str(tmp_path)], capsys)
    _one_line_error(["--task", "a1_flat", *FAST, "--max_iterations", "0", "--log_root", str(tmp_path)], capsys)
    assert not any(tmp_path.iterdir())


def test_a_refused_resume_is_the_only_thing_printed(tmp_path, capsys):
    # The CPU's smaller world count is told only once the inputs pass: not before this error.
    from lap_warp.cli_args import run_main

    with pytest.raises(SystemExit) as e:
        run_main(lambda: _train_module().main(["--task", "a1_flat", "--device", "cpu", "--resume", str(tmp_path / "nope"),
                                                "--log_root", str(tmp_path)]))
    captured = capsys.readouterr()
    assert e.value.code == 2 and "nope" in captured.err, captured.err
    assert captured.out == "", captured.out


def test_a_run_that_fails_before_its_first_checkpoint_leaves_no_folder(tmp_path):
    # A contact pool of one contact a world overflows at the first step, found by the first capacity check.
    r = train("--task", "a1_flat", "--max_iterations", "3", *FAST, "sim.nconmax=1", "env.capacity_check_interval=1",
              log_root=tmp_path)
    assert r.returncode == 2 and "simulation capacity exceeded" in r.stderr, r.stderr[-2000:]
    assert "[lap-warp] run folder" in r.stdout  # it had started training
    assert not any((tmp_path / "a1_flat").iterdir())


def test_an_unwritable_log_root_is_refused_before_set_up(tmp_path, capsys):
    a_file = tmp_path / "file"
    a_file.write_text("x")
    err = _one_line_error(["--task", "a1_flat", *FAST, "--log_root", str(a_file / "logs")], capsys)
    assert "--log_root" in err and "not a folder" in err
    assert a_file.read_text() == "x"


def test_a_gpu_that_is_not_there_is_one_line(monkeypatch, capsys, tmp_path):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    err = _one_line_error(["--task", "a1_flat", "--device", "cuda:0", "--log_root", str(tmp_path)], capsys)
    assert "--device cuda:0: torch sees no CUDA GPU" in err and "--device cpu" in err
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    err = _one_line_error(["--task", "a1_flat", "--device", "cuda:2", "--log_root", str(tmp_path)], capsys)
    assert "2 CUDA GPU(s), cuda:0 to cuda:1" in err
    assert "must be 'cpu' or 'cuda:K'" in _one_line_error(["--task", "a1_flat", "--device", "gpu0"], capsys)
    assert not any(tmp_path.iterdir())


def test_a_syntax_error_in_an_imported_file_is_one_line(tmp_path, capsys):
    module = tmp_path / "broken_tasks.py"
    module.write_text("from lap_warp.registry import register_task\n\ndef cfg(:\n    pass\n")
    err = _one_line_error(["--import", str(module), "--task", "a1_flat"], capsys)
    assert f"{module}:3" in err and "syntax error" in err
    assert "broken_tasks" not in sys.modules


def _resolve(argv, evaluates=False):
    from lap_warp.cli import resolve_task_cfg
    from lap_warp.cli_args import add_task_args

    parser = argparse.ArgumentParser()
    add_task_args(parser)
    return resolve_task_cfg(parser.parse_args(argv), evaluates=evaluates)[2]


def test_the_cpu_cap_applies_to_the_built_in_default_only(tmp_path, capsys):
    from lap_warp.cli import CPU_DEFAULT_ENVS
    from lap_warp.registry import get_task

    default = get_task("a1_flat").make_cfg().env.num_envs
    assert default > CPU_DEFAULT_ENVS
    assert _resolve(["--task", "a1_flat", "--device", "cpu"]).env.num_envs == CPU_DEFAULT_ENVS
    out = capsys.readouterr().out
    assert f"{CPU_DEFAULT_ENVS} worlds, not the task's default {default}" in out
    overrides = tmp_path / "big.yaml"
    overrides.write_text("env:\n  num_envs: 64\n")
    assert _resolve(["--task", "a1_flat", "--device", "cpu", "--config", str(overrides)]).env.num_envs == 64
    assert _resolve(["--task", "a1_flat", "--device", "cpu", "--set", "env.num_envs=48"]).env.num_envs == 48
    assert _resolve(["--task", "a1_flat", "--device", "cpu", "--num_envs", "40"]).env.num_envs == 40
    assert "worlds, not the task's default" not in capsys.readouterr().out


def test_the_cpu_caps_a_training_runs_evaluation_worlds_unless_they_are_given(capsys):
    from lap_warp.cli import CPU_DEFAULT_EVAL_ENVS
    from lap_warp.registry import get_task

    default = get_task("a1_flat").make_cfg().eval.num_envs
    assert default > CPU_DEFAULT_EVAL_ENVS
    cpu = ["--task", "a1_flat", "--device", "cpu"]
    assert _resolve(cpu, evaluates=True).eval.num_envs == CPU_DEFAULT_EVAL_ENVS
    assert f"evaluations on {CPU_DEFAULT_EVAL_ENVS} worlds, not the task's default {default}" in capsys.readouterr().out
    assert _resolve([*cpu, "--set", "eval.num_envs=200"], evaluates=True).eval.num_envs == 200
    assert _resolve(cpu).eval.num_envs == default  # play and bench do not evaluate: nothing to cap or say
    assert "evaluations on" not in capsys.readouterr().out


def test_an_error_that_quotes_several_lines_is_printed_as_one(capsys):
    from lap_warp.cli_args import run_main
    from lap_warp.errors import LapWarpError

    def fails():
        raise LapWarpError("cannot read x: a library's text\n  that spans\n\nlines")

    with pytest.raises(SystemExit) as e:
        run_main(fails)
    assert e.value.code == 2
    assert capsys.readouterr().err == "error: cannot read x: a library's text; that spans; lines\n"


def test_a_reader_that_closes_early_ends_the_front_end_quietly():
    # What `--list | head -1` does: the reader goes away while lines are still being printed.
    script = ("from lap_warp.cli_args import run_main\n"
              "def main():\n"
              "    for i in range(100000):\n"
              "        print(f'line {i}')\n"
              "run_main(main)\n")
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout.readline() == b"line 0\n"
    proc.stdout.close()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 141, err.decode()
    assert err == b""


def test_the_time_left_is_paced_by_the_iterations_after_the_first():
    from lap_warp.learn.episode_log import time_left_s

    # A first iteration of 60 s (its compiles), then 1 s each: 10 left take 10 s, not 10 x 62 / 3.
    assert time_left_s(62.0, 60.0, 3, 10) == pytest.approx(10.0)
    assert time_left_s(60.0, 60.0, 1, 10) == pytest.approx(600.0)  # only the first: it is all there is
    assert time_left_s(62.0, 60.0, 3, 0) == 0.0


def test_compact_line():
    from lap_warp.learn.episode_log import compact_line

    values = {"task": 0.5123, "style": 0.30149, "length": 87.04, "falls": 0.92}
    assert compact_line(12, 300, 2345.4, 271.9, values) == (
        "it  12/300 | 2,345 steps/s | ETA 0:04:31 | task 0.512 style 0.301 per step | ep len 87.0 | falls 92 %")
    none = dict.fromkeys(values)
    assert compact_line(0, 5, 10.0, 0.0, none).endswith("task - style - per step | ep len - | falls -")


@pytest.mark.parametrize("flag", ["--max_iterations", "--eval_every"])
def test_a_bad_count_is_refused_before_the_task_is_set_up(flag, tmp_path, capsys):
    from lap_warp.cli_args import run_main

    train_main = _train_module().main
    with pytest.raises(SystemExit) as e:  # the CPU's default world count is not announced first
        run_main(lambda: train_main(["--task", "a1_flat", "--device", "cpu", flag, "-3", "--log_root", str(tmp_path)]))
    out, err = capsys.readouterr()
    assert e.value.code == 2 and out == "", out
    assert err.strip() == f"error: {flag} must be >= 1, got -3"
    assert not (tmp_path / "a1_flat").exists()
