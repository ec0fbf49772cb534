"""The grid's private MPS daemon, with a stand-in control program (this machine has no NVIDIA driver)."""

from __future__ import annotations

import os
import stat
import sys
from pathlib import Path

import pytest

from lap_warp.errors import LapWarpError
from lap_warp.reproduce import groups, main, scheduler
from lap_warp.tools import mps


def _fake_control(folder: Path, exit_code: int = 0) -> Path:
    """An ``nvidia-cuda-mps-control`` that records its arguments, stdin and pipe folder, one line a call."""
    folder.mkdir(parents=True, exist_ok=True)
    record = folder / "calls.txt"
    script = folder / mps.CONTROL
    script.write_text(f"""#!/bin/sh
line="$* | $CUDA_MPS_PIPE_DIRECTORY"
[ "$1" = "-d" ] || line="$(cat) | $CUDA_MPS_PIPE_DIRECTORY"
echo "$line" >> {record}
[ {exit_code} = 0 ] || echo "cannot open the pipe" >&2
exit {exit_code}
""")
    script.chmod(script.stat().st_mode | stat.S_IEXEC)
    return record


def test_the_mode_decides_and_on_fails_plainly(monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))  # no control program
    assert not mps.wanted("off", True, 12)
    assert not mps.wanted("auto", True, 12)  # not there: plain
    assert not mps.wanted("auto", False, 12)
    with pytest.raises(LapWarpError, match="not on PATH"):
        mps.wanted("on", True, 12)
    with pytest.raises(LapWarpError, match="needs a CUDA device"):
        mps.wanted("on", False, 12)
    _fake_control(tmp_path)
    assert mps.wanted("auto", True, 12) and mps.wanted("on", True, 1)
    assert not mps.wanted("auto", True, 1)  # one job at a time gains nothing


def test_the_daemon_is_private_quit_at_the_end_and_the_environment_restored(monkeypatch, tmp_path):
    record = _fake_control(tmp_path / "bin")
    monkeypatch.setenv("PATH", f"{tmp_path / 'bin'}{os.pathsep}{os.environ['PATH']}")
    monkeypatch.setenv("CUDA_MPS_PIPE_DIRECTORY", "/earlier")
    monkeypatch.delenv("CUDA_MPS_LOG_DIRECTORY", raising=False)
    with mps.Daemon() as daemon:
        pipe = Path(os.environ["CUDA_MPS_PIPE_DIRECTORY"])
        assert pipe.is_dir() and pipe.parent == daemon.root and Path(os.environ["CUDA_MPS_LOG_DIRECTORY"]).is_dir()
    assert os.environ["CUDA_MPS_PIPE_DIRECTORY"] == "/earlier" and "CUDA_MPS_LOG_DIRECTORY" not in os.environ
    assert not pipe.exists()
    assert record.read_text().splitlines() == [f"-d | {pipe}", f"quit | {pipe}"]  # started, then quit, its own


def test_a_daemon_that_does_not_start_is_a_one_line_error(monkeypatch, tmp_path):
    _fake_control(tmp_path, exit_code=1)
    monkeypatch.setenv("PATH", f"{tmp_path}{os.pathsep}{os.environ['PATH']}")
    monkeypatch.delenv("CUDA_MPS_PIPE_DIRECTORY", raising=False)
    with pytest.raises(LapWarpError, match=r"did not start .*exited 1: cannot open the pipe.*--mps off"):
        mps.Daemon().start()
    assert "CUDA_MPS_PIPE_DIRECTORY" not in os.environ


def test_jobs_started_under_the_daemon_inherit_its_pipe(monkeypatch, tmp_path):
    _fake_control(tmp_path / "bin")
    monkeypatch.setenv("PATH", f"{tmp_path / 'bin'}{os.pathsep}{os.environ['PATH']}")
    code = "import os; print('pipe', os.environ.get('CUDA_MPS_PIPE_DIRECTORY'))"
    monkeypatch.setattr(scheduler, "command", lambda job, out, device: [sys.executable, "-c", code])
    monkeypatch.setattr(scheduler, "collect", lambda job, out, wall_s, ran_on=None: True)
    job = groups.Job("main", "2M", "probe", "a1_flat", 0, 512, max_iterations=1)
    with mps.Daemon():
        pipe = os.environ["CUDA_MPS_PIPE_DIRECTORY"]
        run = scheduler.Scheduler(tmp_path / "grid", [job], 1, None, None, log=lambda s: None, under_mps=True)
        run.run(poll_s=0.05)
    assert run.done == [job]
    assert (tmp_path / "grid" / "logs" / "main/2M/probe_s0.log").read_text().splitlines()[-1] == f"pipe {pipe}"


def test_the_table_under_mps_expects_small_runs_faster():
    job = groups.Job("main", "2M", "a1_flat", "a1_flat", 0, 512, env_steps=2e6)
    assert scheduler.expected_s(job, {}, under_mps=True) < scheduler.expected_s(job, {})


def test_mps_on_without_a_gpu_fails_before_anything_is_written(tmp_path):
    out = tmp_path / "grid"
    with pytest.raises(LapWarpError, match="--mps on needs a CUDA device"):
        main(["--out", str(out), "--only", "main", "--device", "cpu", "--mps", "on"])
    assert not out.exists()
