"""Multi-GPU set-up: ranks, devices and seeds (rsl-rl's multi-GPU path needs NCCL and GPUs)."""

import pytest

from lap_warp.errors import LapWarpError
from lap_warp.learn.distributed import rank_setup


def env(rank, local_rank, world):
    return {"RANK": str(rank), "LOCAL_RANK": str(local_rank), "WORLD_SIZE": str(world)}


def test_each_rank_has_its_gpu_and_seed():
    setups = [rank_setup(environ=env(r, r, 4)) for r in range(4)]
    assert [s.device for s in setups] == ["cuda:0", "cuda:1", "cuda:2", "cuda:3"]
    assert [s.seed(7) for s in setups] == [7, 8, 9, 10]
    assert [s.is_main for s in setups] == [True, False, False, False]
    assert all(s.world_size == 4 for s in setups)


def test_needs_torchrun_environment():
    with pytest.raises(LapWarpError, match="torchrun"):
        rank_setup(environ={"RANK": "0"})


def test_device_must_match_local_rank():
    assert rank_setup(device="cuda:1", environ=env(1, 1, 2)).device == "cuda:1"
    with pytest.raises(LapWarpError, match="cuda:1"):
        rank_setup(device="cuda:0", environ=env(1, 1, 2))


def test_bad_ranks_rejected():
    with pytest.raises(LapWarpError, match="outside"):
        rank_setup(environ=env(2, 0, 2))
    with pytest.raises(LapWarpError, match="integers"):
        rank_setup(environ={"RANK": "a", "LOCAL_RANK": "0", "WORLD_SIZE": "2"})


def test_train_refuses_distributed_without_torchrun(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    r = subprocess.run([sys.executable, "train.py", "--task", "a1_flat", "--distributed", "--log_root", str(tmp_path)],
                       capture_output=True, text=True, cwd=root, timeout=300)
    assert r.returncode == 2 and "torchrun" in r.stderr
    assert not any(tmp_path.iterdir())  # nothing written
