"""Runs a grid's jobs through Ray: on a local Ray instance by default, or on a Ray cluster (``address``).

A job is a process (``python <argv>``) that writes its files under the grid's
root folder, resumes from its own checkpoint when run again, and appends its
progress records (``lap_warp.learn.progress``) to a run folder there. Each job
is one Ray task that asks for its share of a card (``gpu_share``: fractional
GPUs, so that several small runs pack onto one) and ``num_cpus``; Ray places it.

Where a node sees the driver's root folder (the local instance, or a cluster
on a shared file system; told by a token file the driver writes there), a
job reads and writes it in place. Elsewhere its files (``files``: globs under
the root) travel with it: a cut run's checkpoints to the node, what it wrote
back to the driver, so that the results are written where the driver runs.

Near a time limit (the last ``START_WINDOW_S``) a job starts only if its
``expected_s`` ends before the limit. A job that fails (non-zero exit, or its
worker or node lost) is run again once, from its checkpoint, and then
reported, while the rest go on. ``stop``
(a time limit, a Ctrl-C) asks each running job to stop (SIGTERM: it saves a
checkpoint and exits) and starts no more; the next run resumes them.
Ray is the optional ``grid`` extra (``pip install -e ".[grid]"``).
"""

from __future__ import annotations

import dataclasses
import io
import math
import os
import secrets
import shutil
import signal
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

from lap_warp.errors import LapWarpError

# The packing measured on one card: 12 runs of 512 worlds side by side (the 2M grid of docs/results.md, on
# an H200 in 557 s), a run of N worlds counting as ceil(N / 1024) of them (3 runs of 4096 worlds on an H100).
# A job asks Ray for its units over the card's capacity, of one GPU.
CARD_CAPACITY = 12
WORLDS_PER_UNIT = 1024


def world_units(num_envs: int) -> int:
    """A run's share of a card in small-run units: 1 up to 1024 worlds (16, 64 or 512 alike), then one per 1024."""
    return max(1, math.ceil(num_envs / WORLDS_PER_UNIT))


def gpu_share(units: int, capacity: int = CARD_CAPACITY) -> float:
    """The fraction of one GPU that a job of ``units`` asks for (a whole card at most)."""
    return min(1.0, units / capacity)


TOKEN_FILE = ".ray_grid_token"
RUN, STOP = 0, 1  # the grid's state, as the jobs read it from the board
STOP_MARGIN_S = 30.0  # stop the jobs this long before the time limit: they save, exit and are collected
START_WINDOW_S = 180.0  # with less time than this left, only jobs expected to end in it start


@dataclasses.dataclass(frozen=True)
class GridJob:
    """One job: ``python *argv``, whose paths under the grid's root are written in full."""

    key: str  # unique in the grid: names the job in the lines
    argv: tuple[str, ...]
    log: str  # its output, appended to (a continued job's log keeps its earlier pieces); relative to the root
    progress: str = ""  # glob of its run's progress file under the root; the newest match is followed
    files: tuple[str, ...] = ()  # globs under the root of what it reads and writes there
    gpu_share: float = 0.0  # of one GPU (Ray's fractional resources)
    num_cpus: float = 1.0
    expected_s: float | None = None  # its expected wall time (of its rest, for a cut one); None: not known

    def share(self) -> float:
        """What it holds of the pool it runs in: its share of a GPU, or else its CPUs."""
        return self.gpu_share if self.gpu_share > 0 else self.num_cpus


@dataclasses.dataclass
class Outcome:
    """What one piece of a job came to: ``done``, ``failed``, ``stopped`` or ``not started``."""

    status: str
    returncode: int | None = None
    wall_s: float = 0.0
    node: str = ""
    error: str = ""


def ray_module():
    """Ray, or a one-line error naming the extra that brings it."""
    try:
        import ray
    except ImportError:
        raise LapWarpError('--backend ray needs Ray, the grid extra: pip install -e ".[grid]"') from None
    return ray


def connect(address: str | None, num_cpus: float | None = None, num_gpus: float | None = None) -> bool:
    """Start a local Ray instance (``address`` None; of ``num_cpus`` / ``num_gpus`` where given, else the
    machine's) or join the cluster at ``address`` (``auto``: the one started on this machine by ``ray
    start``). Returns whether a cluster was joined, whose nodes may not see the driver's files."""
    ray = ray_module()
    quiet = dict(include_dashboard=False, log_to_driver=False, configure_logging=True, logging_level="warning")
    if address is None:
        ray.init(num_cpus=num_cpus, num_gpus=num_gpus, **quiet)
        return False
    try:
        ray.init(address=address, **quiet)
    except (ConnectionError, RuntimeError, ValueError) as e:
        first = next((line for line in str(e).splitlines() if line.strip()), type(e).__name__)
        raise LapWarpError(f"--address {address}: no Ray cluster there ({first.strip()}); start one with "
                           "'ray start --head' (docs/reproducing.md)") from None
    return True


def pack(base: Path, globs) -> bytes:
    """The files and folders under ``base`` that match ``globs``, as a gzipped tar (paths relative to it)."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as tar:
        for pattern in globs:
            for path in sorted(base.glob(pattern)):
                tar.add(path, arcname=str(path.relative_to(base)))
    return buffer.getvalue()


def unpack(data: bytes, base: Path) -> None:
    with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
        tar.extractall(base, filter="data")


def input_files(argv, root: Path) -> list[str]:
    """Files under ``root`` that the arguments name (``--x PATH``, ``key=PATH``), relative to it."""
    found = []
    for arg in argv:
        for piece in str(arg).split("="):
            path = Path(piece)
            if path.is_absolute() and path.is_file() and path.is_relative_to(root):
                found.append(str(path.relative_to(root)))
    return found


def _newest(base: Path, pattern: str) -> Path | None:
    matches = [p for p in base.glob(pattern) if p.is_file()] if pattern else []
    return max(matches, key=lambda p: p.stat().st_mtime) if matches else None


def _terminate(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGTERM)
    except ProcessLookupError:  # it has just ended
        pass


def run_job(job: GridJob, root: str, token: str | None, files_in: bytes | None, board, env: dict, poll_s: float):
    """The body of a job's Ray task, on whichever node Ray chose: runs its process to the end, forwards its
    progress records to the board, stops it (SIGTERM) when the board says so. Returns the Outcome and, off
    the driver's file system, the job's files as a tar."""
    import ray

    from lap_warp.learn.progress import last_record

    node = ray.get_runtime_context().get_node_id()[:8]
    if not ray.get(board.may_start.remote(job.key, job.expected_s)):
        return Outcome("not started", node=node), None
    root_path = Path(root)
    try:
        shared = token is None or (bool(token) and (root_path / TOKEN_FILE).read_text() == token)
    except OSError:
        shared = False
    work = root_path if shared else Path(tempfile.mkdtemp(prefix="lap_warp_grid_"))
    argv = [sys.executable, *(a.replace(root, str(work)) for a in job.argv)] if not shared else \
        [sys.executable, *job.argv]
    try:
        if not shared and files_in:
            unpack(files_in, work)
        log_path = work / job.log
        log_path.parent.mkdir(parents=True, exist_ok=True)
        t0, last, signalled = time.monotonic(), None, False
        with open(log_path, "a") as log:
            log.write(f"[grid] start {job.key} on node {node} at {time.strftime('%Y-%m-%d %H:%M:%S')}\n")
            log.flush()
            # A session of its own: a Ctrl-C at the driver's terminal reaches the driver alone, which stops
            # the jobs through the board.
            proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                                    env=os.environ | env | {"PYTHONUNBUFFERED": "1"})
            try:
                while proc.poll() is None:
                    time.sleep(poll_s)
                    newest = _newest(work, job.progress)
                    record = last_record(newest) if newest is not None else None
                    if record is not None and record != last:
                        board.report.remote(job.key, record)
                        last = record
                    if not signalled and ray.get(board.state.remote()) == STOP:
                        _terminate(proc)  # it saves a checkpoint and exits
                        signalled = True
            except BaseException:  # the task cancelled, or its worker told to go: the job saves first
                _terminate(proc)
                proc.wait()
                raise
        wall = time.monotonic() - t0
        if proc.returncode == 0:
            outcome = Outcome("done", 0, wall, node)
        else:
            outcome = Outcome("stopped" if signalled else "failed", proc.returncode, wall, node)
        return outcome, None if shared else pack(work, [job.log, *job.files])
    finally:
        if not shared:
            shutil.rmtree(work, ignore_errors=True)


def expected_left_s(waiting, running, started: dict, records: dict, pool: float, now: float) -> float | None:
    """The expected wall time of the jobs left, at full load: each waiting job's ``expected_s`` and each
    running one's own ETA (its newest progress record; before its first, what is left of its
    ``expected_s`` since it started, ``started``: wall-clock), each times its share, over the ``pool`` (GPUs,
    or CPUs). None where a job's time is not known."""
    total = 0.0
    for job in running:
        record = records.get(job.key)
        if record is not None:
            rest = float(record["eta_s"])
        elif job.expected_s is None:
            return None
        else:
            rest = max(0.0, job.expected_s - (now - started[job.key]))
        total += rest * job.share()
    for job in waiting:
        if job.expected_s is None:
            return None
        total += job.expected_s * job.share()
    return total / pool if pool > 0 else None


class _Board:
    """The grid's shared state (an actor): whether jobs may start or must stop, who started when, their
    progress. ``deadline``: the time limit as wall-clock time (``time.time()``), None without one."""

    def __init__(self, deadline: float | None = None, start_window_s: float = START_WINDOW_S):
        self._state, self._started, self._progress = RUN, {}, {}
        self._deadline, self._start_window_s = deadline, start_window_s

    def state(self) -> int:
        return self._state

    def set_state(self, state: int) -> None:
        self._state = max(self._state, state)

    def may_start(self, key: str, expected_s: float | None) -> bool:
        """Whether a job may start now (and if so it counts as started): not once stopping; near the
        deadline only if it is expected to end before it."""
        if self._state == STOP:
            return False
        if self._deadline is not None:
            left = self._deadline - time.time()
            if left < self._start_window_s and (expected_s is None or expected_s > left):
                return False
        self._started[key] = time.time()
        return True

    def report(self, key: str, record: dict) -> None:
        self._progress[key] = record

    def view(self) -> tuple[dict, dict]:
        """(when each started job started, wall-clock; the newest progress record of each)."""
        return dict(self._started), dict(self._progress)


class RayGrid:
    """The jobs through Ray: ``run`` until every job has an outcome (``done``, ``failed``, ``stopped``,
    ``not_started``: lists of jobs), ``collect(job, outcome)`` called on the driver for each one done."""

    def __init__(self, root: Path, jobs: list[GridJob], collect, time_limit_s: float | None = None, log=print,
                 env: dict | None = None, ship: str = "never", retries: int = 1, poll_s: float = 1.0,
                 line_s: float = 60.0):
        """``ship``: whether each job's files travel with it: ``never`` (a local instance), ``auto`` (a
        cluster: to the nodes that do not see ``root``), ``always``; ``retries``: runs again of a failed
        job; ``env``: variables for the jobs' processes (e.g. the MPS daemon's)."""
        self.root, self.jobs, self.collect, self.log = Path(root).resolve(), list(jobs), collect, log
        self.env, self.ship, self.retries, self.poll_s, self.line_s = dict(env or {}), ship, retries, poll_s, line_s
        self.deadline = None if time_limit_s is None else time.monotonic() + time_limit_s - STOP_MARGIN_S
        self.deadline_wall = None if time_limit_s is None else time.time() + time_limit_s - STOP_MARGIN_S
        self.done, self.failed, self.stopped, self.not_started = [], [], [], []
        self.attempts: dict[str, int] = {}
        self.refs: dict = {}  # Ray object ref -> job of each piece in flight
        self.board = None
        self.started = time.monotonic()
        self.pool = 0.0  # the GPUs (or, for CPU jobs, the CPUs) Ray has

    def _submit(self, job: GridJob) -> None:
        self.attempts[job.key] = self.attempts.get(job.key, 0) + 1
        files_in = None if self.ship == "never" else \
            pack(self.root, [job.log, *job.files, *input_files(job.argv, self.root)])
        resources = {"num_cpus": job.num_cpus, "max_retries": 0}  # a failure is retried here, from its checkpoint
        if job.gpu_share > 0:
            resources["num_gpus"] = min(1.0, job.gpu_share)
        # None: the root is shared; "" matches no token file, as where the node does not see the root.
        token = {"never": None, "always": ""}.get(self.ship, self.token)
        task = self._task.options(name=f"grid:{job.key}", **resources)
        self.refs[task.remote(job, str(self.root), token, files_in, self.board, self.env, self.poll_s)] = job

    def _finish(self, ref) -> None:
        ray = ray_module()
        job = self.refs.pop(ref)
        try:
            outcome, files_out = ray.get(ref)
        except ray.exceptions.TaskCancelledError:
            self.not_started.append(job)
            return
        except ray.exceptions.RayError as e:  # its worker or node lost, or the task's own error
            outcome, files_out = Outcome("failed", error=str(e).strip().splitlines()[-1][:200]), None
        if files_out:
            unpack(files_out, self.root)
        if outcome.status == "done":
            self.collect(job, outcome)
            self.done.append(job)
            self.log(f"[grid] done {job.key} in {outcome.wall_s:.0f} s")
        elif outcome.status == "stopped":
            self.stopped.append(job)
            self.log(f"[grid] stopped {job.key} after {outcome.wall_s:.0f} s (a resumed grid continues it "
                     "from its checkpoint)")
        elif outcome.status == "not started":
            self.not_started.append(job)
        elif self.attempts[job.key] <= self.retries and self._state() != STOP:
            self.log(f"[grid] {job.key} failed ({outcome.error or f'exit {outcome.returncode}'}): "
                     "run again from its checkpoint")
            self._submit(job)
        else:
            self.failed.append(job)
            self.log(f"[grid] FAILED {job.key} ({outcome.error or f'exit {outcome.returncode}'}) after "
                     f"{self.attempts[job.key]} tries: see {self.root / job.log}")

    def _state(self) -> int:
        return ray_module().get(self.board.state.remote())

    def progress_line(self) -> str:
        """``2 done, 3 running, 7 waiting | 4.0 min | a1_flat_s0 it 40/300 ETA 0:03:10, ...``: the running
        jobs' own records."""
        ray = ray_module()
        started, records = ray.get(self.board.view.remote())
        running = [j for j in self.refs.values() if j.key in started]
        waiting = [j for j in self.refs.values() if j.key not in started]
        left = expected_left_s(waiting, running, started, records, self.pool, time.time())
        parts = []
        for job in running:
            r = records.get(job.key)
            parts.append(f"{job.key} " + (f"it {r['iteration']}/{r['iterations']} ETA {r['eta_s'] / 60:.1f} min"
                                          if r else "starting"))
        return (f"[grid] {len(self.done)} done, {len(running)} running, {len(waiting)} waiting"
                + (f", {len(self.failed)} failed" if self.failed else "")
                + f" | {(time.monotonic() - self.started) / 60:.1f} min"
                + (f" | expected left {left / 60:.0f} min" if left is not None else "")
                + (" | " + ", ".join(parts) if parts else ""))

    def run(self) -> None:
        if not self.jobs:
            return
        ray = ray_module()
        self.token = secrets.token_hex(8)
        self.root.mkdir(parents=True, exist_ok=True)
        (self.root / TOKEN_FILE).write_text(self.token)
        unit = "GPU" if any(job.gpu_share > 0 for job in self.jobs) else "CPU"
        self.pool = float(ray.cluster_resources().get(unit, 0.0))
        self.board = ray.remote(_Board).options(num_cpus=0).remote(self.deadline_wall, START_WINDOW_S)
        self._task = ray.remote(run_job)
        for job in self.jobs:
            self._submit(job)
        expected = expected_left_s(self.jobs, [], {}, {}, self.pool, time.time())
        self.log(f"[grid] {len(self.jobs)} jobs on {self.pool:g} {unit}{'' if self.pool == 1 else 's'}"
                 + (f": expected {expected / 60:.0f} min at full load" if expected is not None else ""))
        last_line, window_told = time.monotonic(), False
        while self.refs:
            ready, _ = ray.wait(list(self.refs), num_returns=1, timeout=self.poll_s)
            for ref in ready:
                self._finish(ref)
            now = time.monotonic()
            if self.deadline is not None:
                if now >= self.deadline:
                    self.log("[grid] time limit: stopping the running jobs")
                    self.stop()
                    break
                if not window_told and now >= self.deadline - START_WINDOW_S:
                    window_told = True
                    self.log("[grid] near the time limit: only jobs expected to end before it start")
            if now - last_line >= self.line_s and self.refs:
                last_line = now
                self.log(self.progress_line())

    def stop(self) -> None:
        """Stop every running job (each saves a checkpoint), start no more, and wait for them."""
        if self.board is None:
            return
        ray = ray_module()
        ray.get(self.board.set_state.remote(STOP))
        started, _ = ray.get(self.board.view.remote())
        for ref, job in self.refs.items():
            if job.key not in started:
                ray.cancel(ref)  # not started yet: nothing to save
        while self.refs:
            ready, _ = ray.wait(list(self.refs), num_returns=1, timeout=self.poll_s)
            for ref in ready:
                self._finish(ref)
