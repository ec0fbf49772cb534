"""The benchmark runs end to end on the CPU and reports its table (not its speed)."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_bench_prints_table_and_writes_json(tmp_path):
    out = tmp_path / "bench.json"
    r = subprocess.run(
        [sys.executable, "-m", "lap_warp.bench", "--task", "a1_flat_latent", "--device", "cpu",
         "--num_envs", "2", "3", "--steps", "3", "--warmup_steps", "2", "--train_iterations", "1",
         "--set", "runner.num_steps_per_env=2", "runner.hidden_dims=[16, 16]", "--json", str(out)],
        capture_output=True, text=True, cwd=ROOT, timeout=600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    assert "lap-warp benchmark: task a1_flat_latent on cpu" in r.stdout
    table = r.stdout.split("lap-warp benchmark")[1].splitlines()
    assert "env steps/s" in table[1] and "train st/s" in table[1]
    rows = [line.split() for line in table[3:5]]
    assert [row[0] for row in rows] == ["2", "3"]
    assert "ms per control step" in r.stdout
    data = json.loads(out.read_text())
    assert data["meta"]["task"] == "a1_flat_latent" and len(data["results"]) == 2
    assert data["meta"]["commit"] and "--num_envs" in data["meta"]["argv"]
    for result, n in zip(data["results"], (2, 3)):
        assert result["num_envs"] == n
        assert result["env_steps_per_s"] > 0 and result["train_steps_per_s"] > 0
        assert 0 < result["contacts_per_world"] <= result["nconmax"]
        assert result["rows_per_world_max"] <= result["njmax"]
        assert result["physics_share"] is None  # device events exist only on a GPU
