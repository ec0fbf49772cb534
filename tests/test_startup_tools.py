"""The start-up tools on the CPU: the cold-start breakdown (coldstart, bench --cold),
the cache warm-up (warm), and the resumable benchmark of every kind of task
(bench --all). They report what they measured; their speed is not checked."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
TINY = ["--set", "runner.num_steps_per_env=2", "runner.hidden_dims=[16, 16]"]


def run(args, env=None, timeout=900, cwd=ROOT):
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=cwd, timeout=timeout,
                          env=env)


def listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.mark.parametrize("module", ["coldstart", "warm", "bench_all"])
def test_help_answers_before_the_heavy_imports(module):
    probe = ("import runpy, sys\n"
             f"sys.argv = ['{module}', '--help']\n"
             "try:\n"
             f"    runpy.run_module('lap_warp.tools.{module}', run_name='__main__')\n"
             "except SystemExit:\n"
             "    pass\n"
             "print('heavy:', sorted(m for m in ('torch', 'warp', 'mujoco_warp') if m in sys.modules))\n")
    r = run(["-c", probe], timeout=120)
    assert r.returncode == 0 and "usage:" in r.stdout, r.stderr[-2000:]
    assert r.stdout.strip().endswith("heavy: []"), r.stdout[-2000:]


def test_cold_start_breakdown_in_empty_temporary_caches(tmp_path):
    users_cache = tmp_path / "users_cache"
    users_cache.mkdir()
    env = dict(os.environ, WARP_CACHE_PATH=str(users_cache))
    out = tmp_path / "cold.json"
    r = run(["-m", "lap_warp.tools.bench", "--cold", "--task", "a1_flat_latent", "--device", "cpu",
             "--num_envs", "2", *TINY, "--empty_cache", "--json", str(out)], env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    assert listing(users_cache) == []  # the user's cache was never used
    cold, warm = json.loads(out.read_text())["runs"]
    assert not Path(cold["kernel_cache"]).exists()  # the temporary caches are removed
    assert str(users_cache) not in cold["kernel_cache"]
    # Empty: every module compiled; then filled by that run: every one read from it, the same ones.
    assert cold["modules_compiled"] > 0 and cold["modules_cached"] == 0
    assert warm["modules_compiled"] == 0 and warm["modules_cached"] == cold["modules_compiled"]
    assert sorted(m["module"] for m in warm["modules"]) == sorted(m["module"] for m in cold["modules"])
    for result in (cold, warm):
        names = [p["phase"] for p in result["phases"]]
        for expected in ("interpreter start", "import torch", "task set-up: put_model",
                         "first env step (physics graph captured)", "first PPO iteration: update",
                         "second PPO iteration: update"):
            assert expected in names
        # Exclusive phases: they add up to the total, and each holds its module loads.
        assert sum(p["wall_s"] for p in result["phases"]) == pytest.approx(result["total_s"])
        for p in result["phases"]:
            assert p["compiled_s"] + p["cached_s"] <= p["wall_s"] + 1e-6
        assert {m["phase"] for m in result["modules"]} <= set(names)
    first_step = next(p for p in cold["phases"] if p["phase"].startswith("first env step"))
    assert first_step["compiled"] > 0  # MuJoCo Warp's step kernels compile at their first launch
    assert "compiled  mujoco_warp._src.forward" in r.stdout and "empty caches (cold)" in r.stdout


def test_cold_start_refuses_an_existing_json_before_measuring(tmp_path):
    out = tmp_path / "cold.json"
    out.write_text("{}")
    r = run(["-m", "lap_warp.tools.coldstart", "--task", "a1_flat", "--device", "cpu", "--json", str(out)])
    assert r.returncode == 2 and "--overwrite" in r.stderr and "start-up of" not in r.stdout
    assert out.read_text() == "{}"


def test_after_warm_a_training_run_adds_nothing_to_the_kernel_cache(tmp_path):
    cache = tmp_path / "warp_cache"
    env = dict(os.environ, WARP_CACHE_PATH=str(cache))
    workdir = tmp_path / "workdir"
    workdir.mkdir()
    r = run(["-m", "lap_warp.tools.warm", "--task", "a1_flat_latent", "--device", "cpu", "--num_envs", "4"], env=env,
            cwd=workdir)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "a1_flat_latent on cpu: " in r.stdout and "Warp modules compiled" in r.stdout
    assert listing(workdir) == []  # no run folder, no checkpoint
    warmed = listing(cache)
    assert warmed
    # Another number of worlds and an evaluation, as a real run has.
    r = run(["train.py", "--task", "a1_flat_latent", "--device", "cpu", "--num_envs", "8", "--max_iterations", "1",
             "--log_root", str(tmp_path / "logs"), "--set", "runner.num_steps_per_env=4", "eval.num_envs=2",
             "env.episode_length=10"], env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "eval it 0" in r.stdout
    assert listing(cache) == warmed


def test_bench_all_keeps_finished_tasks_when_resumed(tmp_path):
    out = tmp_path / "all.json"
    args = ["-m", "lap_warp.tools.bench", "--all", "--tasks", "a1_flat", "halfcheetah_latent", "--device", "cpu",
            "--num_envs", "2", "--steps", "3", "--warmup_steps", "1", "--train_iterations", "1", *TINY,
            "--json", str(out)]
    r = run(args)
    assert r.returncode == 0, r.stderr[-3000:]
    rows = json.loads(out.read_text())["rows"]
    assert [row["task"] for row in rows] == ["a1_flat", "halfcheetah_latent"]
    for row in rows:
        assert row["num_envs"] == 2 and row["env_steps_per_s"] > 0 and row["train_steps_per_s"] > 0
        assert row["train_over_env"] == pytest.approx(row["train_steps_per_s"] / row["env_steps_per_s"])
        assert row["physics_share"] is None  # device events exist only on a GPU
    table = r.stdout.split("one task per robot and action kind")[1]
    assert "a1_flat " in table and "halfcheetah_latent" in table

    # Without --resume, the file is not replaced; with it, a finished task is not run again.
    r = run(args)
    assert r.returncode == 2 and "--resume" in r.stderr
    data = json.loads(out.read_text())
    data["rows"] = data["rows"][:1]  # as if the call had been cut after its first task
    out.write_text(json.dumps(data))
    r = run([*args, "--resume"])
    assert r.returncode == 0, r.stderr[-3000:]
    assert "bench --all: halfcheetah_latent" in r.stdout and "bench --all: a1_flat\n" not in r.stdout
    resumed = json.loads(out.read_text())["rows"]
    assert resumed[0] == rows[0] and [row["task"] for row in resumed] == ["a1_flat", "halfcheetah_latent"]

    # Other settings are refused, not mixed into the same file.
    r = run([*args[:-2], "--steps", "4", "--json", str(out), "--resume"])
    assert r.returncode == 2 and "other settings" in r.stderr
