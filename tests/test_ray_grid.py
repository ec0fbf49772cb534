"""Grids on Ray (lap_warp.tools.grid) on a local Ray of 2 CPUs: the reproduce smoke through Ray; with
stand-in jobs (tests/grid_standin.py), a 4-job grid equals a sequential run, a job killed mid-way runs
again from its checkpoint, a failing job is reported while the grid goes on, and a time limit stops a job
that the next grid continues; near the time limit only jobs expected to end in time start, and the
grid's lines give the time expected."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

if os.environ.get("CI") == "true":  # .ci/run installs the grid extra: there, a missing Ray is a failure
    import ray
else:
    ray = pytest.importorskip("ray", reason="the grid extra (Ray) is not installed: pip install -e '.[grid]'")

from lap_warp.learn.progress import last_record  # noqa: E402
from lap_warp.tools import grid  # noqa: E402

STANDIN = Path(__file__).with_name("grid_standin.py")
ITERATIONS = 12


def standin(root: Path, seed: int, iterations: int = ITERATIONS, step_s: float = 0.1) -> grid.GridJob:
    key = f"standin_s{seed}"
    return grid.GridJob(key, (str(STANDIN), str(root / "runs" / key), "--iterations", str(iterations),
                              "--seed", str(seed), "--step_s", str(step_s)),
                        log=f"logs/{key}.log", progress=f"runs/{key}/progress.jsonl", files=(f"runs/{key}",))


def result(root: Path, job: grid.GridJob) -> dict:
    return json.loads((root / "runs" / job.key / "result.json").read_text())


TIMING_CURVES = ("total_fps", "collection_s", "learning_s")


def _learnt(run: dict) -> tuple:
    """What a run learnt: its curves but the timings, its evaluations' returns and falls."""
    curves = {k: v for k, v in run["curves"].items() if k not in TIMING_CURVES}
    evals = [(e["iteration"], e["task_return"], e.get("fall_share")) for e in run["evals"]]
    return curves, evals


# First in the file: it starts and stops a Ray instance of its own, before the fixture's is up.
def test_the_smoke_grid_through_ray_learns_what_the_same_job_learns_alone(tmp_path, monkeypatch):
    """``python -m lap_warp.reproduce --backend ray`` on a local instance of 2 CPUs: two of its 4096 x 300
    smoke jobs (tiny CPU trainings) run side by side, are collected into OUT/runs, and the report has them;
    a job run alone, as its ordinary command, learns the same, curve for curve."""
    from lap_warp.reproduce import groups, main, scheduler

    smoke = groups.smoke
    monkeypatch.setattr(groups, "smoke", lambda jobs: smoke(jobs)[:2])  # two of the four: one round on 2 CPUs
    out = tmp_path / "grid"
    main(["--out", str(out), "--smoke", "--budgets", "4096x300", "--backend", "ray", "--capacity", "2"])
    assert not ray.is_initialized()  # the local instance is shut down with the grid
    jobs = groups.smoke([j for j in groups.group_jobs("main", out.resolve()) if j.budget == "4096x300"])
    assert len(jobs) == 2 and all(scheduler.result_path(out, j).exists() for j in jobs)
    assert "0 of 2 jobs left." in (out / "report.md").read_text()
    alone_out = tmp_path / "alone"
    subprocess.run(scheduler.command(jobs[0], alone_out, "cpu"), check=True, timeout=600, capture_output=True)
    alone = json.loads((alone_out / "work" / f"{jobs[0].key}.json").read_text())["runs"][0]
    through_ray = json.loads(scheduler.result_path(out, jobs[0]).read_text())["runs"][0]
    assert _learnt(through_ray) == _learnt(alone) and alone["evals"]


@pytest.fixture(scope="module")
def local_ray():
    grid.connect(None, num_cpus=2)
    yield
    ray.shutdown()


def _kill_when(run_dir: Path, iteration: int, killed: list, timeout_s: float = 120.0) -> None:
    """SIGKILL the stand-in of ``run_dir`` once its progress shows ``iteration``: a crash, nothing saved."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        record = last_record(run_dir)
        if record is not None and record["iteration"] >= iteration:
            os.kill(int((run_dir / "pid").read_text()), signal.SIGKILL)
            killed.append(record["iteration"])
            return
        time.sleep(0.05)


def test_a_grid_equals_a_sequential_run_and_a_killed_job_continues_from_its_checkpoint(local_ray, tmp_path):
    ray_root, sequential_root = tmp_path / "ray", tmp_path / "sequential"
    jobs = [standin(ray_root, seed) for seed in range(4)]
    killed: list[int] = []
    victim = ray_root / "runs" / jobs[1].key
    killer = threading.Thread(target=_kill_when, args=(victim, 3, killed), daemon=True)
    killer.start()
    collected, lines = [], []
    run = grid.RayGrid(ray_root, jobs, collect=lambda job, outcome: collected.append(job.key), log=lines.append,
                       poll_s=0.2)
    run.run()
    killer.join()
    assert killed, "the stand-in was never seen at iteration 3"
    assert sorted(j.key for j in run.done) == sorted(collected) == sorted(j.key for j in jobs)
    assert not run.failed and run.attempts[jobs[1].key] == 2
    assert any(f"{jobs[1].key} failed (exit -9): run again from its checkpoint" in line for line in lines)
    # The progress the board holds is each job's own last record.
    _, records = ray.get(run.board.view.remote())
    assert {key: r["iteration"] for key, r in records.items()} == {j.key: ITERATIONS - 1 for j in jobs}

    for job in (standin(sequential_root, seed) for seed in range(4)):
        subprocess.run([sys.executable, *job.argv], check=True, timeout=120)
    for seed, job in enumerate(jobs):
        alone = result(sequential_root, standin(sequential_root, seed))
        if job is jobs[1]:
            cut = result(ray_root, job)
            started_at = cut.pop("started_at")
            # It continued from its checkpoint (at or after the iteration seen at the kill) to the full budget.
            assert started_at[0] == 0 and killed[0] + 1 <= started_at[1] < ITERATIONS and len(started_at) == 2
            assert cut == {k: v for k, v in alone.items() if k != "started_at"}
        else:
            assert result(ray_root, job) == alone  # bit for bit: the state is written as float.hex()


def test_a_failing_job_is_run_twice_then_reported_and_files_travel_off_the_drivers_disk(local_ray, tmp_path):
    good = standin(tmp_path, 7, iterations=3, step_s=0.01)
    bad = grid.GridJob("bad", ("-c", "import sys; print('no good'); sys.exit(3)"), log="logs/bad.log")
    lines = []
    run = grid.RayGrid(tmp_path, [good, bad], collect=lambda job, outcome: None, log=lines.append, ship="always",
                       poll_s=0.1)
    run.run()
    assert run.done == [good] and run.failed == [bad] and run.attempts["bad"] == 2
    assert any("FAILED bad (exit 3) after 2 tries" in line for line in lines)
    # Run in a scratch folder of the node, its files came back: the result, and both pieces of the log.
    assert result(tmp_path, good)["iterations"] == 3
    assert (tmp_path / "logs" / "bad.log").read_text().count("no good") == 2
    ran_in = (tmp_path / good.log).read_text().split("run folder ")[1].split()[0]
    assert not Path(ran_in).is_relative_to(tmp_path)


def test_a_time_limit_stops_a_job_and_the_next_grid_continues_it(local_ray, tmp_path, monkeypatch):
    monkeypatch.setattr(grid, "STOP_MARGIN_S", 0.0)
    monkeypatch.setattr(grid, "START_WINDOW_S", 0.0)
    job = standin(tmp_path, 3, iterations=80, step_s=0.1)  # 8 s of work: the 4 s limit cuts it well before its end
    first = grid.RayGrid(tmp_path, [job], collect=lambda job, outcome: None, time_limit_s=4.0, log=lambda s: None,
                         poll_s=0.2)
    first.run()
    assert first.stopped == [job] and not first.done
    saved = json.loads((tmp_path / "runs" / job.key / "checkpoint.json").read_text())["next"]
    assert 0 < saved < 80
    second = grid.RayGrid(tmp_path, [job], collect=lambda job, outcome: None, log=lambda s: None, poll_s=0.2)
    second.run()
    assert second.done == [job]
    assert result(tmp_path, job)["started_at"] == [0, saved] and result(tmp_path, job)["iterations"] == 80


def test_near_the_time_limit_only_a_job_expected_to_end_before_it_starts(local_ray, tmp_path, monkeypatch):
    monkeypatch.setattr(grid, "STOP_MARGIN_S", 0.0)
    monkeypatch.setattr(grid, "START_WINDOW_S", 600.0)  # the whole grid runs in the last window
    quick = dataclasses.replace(standin(tmp_path, 1, iterations=3, step_s=0.05), expected_s=1.0)
    unknown = standin(tmp_path, 2, iterations=3, step_s=0.05)
    long = dataclasses.replace(standin(tmp_path, 3, iterations=3, step_s=0.05), expected_s=300.0)
    lines = []
    run = grid.RayGrid(tmp_path, [quick, unknown, long], collect=lambda job, outcome: None, time_limit_s=60.0,
                       log=lines.append, poll_s=0.1)
    run.run()
    assert run.done == [quick] and sorted(j.key for j in run.not_started) == sorted([unknown.key, long.key])
    assert not (tmp_path / "runs" / unknown.key).exists() and not (tmp_path / "runs" / long.key).exists()
    assert lines[0] == "[grid] 3 jobs on 2 CPUs"  # one job's time unknown: no total
    assert "[grid] near the time limit: only jobs expected to end before it start" in lines


def test_the_board_lets_a_job_start_near_the_deadline_only_if_it_is_expected_to_end_before_it():
    now = time.time()
    board = grid._Board(deadline=now + 50.0, start_window_s=100.0)
    assert board.may_start("quick", 40.0) and not board.may_start("long", 60.0)
    assert not board.may_start("unknown", None)
    assert list(board.view()[0]) == ["quick"] and board.view()[0]["quick"] >= now
    early = grid._Board(deadline=now + 500.0, start_window_s=100.0)
    assert early.may_start("unknown", None) and early.may_start("long", 1e4)  # before the window: any job
    early.set_state(grid.STOP)
    assert not early.may_start("quick", 1.0)
    assert grid._Board().may_start("any", None)  # no time limit


def test_the_time_expected_is_each_jobs_share_of_the_pool():
    """Waiting jobs count their expected time, running ones their own ETA (before their first record, the
    rest of their expected time), each times its share of a GPU (or its CPUs), over the pool."""
    def job(key, expected, gpu_share=0.25):
        return grid.GridJob(key, ("x",), log="l", gpu_share=gpu_share, expected_s=expected)

    waiting, running = [job("a", 100.0), job("b", 200.0)], [job("c", 400.0), job("d", 400.0)]
    started, records = {"c": 1000.0, "d": 1000.0}, {"c": {"eta_s": 40.0}}
    left = grid.expected_left_s(waiting, running, started, records, pool=1.0, now=1100.0)
    assert left == pytest.approx(0.25 * (100 + 200 + 40 + (400 - 100)))
    assert grid.expected_left_s(waiting, [], {}, {}, pool=2.0, now=0.0) == pytest.approx(0.25 * 300 / 2)
    assert grid.expected_left_s([job("e", None)], [], {}, {}, pool=1.0, now=0.0) is None
    cpu = [job("f", 60.0, gpu_share=0.0)]  # 1 CPU of 2
    assert grid.expected_left_s(cpu, [], {}, {}, pool=2.0, now=0.0) == pytest.approx(30.0)
    assert grid.expected_left_s(waiting, [], {}, {}, pool=0.0, now=0.0) is None
