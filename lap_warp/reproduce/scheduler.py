"""Runs the grid's jobs side by side, each in a process of its own, within a time limit.

A job writes its result (a one-run sweep JSON) only when it has finished; a
job stopped by the time limit, a Ctrl-C or a crash leaves its run's
checkpoints, and the next ``--resume`` continues it from the newest. The
time limit is kept by stopping (SIGTERM: the run saves a checkpoint and
exits) whatever still runs a margin before it; near the limit, a job is
started only if it is expected to end before it (its start-up would be lost).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from lap_warp.files import write_json
from lap_warp.learn.evaluation import read_evals
from lap_warp.paths import source_commit
from lap_warp.reproduce.groups import Job
from lap_warp.tools import grid
from lap_warp.tools.report import load as load_sweep
from lap_warp.tools.sweep import cut_run

STOP_MARGIN_S = grid.STOP_MARGIN_S  # stop running jobs this long before the time limit: they save, exit, are collected
START_WINDOW_S = grid.START_WINDOW_S  # with less time than this left, start only jobs expected to end in it
# Expected wall time per million env steps of one job while the card runs a full load of such jobs,
# start-up and evaluations included; finished jobs replace it with their own times. 512 worlds: the
# 2M grid of docs/results.md (12 runs side by side on an H200 took 557 s). 4096 worlds: its
# 4096 x 300 grid (3 runs side by side on an H100: the slowest method's rate, rounded up).
# 16 and 64 worlds (the worlds and optimiser groups): not measured yet, a guess of a step bound by
# launches, not worlds (about 3 ms a control step at 16 worlds); the jobs' own ETAs replace it at once.
SECONDS_PER_MILLION = {16: 250.0, 64: 80.0, 512: 280.0, 4096: 15.0}
# The same under the MPS daemon. 512 worlds: the rod's 3M jobs, 4 side by side with two 4096-world
# runs on an H200 (docs/results.md), the heaviest task measured so far, rounded up.
SECONDS_PER_MILLION_MPS = {16: 250.0, 64: 80.0, 512: 100.0, 4096: 15.0}
BC_SECONDS = 60.0


def result_path(out: Path, job: Job) -> Path:
    return out / "runs" / f"{job.key}.json"


def weight(job: Job) -> int:
    """The job's share of the card: a 4096-world run counts as 4 of 512 worlds (``grid.world_units``)."""
    return 1 if job.learner == "bc" else grid.world_units(job.num_envs)


def job_kind(job: Job) -> tuple:
    """Jobs of one kind are expected to take as long as each other."""
    return job.learner, job.task, job.num_envs, job.steps()


def expected_s(job: Job, finished: dict[tuple, list[float]], under_mps: bool = False) -> float:
    """Wall time expected for ``job``: that of finished jobs like it; else the slowest rate of finished
    jobs of other tasks with as many worlds, per env step; else the table's (under MPS: its own)."""
    kind = job_kind(job)
    if finished.get(kind):
        return sum(finished[kind]) / len(finished[kind])
    if job.learner == "bc":
        return BC_SECONDS
    rates = [wall / steps for (learner, _, num_envs, steps), walls in finished.items()
             if learner == job.learner and num_envs == job.num_envs and steps > 0 for wall in walls]
    if rates:
        return job.steps() * max(rates)
    table = SECONDS_PER_MILLION_MPS if under_mps else SECONDS_PER_MILLION
    per_million = table.get(job.num_envs, table[4096] * 4096 / job.num_envs)
    return job.steps() / 1e6 * per_million


def record_eta_s(out: Path, job: Job) -> float | None:
    """The run's own estimate of its training time left: the last progress record (``lap_warp.learn.progress``)
    of its newest run folder, None before its first iteration (or for a cloning job, which keeps none)."""
    from lap_warp.learn.progress import last_record

    folders = sorted(out.glob(run_folders(job))) if job.learner != "bc" else []
    record = last_record(folders[-1]) if folders else None
    return None if record is None else float(record["eta_s"])


def job_iterations(job: Job) -> int:
    """The PPO iterations of a training job: its own, or those its env-step budget takes."""
    from lap_warp.config import parse_overrides
    from lap_warp.registry import get_task
    from lap_warp.task_cfg import configured

    steps_per_env = configured(get_task(job.task).make_cfg(), [parse_overrides(job.overrides)]).runner.num_steps_per_env
    return job.max_iterations or math.ceil(job.env_steps / (job.num_envs * steps_per_env))


def done_share(job: Job, out: Path) -> float:
    """The share of ``job``'s iterations that a cut run of it has already made (its newest checkpoint),
    0 if it has none: a continued run needs only the rest of its expected time."""
    if job.learner == "bc" or job.steps() <= 0:
        return 0.0
    cut = cut_run(out / "logs" / job.group / job.budget / job.label / job.task, f"sweep_s{job.seed}_n{job.num_envs}")
    if cut is None:
        return 0.0
    from lap_warp.learn.rl import checkpoint_iteration, latest_checkpoint

    return min(1.0, (checkpoint_iteration(latest_checkpoint(cut)) + 1) / job_iterations(job))


def command(job: Job, out: Path, device: str | None) -> list[str]:
    """The job's process: an ordinary sweep of one run, or behavioural cloning."""
    logs = out / "logs" / job.group / job.budget
    if job.learner == "bc":
        cmd = [sys.executable, "-m", "lap_warp.tools.bc", "--task", job.task, "--seed", str(job.seed),
               "--log_root", str(logs / f"{job.label}_s{job.seed}"), "--run_name", "bc"]
        if job.max_iterations:
            cmd += ["--epochs", str(job.max_iterations)]
    else:
        budget = ["--env_steps", f"{job.env_steps:g}"] if job.env_steps is not None else \
            ["--max_iterations", str(job.max_iterations)]
        cmd = [sys.executable, "-m", "lap_warp.tools.sweep", "--tasks", job.task, "--seeds", str(job.seed),
               "--num_envs", str(job.num_envs), *budget, "--log_root", str(logs / job.label),
               "--out", str(out / "work" / f"{job.key}.json"), "--resume"]  # a cut run continues
    if job.overrides:
        cmd += ["--set", *job.overrides]
    if device:
        cmd += ["--device", device]
    return cmd


def run_folders(job: Job) -> str:
    """Glob of the job's run folders under the grid's folder (a cloning job's folder holds its one run)."""
    if job.learner == "bc":
        return f"logs/{job.group}/{job.budget}/{job.label}_s{job.seed}"
    return f"logs/{job.group}/{job.budget}/{job.label}/{job.task}/*_sweep_s{job.seed}_n{job.num_envs}"


def grid_job(job: Job, out: Path, device: str | None, capacity: int, on_gpu: bool,
             expected: float | None = None) -> grid.GridJob:
    """The job as Ray runs it (``lap_warp.tools.grid``): its process, files, resources and ``expected``
    wall time. On a GPU it asks for its units over ``capacity`` of a card and one CPU; on the CPU, its
    units of ``capacity`` CPUs."""
    runs = run_folders(job)
    files = (runs,) if job.learner == "bc" else (runs, f"work/{job.key}.json")
    units = weight(job)
    return grid.GridJob(job.key, tuple(command(job, out, device)[1:]), log=f"logs/{job.key}.log",
                        progress=f"{runs}/progress.jsonl" if job.learner != "bc" else "", files=files,
                        gpu_share=grid.gpu_share(units, capacity) if on_gpu else 0.0,
                        num_cpus=1.0 if on_gpu else float(min(units, capacity)), expected_s=expected)


def collect(job: Job, out: Path, wall_s: float, ran_on: dict | None = None) -> bool:
    """Write the finished job's result: the sweep's run (or the cloned policy's evaluation), labelled,
    with where it ran (``ran_on``: device kind, MPS, capacity). Returns whether the run was made in one
    piece (``wall_s`` is then its whole wall time)."""
    if job.learner == "bc":
        run_dirs = sorted((out / "logs" / job.group / job.budget / f"{job.label}_s{job.seed}" / job.task).iterdir())
        run_dir = run_dirs[-1]
        run = {"task": job.task, "seed": job.seed, "num_envs": 0, "iterations": 1, "steps_per_iteration": 0,
               "commit": source_commit(), "run_dir": str(run_dir), "curves": {}, "evals": read_evals(run_dir)}
        meta = {"num_envs": 0, "env_steps": 0, "max_iterations": None, "set": list(job.overrides)}
    else:
        data = json.loads((out / "work" / f"{job.key}.json").read_text())
        run, meta = data["runs"][0], data["meta"]
    run = run | {"task_name": run["task"], "task": job.label, "wall_s": wall_s, "group": job.group,
                 "budget": job.budget} | ({"ran_on": ran_on} if ran_on else {})
    write_json(result_path(out, job), {"meta": meta, "runs": [run]}, indent=None)
    return "continued_at" not in run


def earlier_walls(out: Path, jobs: list[Job], ran_on: dict) -> dict[tuple, list[float]]:
    """The wall times of ``jobs`` that finished in earlier pieces, by kind: only runs made in one piece
    where this grid runs now (same device kind, MPS and capacity); a GPU's times say nothing of a CPU's."""
    walls: dict[tuple, list[float]] = {}
    for job in jobs:
        try:
            run = json.loads(result_path(out, job).read_text())["runs"][0]
        except (OSError, ValueError, KeyError, IndexError):
            continue
        if run.get("ran_on") == ran_on and "continued_at" not in run and "adopted_from" not in run \
                and isinstance(run.get("wall_s"), (int, float)):
            walls.setdefault(job_kind(job), []).append(float(run["wall_s"]))
    return walls


def _training_overrides(overrides) -> list[str]:
    """The overrides that change training (the evaluation's do not: ``eval.*``)."""
    return sorted(o for o in overrides if not o.startswith("eval."))


def adopt(out: Path, jobs: list[Job], sweep_paths: list[Path]) -> list[Job]:
    """Take the finished runs of earlier sweeps (``lap_warp.tools.sweep``'s JSON) as the results of
    the jobs they ran: same task, seed, worlds, iterations and training overrides. Returns those jobs."""
    adopted = []
    for path in sweep_paths:
        data = load_sweep(path)
        for run in data["runs"]:
            for job in jobs:
                if (job.learner, job.task, job.seed, job.num_envs) != ("ppo", run["task"], run["seed"], run["num_envs"]):
                    continue
                if run["iterations"] == job_iterations(job) \
                        and _training_overrides(data["meta"].get("set", [])) == _training_overrides(job.overrides) \
                        and not result_path(out, job).exists():
                    labelled = run | {"task_name": run["task"], "task": job.label, "group": job.group,
                                      "budget": job.budget, "adopted_from": str(path)}
                    write_json(result_path(out, job), {"meta": data["meta"], "runs": [labelled]}, indent=None)
                    adopted.append(job)
                    break
    return adopted


class Scheduler:
    """Side-by-side runs of the jobs on one device, up to ``capacity`` (in :func:`weight` units)."""

    def __init__(self, out: Path, jobs: list[Job], capacity: int, device: str | None, time_limit_s: float | None,
                 log=print, under_mps: bool = False, ran_on: dict | None = None, finished_jobs: list[Job] = ()):
        """``finished_jobs``: the grid's jobs finished in earlier pieces, whose wall times (where they ran
        as this grid runs now: ``ran_on``) seed the estimates."""
        self.out, self.pending, self.capacity, self.device = out, list(jobs), capacity, device
        self.under_mps, self.ran_on = under_mps, ran_on
        self.deadline = None if time_limit_s is None else time.monotonic() + time_limit_s - STOP_MARGIN_S
        self.log = log
        self.running: dict[Job, tuple[subprocess.Popen, float, object]] = {}
        self.finished = earlier_walls(out, list(finished_jobs), ran_on) if ran_on else {}
        self.done, self.failed, self.stopped = [], [], []
        self.started = time.monotonic()
        self.left_share = {job: 1.0 - done_share(job, out) for job in jobs}
        self.eta_s: dict[Job, float] = {}  # running jobs' own estimates of their time left
        self.projected: dict[tuple, list[float]] = {}  # whole wall times those estimates imply, by job kind

    def read_estimates(self, now: float | None = None) -> None:
        """Take the running jobs' own ETAs from their progress records. Until a job like it has finished, a waiting
        job is expected to take what a running one like it projects (the table's rates are a guess,
        and a GPU's: on the CPU they are far off)."""
        now = time.monotonic() if now is None else now
        self.eta_s, self.projected = {}, {}
        for job, (_, t0, _) in self.running.items():
            eta = record_eta_s(self.out, job)
            if eta is None:
                continue
            self.eta_s[job] = eta
            whole = (now - t0 + eta) / max(self.left_share.get(job, 1.0), 1e-3)
            self.projected.setdefault(job_kind(job), []).append(whole)

    def expected_job_s(self, job: Job) -> float:
        """The rest of ``job``'s expected wall time, from its start or from where its cut run stopped."""
        walls = self.projected | self.finished  # a finished job's time outranks a projection
        return expected_s(job, walls, self.under_mps) * self.left_share.get(job, 1.0)

    def expected_left_s(self, now: float | None = None) -> float:
        """The expected time of the waiting jobs and of the rest of the running ones, at full load
        (their sum over the card's capacity); a running job's own ETA, where it has recorded one."""
        now = time.monotonic() if now is None else now
        waiting = sum(self.expected_job_s(j) * weight(j) for j in self.pending)
        running = sum(self.eta_s.get(j, max(0.0, self.expected_job_s(j) - (now - t0))) * weight(j)
                      for j, (_, t0, _) in self.running.items())
        return (waiting + running) / self.capacity

    def _launch(self, job: Job) -> None:
        log_path = self.out / "logs" / f"{job.key}.log"
        log_path.parent.mkdir(parents=True, exist_ok=True)
        handle = open(log_path, "a")  # a continued run's log keeps its earlier pieces
        handle.write(f"[reproduce] {'continue' if self.left_share.get(job, 1.0) < 1.0 else 'start'} {job.key} at "
                     f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n")
        handle.flush()
        env = os.environ | {"PYTHONUNBUFFERED": "1"}
        proc = subprocess.Popen(command(job, self.out, self.device), stdout=handle, stderr=subprocess.STDOUT, env=env,
                                start_new_session=True)  # a Ctrl-C at the terminal reaches the scheduler alone
        self.running[job] = (proc, time.monotonic(), handle)
        self.log(f"[reproduce] start {job.key}")

    def _reap(self) -> None:
        for job, (proc, t0, handle) in list(self.running.items()):
            if proc.poll() is None:
                continue
            handle.close()
            del self.running[job]
            wall = time.monotonic() - t0
            if proc.returncode == 0:
                if collect(job, self.out, wall, self.ran_on):  # a continued run's wall time is its last piece's
                    self.finished.setdefault(job_kind(job), []).append(wall)
                self.done.append(job)
                self.log(f"[reproduce] done {job.key} in {wall:.0f} s")
            elif job in self.stopped:
                self.log(f"[reproduce] stopped {job.key} after {wall:.0f} s (--resume continues it from its checkpoint)")
            else:
                self.failed.append(job)
                self.log(f"[reproduce] FAILED {job.key} (exit {proc.returncode}): see "
                         f"{self.out / 'logs' / (job.key + '.log')}")

    def stop(self) -> None:
        """Ask every running job to stop (each saves a checkpoint) and wait for them."""
        self.pending.clear()
        for job, (proc, _, _) in self.running.items():
            self.stopped.append(job)
            os.killpg(proc.pid, signal.SIGTERM)
        while self.running:
            self._reap()
            time.sleep(0.5)

    def run(self, poll_s: float = 2.0) -> None:
        last_line = 0.0
        while self.pending or self.running:
            self._reap()
            now = time.monotonic()
            self.read_estimates(now)
            if self.deadline is not None and now >= self.deadline:
                self.log("[reproduce] time limit: stopping the running jobs")
                self.stop()
                break
            used = sum(weight(j) for j in self.running)
            for job in list(self.pending):
                fits_card = used + weight(job) <= self.capacity or not self.running
                fits_time = self.deadline is None or self.deadline - now >= START_WINDOW_S \
                    or now + self.expected_job_s(job) <= self.deadline
                if fits_card and fits_time:
                    self.pending.remove(job)
                    self._launch(job)
                    used += weight(job)
            if not self.running and self.pending:
                self.log(f"[reproduce] {len(self.pending)} jobs not started: not expected to end before the time limit")
                break
            if now - last_line > 60:
                last_line = now
                self.log(f"[reproduce] {len(self.done)} done, {len(self.running)} running, {len(self.pending)} waiting "
                         f"| {(now - self.started) / 60:.1f} min | expected left "
                         f"{self.expected_left_s() / 60:.0f} min")
            time.sleep(poll_s)
