"""The grid runner writes real training curves; the report's tables are the
means and spreads of those curves, and it refuses to merge what differs."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from lap_warp.errors import LapWarpError
from lap_warp.paths import source_commit
from lap_warp.tools import report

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
    assert cells[4] == f"{np.mean(per_seed):.3f} ± {np.std(per_seed, ddof=1):.3f}"  # the sample std
    assert cells[5] == f"{np.mean([a[-2:].mean(), (a + 0.2)[-2:].mean()]):.3f} ± 0.141"  # 0.2 / sqrt(2)
    # One seed: its value, with no spread claimed.
    single = report.table({"meta": {"num_envs": 8}, "runs": [fake_run("t", 0, a)]}, "task_per_step")
    cells = [c.strip() for c in single.splitlines()[2].split("|")[1:-1]]
    assert cells[1] == "1" and cells[4] == f"{a[inside].mean():.3f}" and "±" not in single.splitlines()[2]
    # A metric a task never logged (PPO's style reward) is "-", not a nan.
    plain = [fake_run("t", s, a) for s in range(2)]
    for r in plain:
        del r["curves"]["style_per_step"]
    row = report.table({"meta": {"num_envs": 8}, "runs": plain}, "style_per_step").splitlines()[2]
    assert [c.strip() for c in row.split("|")[1:-1]][2:] == ["-"] * len(report.POINTS)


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


def _sweep_args(tmp_path, out, *args) -> list[str]:
    return ["--tasks", "a1_flat", "--num_envs", "4", "--device", "cpu", "--log_root", str(tmp_path / "logs"),
            "--out", str(out), *args, "--set", "runner.num_steps_per_env=4", "runner.hidden_dims=[32, 32]",
            "eval.num_envs=2", "env.episode_length=10"]


def sweep(tmp_path, out, *args):
    cmd = [sys.executable, "-m", "lap_warp.tools.sweep", *_sweep_args(tmp_path, out, *args)]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=600)


def sweep_in_process(tmp_path, out, *args) -> None:
    from lap_warp.tools import sweep as sweep_tool

    sweep_tool.main(_sweep_args(tmp_path, out, *args))


def test_sweep_writes_curves_of_real_runs_and_report_plots_them(tmp_path, capsys):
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
    # Its whole-episode evaluations: at 10, 25 and 50 % (all iteration 0 of 2) and at the end.
    assert [e["iteration"] for e in run["evals"]] == [0, 1]
    assert all(e["episodes"] == 2 and 0 < e["task_return"] <= 10 for e in run["evals"])

    png = tmp_path / "grid.png"
    report.main([str(out), "--plot", str(png)])
    shown = capsys.readouterr().out
    assert "| a1_flat | 1 |" in shown and png.stat().st_size > 10_000
    assert shown.index("task return per episode") < shown.index("task_per_step (training")

    # A grid file is never overwritten by accident; --resume runs only what it lacks.
    with pytest.raises(LapWarpError, match="--resume"):
        sweep_in_process(tmp_path, out, "--seeds", "0", "1", "--max_iterations", "2")
    with pytest.raises(LapWarpError, match="max_iterations is 2"):
        sweep_in_process(tmp_path, out, "--seeds", "0", "1", "--max_iterations", "3", "--resume")
    resumed = sweep(tmp_path, out, "--seeds", "0", "1", "--max_iterations", "2", "--resume")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert "a1_flat seed 0: in" in resumed.stdout and resumed.stdout.count("iterations x 4 envs") == 1
    runs = json.loads(out.read_text())["runs"]
    assert [(r["task"], r["seed"]) for r in runs] == [("a1_flat", 0), ("a1_flat", 1)]
    assert runs[0] == run  # the earlier run is kept as it was


def test_a_cut_run_is_continued_from_its_checkpoint_with_the_budgets_evaluations(tmp_path):
    """A sweep run stopped after 2 of its 4 iterations (its folder holds model_1.pt) is
    continued by --resume in the same folder, and evaluated where an uncut run is."""
    from lap_warp.cli import run_training

    run_training(["--task", "a1_flat", "--seed", "0", "--num_envs", "4", "--device", "cpu", "--max_iterations", "2",
                   "--run_name", "sweep_s0_n4", "--log_root", str(tmp_path / "logs"),
                   "--set", "runner.num_steps_per_env=4", "runner.hidden_dims=[32, 32]", "eval.num_envs=2",
                   "env.episode_length=10"])
    (cut,) = (tmp_path / "logs" / "a1_flat").iterdir()
    out = tmp_path / "grid.json"
    done = sweep(tmp_path, out, "--seeds", "0", "--max_iterations", "4", "--resume")
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"continuing {cut}" in done.stdout
    (run,) = json.loads(out.read_text())["runs"]
    assert Path(run["run_dir"]) == cut and (cut / "model_3.pt").is_file()
    assert run["continued_at"] == 2  # its wall time is the last piece's: the report leaves it out
    assert run["commit"] == source_commit()  # both pieces ran this code: named once
    first_piece = torch.load(cut / "model_1.pt", weights_only=False)
    assert first_piece["commits"] == [source_commit()]
    # Training time goes on from the first piece's: the walking point's seconds are the whole run's.
    first_piece_s = first_piece["train_time_s"]
    assert first_piece_s > 0 and run["evals"][-1]["train_time_s"] > first_piece_s
    assert torch.load(cut / "model_3.pt", weights_only=False)["train_time_s"] >= run["evals"][-1]["train_time_s"]
    assert "| - (0 of 1 runs;" in report.throughput(json.loads(out.read_text()))
    # 10, 25, 50 and 100 % of 4 iterations: after iterations 0, 1 and 3, as a run never cut.
    assert [e["iteration"] for e in run["evals"]] == [0, 1, 3]
    assert [i for i, _ in run["curves"]["task_per_step"]][-1] == 3


def test_wall_time_counts_only_runs_made_in_one_piece():
    runs = [fake_run("t", 0, [0.1, 0.2]), fake_run("t", 1, [0.1, 0.2]), fake_run("u", 0, [0.1, 0.2])]
    runs[0]["wall_s"], runs[1]["wall_s"], runs[2]["wall_s"] = 300.0, 2.0, 5.0
    runs[1]["continued_at"] = runs[2]["continued_at"] = 1
    rows = report.throughput({"meta": {}, "runs": runs}).splitlines()[2:]
    assert rows[0].startswith("| t | ") and rows[0].endswith(" | 300 (1 of 2 runs; the others were continued after a cut) |")
    assert rows[1].startswith("| u | ") and rows[1].endswith(" | - (0 of 1 runs; the others were continued after a cut) |")


def test_sweep_rejects_a_bad_override_before_running(tmp_path):
    cmd = [sys.executable, "-m", "lap_warp.tools.sweep", "--tasks", "a1_flat", "--num_envs", "4", "--max_iterations", "1",
           "--device", "cpu", "--out", str(tmp_path / "g.json"), "--set", "runner.no_such_key=1"]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert done.returncode == 2 and "no_such_key" in done.stderr
    assert not (tmp_path / "g.json").exists()


def with_evals(run, walks_from=None, returns=None):
    """``run`` with an evaluation at each point of its budget; it walks from the evaluation ``walks_from`` on."""
    points = sorted({max(1, round(p * run["iterations"])) - 1 for p in report.POINTS})
    returns = returns or [100.0 * (k + 1) for k in range(len(points))]
    run["evals"] = [{"iteration": it, "env_steps": (it + 1) * run["steps_per_iteration"], "train_time_s": 2.0 * (it + 1),
                     "task_return": returns[k], "style_return": returns[k] / 2, "fall_share": 0.5 if k < 2 else 0.0,
                     "walks": walks_from is not None and k >= walks_from}
                    for k, it in enumerate(points)]
    return run


def test_report_tables_the_returns_and_marks_the_walking_point():
    runs = [with_evals(fake_run("t", 0, [0.1] * 20), walks_from=2),
            with_evals(fake_run("t", 1, [0.1] * 20), walks_from=None, returns=[300.0, 400.0, 500.0, 600.0])]
    data = {"meta": {"num_envs": 8}, "runs": runs}
    cells = [c.strip() for c in report.eval_table(data, "task_return").splitlines()[2].split("|")[1:-1]]
    # The points of 20 iterations are iterations 1, 4, 9 and 19; seed 0 scores 100..400, seed 1 300..600.
    # Their sample std (ddof 1): 200 / sqrt(2).
    assert cells[:2] == ["t", "2"] and cells[2] == "200.0 ± 141.4" and cells[5] == "500.0 ± 141.4"
    falls = report.eval_table(data, "fall_share", 100.0).splitlines()[2]
    assert "50.0 ± 0.0" in falls and falls.rstrip(" |").endswith("0.0 ± 0.0")
    walk = report.walk_table(data).splitlines()[2]
    # Seed 0 first walks at its third evaluation: iteration 9, 10 x 32 env steps, 20 s of training.
    assert "| 1 of 2 |" in walk and "s0: 9 / 0.00 / 20" in walk and "s1: never" in walk
    assert report.first_walk(runs[0])["iteration"] == 9 and report.first_walk(runs[1]) is None


@pytest.mark.parametrize("content, message", [
    (None, "no such file"),
    ("# a README\n", "not JSON (line 1"),
    ('{"runs": []}', "not a sweep's results"),
])
def test_report_refuses_a_file_that_is_not_a_sweep_in_one_line(tmp_path, capsys, content, message):
    from lap_warp.cli_args import run_main

    path = tmp_path / "sweep.json"
    if content is not None:
        path.write_text(content)
    with pytest.raises(SystemExit) as e:
        run_main(lambda: report.main([str(path)]))
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}: {message}") and err.count("\n") == 1


def test_a_plots_axes_hold_negative_returns_and_the_expert_line():
    """The least range of a panel widens to show every value, and a reference is drawn as a line;
    a metric no run logged gets no panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [fake_run("halfcheetah", s, [-0.3, -0.1, 0.2]) for s in range(2)]
    for r in runs:
        r["evals"] = [{"iteration": i, "env_steps": (i + 1) * 256, "task_return": v}
                      for i, v in enumerate((-190.0, 40.0, 560.0))]
        del r["curves"]["style_per_step"]
    data = {"meta": {"num_envs": 8}, "runs": runs}
    fig, ax = plt.subplots()
    report._panel(ax, data, lambda r: report.eval_curve(r, "task_return"), "return", (0, None), False,
                  references=[("expert (1335)", 1335.5)])
    bottom, top = ax.get_ylim()
    assert bottom < -190.0 and top >= 1335.5
    assert [line.get_label() for line in ax.get_lines()][-1] == "expert (1335)"
    ax.cla()
    report._panel(ax, {"meta": {}, "runs": [fake_run("a1", 0, [0.2, 0.4])]},
                  lambda r: report.curve(r, "task_per_step"), "task", (0, 1), True)
    assert ax.get_ylim() == (0.0, 1.0)  # within the least range: kept as it is
    ax.cla()
    styled = {"meta": {}, "runs": [fake_run("a1", 0, [0.2, 0.4]), fake_run("a1_style", 0, [0.3, 0.5])]}
    del styled["runs"][0]["curves"]["style_per_step"]
    report._panel(ax, styled, lambda r: report.curve(r, "style_per_step"), "style", (0, 1), True)
    assert [line.get_color() for line in ax.get_lines()] == ["C1"]  # the second task's colour, as elsewhere
    ax.cla()
    falls = [fake_run("a1", s, [0.2, 0.4]) for s in range(3)]
    for r, share in zip(falls, (0.9, 0.0, 0.0)):  # 30 ± 52 % (sample std): the band would reach -22 %
        r["evals"] = [{"iteration": 0, "env_steps": 256, "fall_share": share},
                      {"iteration": 1, "env_steps": 512, "fall_share": share}]
    report._panel(ax, {"meta": {}, "runs": falls}, lambda r: report.eval_curve(r, "fall_share", 100.0), "falls",
                  (0, 100), False, bounds=(0, 100))
    assert ax.get_ylim() == (0.0, 100.0)
    band = ax.collections[0].get_paths()[0].vertices[:, 1]
    assert band.min() == pytest.approx(0.0) and band.max() == pytest.approx(30.0 + np.std([90.0, 0.0, 0.0], ddof=1))
    plt.close(fig)
    assert not report._has_curve(data, "style_per_step") and report._has_curve(data, "task_per_step")


def test_report_draws_a_reference_line_and_refuses_a_bad_one_before_writing(tmp_path, capsys, monkeypatch):
    from lap_warp.cli_args import run_main

    run = with_evals(fake_run("humanoid", 0, [0.1] * 20))
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps({"meta": {"num_envs": 8}, "runs": [run]}))
    for bad, message in (("expert", "expected LABEL=VALUE"), ("expert=fast", "expected LABEL=VALUE"),
                         ("=8996", "expected LABEL=VALUE")):
        with pytest.raises(SystemExit) as e:
            run_main(lambda bad=bad: report.main([str(path), "--plot", str(tmp_path / "bad.png"), "--reference", bad]))
        err = capsys.readouterr().err
        assert e.value.code == 2 and message in err and err.count("\n") == 1
    with pytest.raises(SystemExit):
        run_main(lambda: report.main([str(path), "--reference", "expert=8996"]))
    assert "give --plot too" in capsys.readouterr().err
    assert not (tmp_path / "bad.png").exists()

    drawn = []
    original = report._panel
    def spy(ax, data, series, ylabel, ylim, smooth_it, references=(), bounds=None):
        drawn.append(list(references))
        original(ax, data, series, ylabel, ylim, smooth_it, references, bounds)
    monkeypatch.setattr(report, "_panel", spy)
    report.main([str(path), "--plot", str(tmp_path / "good.png"), "--reference", "expert (8996)=8996.0"])
    assert (tmp_path / "good.png").stat().st_size > 0
    assert drawn[0] == [("expert (8996)", 8996.0)] and all(r == [] for r in drawn[1:])


def test_sweep_takes_ray_flags_only_with_the_ray_backend(tmp_path):
    from lap_warp.tools import sweep

    for flags in (["--address", "auto"], ["--capacity", "4"], ["--mps", "on"]):
        with pytest.raises(LapWarpError, match="--backend ray"):
            sweep.main(["--tasks", "a1_flat", "--num_envs", "4", "--max_iterations", "1",
                        "--out", str(tmp_path / "g.json"), *flags])
    assert not (tmp_path / "g.json").exists()
