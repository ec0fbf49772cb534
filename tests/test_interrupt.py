"""Stopping training: SIGINT / SIGTERM save a checkpoint that resumes; SIGKILL
leaves only files that load (checkpoints and config.yaml are atomic)."""

import dataclasses
import os
import random
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
import yaml

ROOT = Path(__file__).resolve().parent.parent
FAST = ["--task", "a1_flat", "--device", "cpu", "--num_envs", "4",
        "--set", "runner.num_steps_per_env=4", "runner.hidden_dims=[32, 32]", "eval.num_envs=0"]


def start(log_root: Path, *args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-u", str(ROOT / "train.py"), *FAST, *args, "--log_root", str(log_root)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)


def wait_for_line(proc: subprocess.Popen, prefix: str, timeout: float = 300) -> list[str]:
    """stdout's lines up to the first that starts with ``prefix``."""
    lines, deadline = [], time.time() + timeout
    while time.time() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if line.startswith(prefix):
            return lines
    proc.kill()
    raise AssertionError(f"no line starting with {prefix!r}; stdout: {''.join(lines)[-2000:]}; "
                         f"stderr: {proc.stderr.read()[-2000:]}")


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_saves_a_checkpoint_that_resumes(signum, tmp_path):
    proc = start(tmp_path, "--max_iterations", "1000", "--set", "runner.save_interval=1000")
    wait_for_line(proc, "it    2/1000")
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 128 + signum, err[-2000:]
    run_dir = next((tmp_path / "a1_flat").iterdir())
    saved = sorted(run_dir.glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))
    assert [p.name for p in saved][0] == "model_0.pt" and len(saved) == 2  # the first save, and the stop's
    stopped_at = int(saved[-1].stem.split("_")[1])
    assert stopped_at >= 2 and f"checkpoint {saved[-1]}" in err and "Traceback" not in err
    assert torch.load(saved[-1], weights_only=False)["iter"] == stopped_at
    assert not list(run_dir.glob(".*tmp*"))
    assert not (run_dir / "finished.json").exists()  # a stopped run is no "latest" for play.py
    if signum != signal.SIGTERM:
        return
    resumed = subprocess.run([sys.executable, str(ROOT / "train.py"), *FAST, "--max_iterations", "1",
                              "--resume", "latest", "--log_root", str(tmp_path)],
                             capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert f"resumed from {saved[-1]} at iteration {stopped_at + 1}" in resumed.stdout
    assert (run_dir / f"model_{stopped_at + 1}.pt").is_file()
    assert f"latest: {saved[-1]} (the newest run, unfinished)" in resumed.stdout
    assert (run_dir / "finished.json").is_file()  # the resumed piece ended as asked


def tensorboard_records(path: Path) -> tuple[int, bool]:
    """(complete records, whether a truncated one ends the file) of a TFRecord file:
    each record is a length (8 bytes), its CRC (4), the data and its CRC (4);
    every complete record must hold an Event."""
    from tensorboard.compat.proto.event_pb2 import Event

    data, at, complete = path.read_bytes(), 0, 0
    while at < len(data):
        if at + 12 > len(data):
            return complete, True
        (length,) = struct.unpack("<Q", data[at : at + 8])
        if at + 12 + length + 4 > len(data):
            return complete, True
        Event.FromString(data[at + 12 : at + 12 + length])
        at += 12 + length + 4
        complete += 1
    return complete, False


def test_sigkill_at_random_points_leaves_files_that_load(tmp_path):
    rng = random.Random()
    seed = rng.randrange(10**6)
    rng.seed(seed)
    delays, records = [], 0
    for attempt in range(3):
        resume = ["--resume", "latest"] if list(tmp_path.glob("a1_flat/*/model_*.pt")) else []
        proc = start(tmp_path, "--max_iterations", "1000", "--set", "runner.save_interval=1", *resume)
        wait_for_line(proc, "[lap-warp] run folder")
        if attempt == 2 and not resume:
            # Every kill so far came before the first checkpoint (start-up takes a few seconds):
            # this one comes after iteration 1, so that there is a checkpoint to check and resume.
            wait_for_line(proc, "it    1/1000")
        delays.append(rng.uniform(0.0, 4.0))  # into training: a checkpoint is written every iteration
        time.sleep(delays[-1])
        os.kill(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=60)
        where = f"(random seed {seed}, delays {delays})"
        for config in tmp_path.glob("a1_flat/*/config.yaml"):
            assert yaml.safe_load(config.read_text())["task"] == "a1_flat", where
        for ckpt in tmp_path.glob("a1_flat/*/model_*.pt"):
            state = torch.load(ckpt, weights_only=False)
            assert state["iter"] == int(ckpt.stem.split("_")[1]) and "actor_state_dict" in state, where
        for events in tmp_path.glob("a1_flat/*/events.out.tfevents.*"):
            records += tensorboard_records(events)[0]  # raises on a damaged record; a cut last one is allowed
    assert list(tmp_path.glob("a1_flat/*/model_*.pt")) and records > 0
    # What is left resumes.
    resumed = subprocess.run([sys.executable, str(ROOT / "train.py"), *FAST, "--max_iterations", "1",
                              "--resume", "latest", "--log_root", str(tmp_path)],
                             capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert resumed.returncode == 0, resumed.stderr[-2000:]


def test_a_second_ctrl_c_stops_at_once(tmp_path):
    # Long iterations, so that the second Ctrl-C comes inside the one the first is waiting for.
    # 300 steps of 4 worlds: seconds of collection on a CPU, even with the physics replayed
    # (the step's cost barely depends on the worlds).
    proc = start(tmp_path, "--max_iterations", "1000", "--set", "runner.num_steps_per_env=300")
    wait_for_line(proc, "it    0/1000")
    time.sleep(0.3)  # into iteration 1, past iteration 0's stop check (right after its line)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err[-2000:]
    run_dir = next((tmp_path / "a1_flat").iterdir())
    assert "stopped at once, the iteration unsaved" in err and f"the newest checkpoint is {run_dir / 'model_0.pt'}" in err
    assert [p.name for p in run_dir.glob("model_*.pt")] == ["model_0.pt"] and "Traceback" not in err


AGREE = """
import os, signal, sys
import torch.distributed as dist
from lap_warp.learn.stopping import GracefulStop
dist.init_process_group("gloo", rank=int(os.environ["RANK"]), world_size=2)
stop = GracefulStop()
answers = []
for step in range(3):
    if step == 1 and os.environ["RANK"] == "1":
        stop.signum = signal.SIGTERM  # only rank 1 got the signal, in the second iteration
    answers.append(stop.agreed(distributed=True))
print(answers)
dist.destroy_process_group()
"""


def test_ranks_agree_on_the_iteration_to_stop_at(tmp_path):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = os.environ | {"MASTER_ADDR": "127.0.0.1", "MASTER_PORT": str(port), "WORLD_SIZE": "2"}
    procs = [subprocess.Popen([sys.executable, "-c", AGREE], env=env | {"RANK": str(r)}, cwd=ROOT, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE) for r in range(2)]
    results = [p.communicate(timeout=120) for p in procs]
    for p, (out, err) in zip(procs, results):
        assert p.returncode == 0, err[-2000:]
        assert out.strip() == "[0, 15, 15]"  # rank 0 stops at the same iteration as rank 1


class _RecordingEvaluator:
    """Stands in for an Evaluator: due after every iteration, and notes the checkpoints that exist when it runs."""

    def __init__(self, log_dir: Path):
        self.log_dir, self.seen = log_dir, []

    def plan(self, *args) -> None:
        pass

    def due(self, it: int) -> bool:
        return True

    def __call__(self, it: int, runner) -> None:
        self.seen.append(sorted(p.name for p in self.log_dir.glob("model_*.pt")))


def test_a_stop_at_an_evaluation_point_saves_before_evaluating(a1_task, tmp_path):
    # The evaluation can outlast a timeout's grace: the checkpoint must not wait for it.
    from lap_warp.config import to_dict
    from lap_warp.errors import Interrupted
    from lap_warp.learn.rl import RslRlVecEnv, Runner, runner_dict
    from lap_warp.learn.stopping import GracefulStop

    cfg = dataclasses.replace(a1_task.cfg.runner, hidden_dims=(16, 16), num_steps_per_env=2, save_interval=1000)
    runner = Runner(RslRlVecEnv(a1_task, to_dict(a1_task.cfg)), runner_dict(cfg), log_dir=str(tmp_path), device="cpu")
    runner.evaluator = _RecordingEvaluator(tmp_path)
    runner.stop = GracefulStop()
    runner.stop.signum = signal.SIGTERM  # arrived during iteration 0
    with pytest.raises(Interrupted, match="stopped after iteration 0"):
        runner.learn(5)
    assert runner.evaluator.seen == [["model_0.pt"]]  # saved before the evaluation, and only once
    assert torch.load(tmp_path / "model_0.pt", weights_only=False)["iter"] == 0
