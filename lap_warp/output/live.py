"""The policy acting live in a task's worlds: the simulation loop of the viewers, apart from
any drawing, so that it runs, and is tested, without a browser or a window.

``LiveSim.tick`` takes the control steps that the wall clock says are due at the speed
factor (none while paused, except a single step asked for), at most ``max_steps`` a tick,
so that a slow simulation runs slower than real time instead of falling ever further
behind. The controls (``set_command``, ``pause``, ``request_step``, ``request_reset``,
``set_speed``, ``select_world``) may be called from other threads (a web server's): they
take effect at the next tick, between two control steps.

The command of a task with a body-frame velocity command (``body_velocity``) is steered
by holding it (``body_velocity.hold``) in every world; ``release_command`` gives the worlds
back their drawn commands. A ``CheckpointPolicy`` that follows a run folder loads the
newest checkpoint there as training writes it.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from pathlib import Path

import numpy as np
import torch

from lap_warp.errors import LapWarpError
from lap_warp.learn.rl import checkpoint_iteration, run_checkpoints
from lap_warp.mdp.commands import body_velocity
from lap_warp.output.rollout import OBS_GROUP

TASK_TERM = "task"  # the reward term whose episode sum is the paper's task return
COMMAND_NAMES = ("vx", "vy", "wz")  # body frame: m/s forward, m/s to the left, rad/s counter-clockwise


class CheckpointPolicy:
    """The inference policy of a runner that holds a checkpoint; with ``follow`` (a run
    folder), every ``poll_s`` it looks for a newer checkpoint there and loads it."""

    def __init__(self, runner, device: str, checkpoint: Path, follow: Path | None = None, poll_s: float = 2.0,
                 clock=time.monotonic):
        self.runner, self.device, self.checkpoint = runner, device, Path(checkpoint)
        self.follow, self.poll_s, self.clock = (Path(follow) if follow is not None else None), poll_s, clock
        self.policy = runner.get_inference_policy(device)
        self.iteration = _iteration(self.checkpoint)
        self.loaded_at = time.time()
        self.error = ""  # why the newest checkpoint could not be loaded, if it could not
        self._polled = clock()

    def __call__(self, obs):
        return self.policy(obs)

    def poll(self) -> str | None:
        """Load a newer checkpoint of the followed run, at most every ``poll_s``; a line that
        says what happened, or None where nothing did."""
        if self.follow is None or self.clock() - self._polled < self.poll_s:
            return None
        self._polled = self.clock()
        found = run_checkpoints(self.follow)
        if not found or found[-1] == self.checkpoint or _iteration(found[-1]) <= self.iteration:
            return None
        newest = found[-1]
        try:
            self.runner.load_checkpoint(newest, policy_only=True)
        except (LapWarpError, OSError, RuntimeError, EOFError) as e:  # a file being replaced, or networks that differ
            line = f"[lap-warp] viewer: kept {self.checkpoint.name}; {newest.name} did not load: {e}"
            if line != self.error:
                self.error = line
                return line
            return None
        self.policy = self.runner.get_inference_policy(self.device)
        self.checkpoint, self.iteration, self.loaded_at, self.error = newest, _iteration(newest), time.time(), ""
        return f"[lap-warp] viewer: loaded {newest} (iteration {self.iteration})"


def _iteration(path: Path) -> int:
    try:
        return checkpoint_iteration(path)
    except ValueError:  # a file not named model_<iteration>.pt
        return -1


class LiveSim:
    """``task`` stepped by ``policy(obs TensorDict) -> raw action`` at the wall clock's pace.

    ``history`` control steps of the selected world are kept for the plots: each reward
    term's weighted value per step and the running episode's task return."""

    def __init__(self, task, policy, clock=time.monotonic, max_steps: int = 10, history: int = 500):
        self.task, self.policy, self.clock, self.max_steps = task, policy, clock, max_steps
        self.control_dt = task.control_dt
        term = task.commands.velocity
        self.command_term = term if isinstance(term, body_velocity) else None
        self.terms = list(task.rewards.terms)
        self.weights = np.array([task.rewards.weights.get(n, 0.0) for n in self.terms])
        self.paused, self.speed, self.world = False, 1.0, 0
        self.steps = 0  # control steps taken
        self.ticks = 0  # ticks ended: one ended after a pause took no step the pause did not allow
        self.version = 0  # counts the changes of the worlds' state: steps, resets, commands
        self.sim_time = 0.0  # s simulated since the start, steps x control_dt
        self.task_return = torch.zeros(task.num_envs, device=task.device)  # the running episode's
        self.last_return = torch.full((task.num_envs,), math.nan, device=task.device)  # the last ended episode's
        self.history = deque(maxlen=history)  # (sim time, episode step, weighted terms [K], task return, done)
        self.messages: deque[str] = deque(maxlen=20)  # what the policy source said (a reload)
        self._lock = threading.Lock()
        self._requested_steps = 0
        self._reset, self._command, self._command_changed = False, None, False
        self._due = 0.0  # control steps owed to the clock, less than one after a tick
        self._last = clock()
        self._rate = deque(maxlen=64)  # (wall time, sim time) of the recent ticks: the real-time factor
        with torch.no_grad():
            self.obs = task.reset_all()

    # ------------------------------------------------------------ controls
    @property
    def steerable(self) -> bool:
        """The task commands a body-frame velocity, which the controls can hold."""
        return self.command_term is not None

    def command_ranges(self) -> list[tuple[float, float]]:
        """[low, high] of vx, vy and wz the task draws its commands from (what it was trained on)."""
        if self.command_term is None:
            return []
        low, high = self.command_term.low.tolist(), self.command_term.high.tolist()
        return list(zip(low, high))

    def set_command(self, vx: float, vy: float, wz: float) -> None:
        """Hold (vx, vy, wz), body frame, in every world from the next control step."""
        if self.command_term is None:
            raise LapWarpError(f"task {type(self.task).__name__} has no body-frame velocity command to steer")
        values = [float(v) for v in (vx, vy, wz)]
        if not all(math.isfinite(v) for v in values):
            raise LapWarpError(f"a command is finite (vx, vy, wz), got {values}")
        with self._lock:
            self._command, self._command_changed = values, True

    def release_command(self) -> None:
        """Give the worlds back the commands the task draws."""
        with self._lock:
            self._command, self._command_changed = None, self.command_term is not None

    @property
    def held_command(self) -> list[float] | None:
        """The command held from the controls, or None where the task draws its own."""
        return self._command

    def pause(self, paused: bool = True) -> None:
        with self._lock:
            self.paused = bool(paused)
            self._due = 0.0

    def toggle_pause(self) -> bool:
        with self._lock:
            self.paused, self._due = not self.paused, 0.0
            return self.paused

    def request_step(self, count: int = 1) -> None:
        """Take ``count`` control steps at the next tick, paused or not."""
        with self._lock:
            self._requested_steps += int(count)

    def request_reset(self) -> None:
        """Start a new episode in every world at the next tick."""
        with self._lock:
            self._reset = True

    def set_speed(self, factor: float) -> None:
        """Simulated seconds per wall-clock second (the most the machine allows)."""
        factor = float(factor)
        if not 0 < factor < math.inf:
            raise LapWarpError(f"the speed factor must be > 0 and finite, got {factor}")
        with self._lock:
            self.speed = factor

    def select_world(self, world: int) -> None:
        """The world whose terms the plots show (and a viewer follows)."""
        world = int(world)
        if not 0 <= world < self.task.num_envs:
            raise LapWarpError(f"world {world} is not one of the task's 0 to {self.task.num_envs - 1}")
        with self._lock:
            if world != self.world:
                self.world = world
                self.history.clear()

    # ---------------------------------------------------------------- loop
    def tick(self, budget_s: float | None = None) -> int:
        """Apply what the controls asked, then take the control steps due, within ``budget_s`` of
        wall time if given (the rest is dropped); returns how many it took."""
        now = self.clock()
        elapsed, self._last = now - self._last, now
        with self._lock:
            reset, self._reset = self._reset, False
            changed, self._command_changed = self._command_changed, False
            command = self._command
            if self.paused:
                due = 0
            else:
                self._due += max(elapsed, 0.0) * self.speed / self.control_dt
                due = int(self._due + 1e-6)  # a step due but for the clock's rounding is due
                self._due = max(self._due - due, 0.0)
            steps = min(due + self._requested_steps, self.max_steps)
            requested = min(self._requested_steps, steps)
            if due + self._requested_steps > self.max_steps:
                self._due = 0.0  # behind the clock: what is owed is dropped, not caught up later
            self._requested_steps = max(self._requested_steps - steps, 0) if self.paused else 0
        message = self.policy.poll() if hasattr(self.policy, "poll") else None
        if message:
            self.messages.append(message)
            print(message, flush=True)
        with torch.no_grad():
            if reset:
                self.obs = self.task.reset_all()
                self.task_return.zero_()
                self.history.clear()
                self.version += 1
            if changed:
                self._apply_command(command)
            taken = 0
            while taken < steps and (taken == 0 or budget_s is None or self.clock() - now < budget_s):
                if self.paused and taken >= requested:
                    break  # paused during the tick: the pause holds from the next step, not the next tick
                self._step()
                taken += 1
        self._rate.append((now, self.sim_time))
        self.ticks += 1
        return taken

    def _apply_command(self, command) -> None:
        if command is None:
            self.command_term.release()
        else:
            self.command_term.hold(command)
        self.obs = self.task.compute_observations()  # the policy acts on the command from this step on
        self.version += 1

    def _step(self) -> None:
        task = self.task
        self.obs, _, done, _ = task.step(self.policy(self.obs))
        values = task.rewards.last_values
        if TASK_TERM in values:
            self.task_return += values[TASK_TERM]
        self.last_return = torch.where(done, self.task_return, self.last_return)
        w = self.world
        row = np.array([float(values[n][w]) for n in self.terms]) * self.weights
        self.history.append((self.sim_time + self.control_dt, int(task.episode_steps[w]), row,
                             float(self.task_return[w]), bool(done[w])))
        self.task_return = torch.where(done, 0.0, self.task_return)
        self.steps += 1
        self.version += 1
        self.sim_time += self.control_dt

    # ------------------------------------------------------------- reading
    def real_time_factor(self, window_s: float = 2.0) -> float:
        """Simulated seconds per wall-clock second over the last ``window_s`` of ticks."""
        if len(self._rate) < 2:
            return 0.0
        last_wall, last_sim = self._rate[-1]
        first = next(((w, s) for w, s in self._rate if last_wall - w <= window_s), self._rate[0])
        span = last_wall - first[0]
        return (last_sim - first[1]) / span if span > 0 else 0.0

    def command_now(self) -> np.ndarray:
        """[N, 3] (vx, vy, wz) the policy reads in each world now ([N, 0] where the task has none)."""
        if self.command_term is None:
            return np.zeros((self.task.num_envs, 0))
        return self.command_term.command.detach().cpu().numpy()

    def poses(self, worlds) -> tuple[np.ndarray, np.ndarray]:
        """Body positions [W, nbody, 3] and orientations [W, nbody, 4] (w, x, y, z) of ``worlds``, from qpos now."""
        sim = self.task.sim
        sim.kinematics()  # a physics step leaves the bodies at its last sub-step's start
        index = torch.as_tensor(worlds, dtype=torch.long, device=self.task.device)
        return sim.xpos_w[index].cpu().numpy(), sim.xquat_w[index].cpu().numpy()

    def planar_velocities(self, worlds) -> tuple[np.ndarray, np.ndarray]:
        """The commanded and the actual planar velocity of the base, world frame, [W, 2] each (m/s)."""
        index = torch.as_tensor(worlds, dtype=torch.long, device=self.task.device)
        actual = self.task.robot.base.lin_vel_w[index, :2]
        commanded = self.task.command_vel_w[index] if self.task.commands.velocity is not None else actual * 0
        return commanded.cpu().numpy(), actual.cpu().numpy()

    def plot_data(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The selected world's recent steps: sim time [H] and each reward term's weighted value
        [H, K]; then the running episode's steps (those kept): their time in the episode [E] and
        the task return so far [E]."""
        rows = list(self.history)
        if not rows:
            empty = np.zeros(0)
            return empty, np.zeros((0, len(self.terms))), empty, empty
        time_s = np.array([r[0] for r in rows])
        ended = [i for i, r in enumerate(rows) if r[4]]
        episode = rows[ended[-1] + 1:] if ended else rows
        episode_s = np.array([r[1] for r in episode], dtype=float) * self.control_dt
        return time_s, np.stack([r[2] for r in rows]), episode_s, np.array([r[3] for r in episode])

    def policy_obs(self) -> torch.Tensor:
        """[obs_dim] the "policy" observation of the selected world: what the policy reads next."""
        return self.obs[OBS_GROUP][self.world]
