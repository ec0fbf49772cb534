"""The benchmark runs end to end on the CPU and reports its table (not its speed)."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_bench_prints_table_and_writes_json(tmp_path):
    out = tmp_path / "bench.json"
    r = subprocess.run(
        [sys.executable, "-m", "lap_warp.tools.bench", "--task", "a1_flat_latent", "--device", "cpu",
         "--num_envs", "2", "3", "--repeats", "2", "--steps", "3", "--warmup_steps", "2", "--train_iterations", "1",
         "--set", "runner.num_steps_per_env=2", "runner.hidden_dims=[16, 16]", "--json", str(out)],
        capture_output=True, text=True, cwd=ROOT, timeout=600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    assert "lap-warp benchmark: task a1_flat_latent on cpu" in r.stdout
    table = r.stdout.split("lap-warp benchmark")[1].splitlines()
    assert "env steps/s" in table[1] and "train st/s" in table[1]
    rows = [line.split() for line in table[3:7]]
    assert [row[0] for row in rows] == ["2", "3", "2", "3"]
    assert "ms per control step" in r.stdout
    data = json.loads(out.read_text())
    assert data["meta"]["task"] == "a1_flat_latent" and len(data["results"]) == 4
    assert data["meta"]["commit"] and "--num_envs" in data["meta"]["argv"]
    assert [(r["num_envs"], r["repeat"]) for r in data["results"]] == [(2, 0), (3, 0), (2, 1), (3, 1)]
    spread = r.stdout.split("run-to-run spread")[1].splitlines()[1:3]
    assert [line.split()[0] for line in spread] == ["2", "3"] and "env_steps_per_s" in spread[0]
    for result, n in zip(data["results"], (2, 3, 2, 3)):
        assert result["num_envs"] == n
        assert result["env_steps_per_s"] > 0 and result["train_steps_per_s"] > 0
        assert 0 < result["contacts_per_world"] <= result["nconmax"]
        assert result["rows_per_world_max"] <= result["njmax"]
        assert result["physics_share"] is None  # device events exist only on a GPU
        assert 50 < result["torch_calls_per_step"] < 2000


def test_spread_over_repeats():
    from lap_warp.tools.bench import spread

    rows = [{"num_envs": n, "env_steps_per_s": v, "train_steps_per_s": 2 * v, "physics_share": None,
             "train_over_env": 0.5} for n, v in ((8, 100.0), (16, 10.0), (8, 300.0))]
    figures = spread(rows)
    assert list(figures) == [8, 16]
    assert figures[8]["env_steps_per_s"] == (200.0, 100.0, 100.0, 300.0)
    assert figures[8]["train_steps_per_s"][0] == 400.0 and "physics_share" not in figures[8]
    assert figures[16]["env_steps_per_s"] == (10.0, 0.0, 10.0, 10.0)


def test_a_policy_time_below_the_noise_is_marked_not_printed_negative(capsys):
    from lap_warp.tools.bench import print_table

    row = {"num_envs": 4, "env_steps_per_s": 100.0, "physics_share": None, "physics_substeps_per_s_in_step": None,
           "train_steps_per_s": 90.0, "train_over_env": 0.9, "train_learn_share": 0.2, "contacts_per_world": 5.0,
           "nconmax": 95, "rows_per_world_max": 40, "njmax": 330, "solver_limit_share": 0.0,
           "solver_iterations_mean": 3.0, "solver_iterations_max": 5, "startup_s": 1.0, "update": "PPO",
           "ms_per_step": {"physics": None, "task": None, "env_step": 10.0, "policy_and_storage": 1.25,
                           "ppo_update": 2.0}}
    print_table([row], "a1_flat", "cpu")
    out = capsys.readouterr().out
    assert "   1.250 |" in out and "<0*" not in out and "below the two timings' noise" not in out
    row["ms_per_step"]["policy_and_storage"] = -1.332
    print_table([row], "a1_flat", "cpu")
    out = capsys.readouterr().out
    assert "-1.332" not in out and "<0*" in out and "below the two timings' noise" in out
