"""A bad size, count or duplicate on a tool's command line is refused in one
line before any world is built or any file is written."""

import pytest

from lap_warp.errors import LapWarpError
from lap_warp.tools import bench, sweep

BENCH = ["--task", "a1_flat", "--device", "cpu"]
SWEEP = ["--tasks", "a1_flat", "--device", "cpu"]


@pytest.mark.parametrize("argv, message", [
    (BENCH + ["--steps", "0"], "--steps must be >= 1, got 0"),
    (BENCH + ["--train_iterations", "0"], "--train_iterations must be >= 1, got 0"),
    (BENCH + ["--warmup_steps", "-1"], "--warmup_steps must be >= 0, got -1"),
    (BENCH + ["--num_envs", "4", "0"], "--num_envs must be >= 1, got 0"),  # not after the 4 worlds are measured
    (BENCH + ["--repeats", "0"], "--repeats must be >= 1, got 0"),
])
def test_bench_refuses_a_bad_count(tmp_path, argv, message):
    out = tmp_path / "bench.json"
    with pytest.raises(LapWarpError, match=message):
        bench.main(argv + ["--json", str(out)])
    assert not out.exists()


@pytest.mark.parametrize("argv, message", [
    (SWEEP + ["--num_envs", "2", "--max_iterations", "0"], "--max_iterations must be >= 1, got 0"),
    (SWEEP + ["--num_envs", "0", "--max_iterations", "1"], "--num_envs must be >= 1, got 0"),
    (SWEEP + ["--num_envs", "2", "--env_steps", "-4"], "--env_steps must be a positive number, got -4"),
    (SWEEP + ["--num_envs", "2", "--env_steps", "nan"], "--env_steps must be a positive number, got nan"),
    (SWEEP + ["--num_envs", "2", "--env_steps", "100", "--seeds", "1", "1", "2"], r"--seeds names \[1\] more than once"),
    (["--tasks", "a1_flat", "a1_flat", "--num_envs", "2", "--max_iterations", "1"], "--tasks names .* more than once"),
])
def test_sweep_refuses_a_bad_count_or_a_repeated_run(tmp_path, argv, message, capsys):
    out = tmp_path / "grid.json"
    with pytest.raises(LapWarpError, match=message):
        sweep.main(argv + ["--out", str(out), "--log_root", str(tmp_path / "logs")])
    assert not out.exists() and not (tmp_path / "logs").exists()
    assert capsys.readouterr().out == ""  # no run was announced
