"""The grid runner writes real training curves; the report's tables are the
means and spreads of those curves, and it refuses to merge what differs."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lap_warp.tools import report
from lap_warp.errors import LapWarpError

ROOT = Path(__file__).resolve().parent.parent


def fake_run(task, seed, values, num_envs=8, steps_per_iteration=32):
    return {
        "task": task, "seed": seed, "num_envs": num_envs, "iterations": len(values),
        "steps_per_iteration": steps_per_iteration, "wall_s": 1.0, "run_dir": "-",
        "curves": {"task_per_step": [[i, v] for i, v in enumerate(values)],
                   "style_per_step": [[i, 0.5] for i in range(len(values))],
                   "total_fps": [[i, 100.0] for i in range(len(values))]},
    }


def test_table_is_mean_and_std_over_seeds_in_the_window():
    # 20 iterations: the point at 50 % averages the iterations whose end lies within +-5 % of it.
    a = np.linspace(0.0, 1.0, 20)
    data = {"meta": {"num_envs": 8}, "runs": [fake_run("t", 0, a), fake_run("t", 1, a + 0.2)]}
    budget = 20 * 32
    steps = (np.arange(20) + 1) * 32
    inside = (steps >= 0.45 * budget) & (steps <= 0.55 * budget)
    per_seed = [a[inside].mean(), (a + 0.2)[inside].mean()]
    row = report.table(data, "task_per_step").splitlines()[2]
    cells = [c.strip() for c in row.split("|")[1:-1]]
    assert cells[0] == "t" and cells[1] == "2"
    assert cells[4] == f"{np.mean(per_seed):.3f} ± {np.std(per_seed):.3f}"
    assert cells[5] == f"{np.mean([a[-2:].mean(), (a + 0.2)[-2:].mean()]):.3f} ± 0.100"
    # One seed: its value, with no spread claimed.
    single = report.table({"meta": {"num_envs": 8}, "runs": [fake_run("t", 0, a)]}, "task_per_step")
    cells = [c.strip() for c in single.splitlines()[2].split("|")[1:-1]]
    assert cells[1] == "1" and cells[4] == f"{a[inside].mean():.3f}" and "±" not in single.splitlines()[2]


def test_merge_joins_parts_and_rejects_mismatches():
    one = {"meta": {"num_envs": 8}, "runs": [fake_run("t", 0, [0.1] * 10)]}
    two = {"meta": {"num_envs": 8}, "runs": [fake_run("t", 1, [0.3] * 10)]}
    merged = report.merge([one, two], ["a.json", "b.json"])
    assert [r["seed"] for r in merged["runs"]] == [0, 1]
    with pytest.raises(LapWarpError, match="both a.json and b.json"):
        report.merge([one, one], ["a.json", "b.json"])
    other = {"meta": {"num_envs": 16}, "runs": [fake_run("t", 2, [0.3] * 10, num_envs=16)]}
    with pytest.raises(LapWarpError, match="different budgets"):
        report.merge([one, other], ["a.json", "c.json"])


def sweep(tmp_path, out, *args):
    cmd = [sys.executable, "-m", "lap_warp.tools.sweep", "--tasks", "a1_flat", "--num_envs", "4", "--device", "cpu",
           "--log_root", str(tmp_path / "logs"), "--out", str(out), *args,
           "--set", "runner.num_steps_per_env=4", "runner.hidden_dims=[32, 32]"]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=600)


def test_sweep_writes_curves_of_real_runs_and_report_plots_them(tmp_path):
    out = tmp_path / "grid.json"
    done = sweep(tmp_path, out, "--seeds", "0", "--max_iterations", "2")
    assert done.returncode == 0, done.stderr[-3000:]
    data = json.loads(out.read_text())
    (run,) = data["runs"]
    assert run["iterations"] == 2 and run["steps_per_iteration"] == 16
    assert run["commit"] not in ("", "unknown")  # which code made the curve
    task = run["curves"]["task_per_step"]
    assert [i for i, _ in task] == [0, 1] and all(0.0 < v <= 1.0 for _, v in task)
    assert Path(run["run_dir"], "model_1.pt").is_file()

    png = tmp_path / "grid.png"
    shown = subprocess.run([sys.executable, "-m", "lap_warp.tools.report", str(out), "--plot", str(png)],
                           capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert shown.returncode == 0, shown.stderr[-3000:]
    assert "| a1_flat | 1 |" in shown.stdout and png.stat().st_size > 10_000

    # A grid file is never overwritten by accident; --resume runs only what it lacks.
    again = sweep(tmp_path, out, "--seeds", "0", "1", "--max_iterations", "2")
    assert again.returncode == 2 and "--resume" in again.stderr
    other = sweep(tmp_path, out, "--seeds", "0", "1", "--max_iterations", "3", "--resume")
    assert other.returncode == 2 and "max_iterations is 2" in other.stderr
    resumed = sweep(tmp_path, out, "--seeds", "0", "1", "--max_iterations", "2", "--resume")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert "a1_flat seed 0: in" in resumed.stdout and resumed.stdout.count("iterations x 4 envs") == 1
    runs = json.loads(out.read_text())["runs"]
    assert [(r["task"], r["seed"]) for r in runs] == [("a1_flat", 0), ("a1_flat", 1)]
    assert runs[0] == run  # the earlier run is kept as it was


def test_sweep_rejects_a_bad_override_before_running(tmp_path):
    cmd = [sys.executable, "-m", "lap_warp.tools.sweep", "--tasks", "a1_flat", "--num_envs", "4", "--max_iterations", "1",
           "--device", "cpu", "--out", str(tmp_path / "g.json"), "--set", "runner.no_such_key=1"]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert done.returncode == 2 and "no_such_key" in done.stderr
    assert not (tmp_path / "g.json").exists()
