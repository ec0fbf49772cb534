"""The deploy groups' tables (velocity, rough) from constructed final evaluations, and what a
compact summary keeps of them."""

import pytest

from lap_warp.learn.velocity_eval import shortfalls
from lap_warp.reproduce import deploy_tables, summary


def velocity(rms_vx, falls_on, push, episodes=256):
    sets = {
        "nominal": {"episodes": episodes, "fall_share": 0.0, "survival": 1.0,
                    "track_rms": {"vx": rms_vx, "vy": 0.05, "wz": 0.12}, "power_w": 200.0},
        "randomised": {"episodes": episodes, "fall_share": falls_on / episodes, "survival": 1 - falls_on / episodes,
                       "track_rms": {"vx": rms_vx, "vy": 0.06, "wz": 0.15}},
        "push": {"episodes": episodes, "fall_share": 1 - push, "survival": push, "track_rms": {"vx": 0.1}},
    }
    sets["nominal"]["by_command"] = [{"command": [0.5, 0.0, 0.0], "rms": [0.1, 0.0, 0.1]}] * 36
    return sets


def run(task, seed, v=None, terrain=None):
    final = {"iteration": 999, "task_return": 950.0, "fall_share": 0.0, "walks": True}
    final |= ({"velocity": v} if v else {}) | ({"terrain": terrain} if terrain else {})
    return {"group": "velocity", "budget": "4096x1000", "task": task, "seed": seed, "num_envs": 4096,
            "evals": [{"iteration": 499, "task_return": 900.0}, final]}


def test_the_bar_and_what_falls_short_of_it():
    assert shortfalls(velocity(0.1, 0, 0.97)) == []
    short = shortfalls(velocity(0.2, 3, 0.9))
    assert short == ["rms vx 0.200 > 0.15", "3 of 256 fell (randomised)", "push survival 90.0 % < 95 %"]
    assert shortfalls({}) == ["rms vx - > 0.15", "rms wz - > 0.3", "push survival - % < 95 %"]


def test_the_velocity_table_pools_the_episodes_and_counts_the_seeds_that_meet_the_bar():
    data = {"runs": [run("a1_velocity", 0, velocity(0.10, 0, 0.97)), run("a1_velocity", 1, velocity(0.14, 2, 0.96)),
                     run("a1_velocity_latent", 0, velocity(0.3, 0, 0.99)), run("a1_flat", 0)]}
    table = deploy_tables.velocity_table(data)
    rows = {line.split(" | ")[0].strip("| "): line for line in table.splitlines()[2:]}
    assert set(rows) == {"a1_velocity", "a1_velocity_latent"}  # a run without velocity figures has no row
    cells = [c.strip() for c in rows["a1_velocity"].strip("|").split("|")]
    assert cells[1] == "2" and cells[2] == "0.120 ± 0.028"  # rms vx: mean ± sample std over the seeds
    assert cells[5] == "0.0 [0.0, 0.7]"  # randomisation off: 0 of 512 fell
    assert cells[6].startswith("0.4 [")  # on: 2 of 512 pooled
    assert cells[7].startswith("96.5 [") and cells[8] == "200 ± 0" and cells[9] == "1 of 2"
    assert rows["a1_velocity_latent"].endswith("| 0 of 1 |")
    assert deploy_tables.velocity_table({"runs": [run("a1_flat", 0)]}) is None


def test_the_terrain_table():
    climb = {"stairs_up": {"episodes": 60, "crossed": 0.9}, "episodes": 120, "crossed": 0.85, "ci_low": 0.78,
             "ci_high": 0.9}
    terrain = {"grid": {"episodes": 256, "crossed": 0.7, "by_type": {"flat": {"episodes": 32, "crossed": 1.0,
                                                                               "levels": {"0": {}}}}},
               "climb": climb, "level_reached": {"mean": 4.5, "by_type": {"flat": 6.0}}}
    data = {"runs": [run("a1_rough", 0, terrain=terrain), run("a1_rough", 1, terrain=terrain)]}
    line = deploy_tables.terrain_table(data).splitlines()[2]
    assert line == "| a1_rough | 2 | 70.0 ± 0.0 | 85.0 [79.9, 89.0] | 4.50 ± 0.00 |"
    # The compact record keeps the figures, not the per-level and per-command tables.
    kept = summary.compact_run(run("a1_rough", 0, velocity(0.1, 0, 0.97), terrain), {"date": "2026-12-24"})
    final = kept["evals"][-1]
    assert "by_command" not in final["velocity"]["nominal"] and final["velocity"]["push"]["survival"] == 0.97
    assert "levels" not in final["terrain"]["grid"]["by_type"]["flat"] and final["terrain"]["climb"] == climb
    assert final["task_return"] == pytest.approx(950.0)


def test_run_folders_summarise_as_a_grid_s_runs(tmp_path):
    import json

    import yaml

    from lap_warp.errors import LapWarpError

    folders = []
    for seed in (1, 2):
        folder = tmp_path / f"run{seed}"
        folder.mkdir()
        (folder / "config.yaml").write_text(yaml.safe_dump(
            {"task": "a1_velocity", "env": {"num_envs": 4096, "seed": seed}, "runner": {"num_steps_per_env": 24}}))
        final = {"iteration": 999, "env_steps": 98304000, "episodes": 256, "task_return": 950.0 + seed,
                 "fall_share": 0.0, "walks": True, "velocity": velocity(0.1, seed, 0.97)}
        (folder / "eval.jsonl").write_text(json.dumps({"iteration": 99, "task_return": 300.0}) + "\n"
                                           + json.dumps(final) + "\n")
        (folder / "progress.jsonl").write_text(json.dumps({"iteration": 0, "time": 1798122015.7}) + "\n")
        folders.append(str(folder))
    out = tmp_path / "velocity.json"
    common = ["--group", "velocity", "--budget", "4096x1000", "--card", "NVIDIA H200", "--commit", "abc1234"]
    with pytest.raises(LapWarpError, match="--rows names 1 rows for 2 run folders"):
        summary.main(["runs", *folders, *common, "--rows", "a", "--out", str(out)])
    with pytest.raises(LapWarpError, match=r"no config.yaml \(not a train.py run folder"):
        summary.main(["runs", *folders, str(tmp_path), *common, "--out", str(out)])
    assert not out.exists()  # nothing written before every folder is read
    summary.main(["runs", *folders, *common, "--out", str(out)])
    data = summary.load_summaries([out])[("velocity", "4096x1000")]
    first = data["runs"][0]
    assert {k: first[k] for k in ("task", "seed", "num_envs", "iterations", "steps_per_iteration", "card", "commit",
                                  "date")} == {"task": "a1_velocity", "seed": 1, "num_envs": 4096, "iterations": 1000,
                                               "steps_per_iteration": 98304, "card": "NVIDIA H200",
                                               "commit": "abc1234", "date": "2026-12-24 14:20"}
    assert [e["iteration"] for e in first["evals"]] == [99, 999]
    assert "by_command" not in first["evals"][-1]["velocity"]["nominal"]
    rows = deploy_tables.velocity_table(data).splitlines()
    assert rows[2].startswith("| a1_velocity | 2 | 0.100 ± 0.000 |") and rows[2].endswith("| 0 of 2 |")
