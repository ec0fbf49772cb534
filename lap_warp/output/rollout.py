"""Recording a rollout of a task, its summary, and the output folder.

One record holds, per control step t and world n, the transition
(s_t, a_t, r_t, done_t): the state the policy acted on, what it output,
what the motors got, the reward terms and the end-of-episode flags. A world
that ends at step t is reset inside the step, so s_{t+1} is its new start.

Arrays in ``rollout.npz`` (T steps, N worlds, J joints):
  time [T, N]                 the world's simulation time at s_t (s, 0 at a reset)
  qpos [T, N, nq], qvel [T, N, nv]
  xpos_w [T, N, nbody, 3]     body positions of s_t (from a forward pass on qpos)
  obs [T, N, obs_dim]         the "policy" observation of s_t
  raw_action [T, N, A]        the policy's output (classic MuJoCo: the exported network's raw action, where it has one)
  command [T, N, J]           what was written to ctrl: the action term's output (task.applied_action), the
                              normalised torque command or the joint targets (rad) of position actions, after
                              the events' action latency and motor strength where the task has them
  torque [T, N, J]            the joint torque in N m: clip(command, ctrlrange) * gear, or for
                              position actions the PD torque averaged over the step's sub-steps
  reward [T, N]               the weighted sum the learner gets; reward_<term> [T, N] each term, unweighted
  done, time_out, terminated [T, N]; episode_step [T, N] (steps already taken in the episode)
  nonfinite, capacity_overflow [T, N]  terminations that are no fall: the state diverged, or ran out of sim.njmax
  fall_terms [T, N, K]        each termination term's value (fall_term_names [K]): which limit a fall crossed
  success [T, N]              where the task has one: the episode ends now in a success
  reached [T, N]              with success: the episode ends now, and came within the goal's radius at some step
  phase [T, N]                the task's phase step of s_t (0 where the task has no gait cycle)
  command_vel_w [T, N, 2]     the commanded planar velocity at s_t (m/s, world frame)
  command_dir [T, N] (rad), forward_speed [T, N] (m/s along command_dir; the robots' mean)
  foot_force [T, N, F]        each foot's normal contact force (N), the robots' feet in order (foot_names)
  target_xy [T, N, 2]         where the task has one (the rod task): the target on the floor (m)
  joint_names [J], body_names [nbody], foot_names [F], reward_terms, model_sha256 (of each robot's model file,
  in the robots' order, joined by ","), metadata (JSON)
"""

from __future__ import annotations

import datetime
import json
import shutil
import time
from pathlib import Path

import mujoco
import numpy as np
import torch

from lap_warp.errors import LapWarpError
from lap_warp.files import atomic_path, check_writable
from lap_warp.learn.evaluation import record_falls, scores_of_record
from lap_warp.learn.velocity_eval import AXES, held_command_term
from lap_warp.paths import resolve_path
from lap_warp.prior.demos import model_checksum
from lap_warp.sim.capacity import free_memory
from lap_warp.task_cfg import EvalCfg

OBS_GROUP = "policy"


# ------------------------------------------------------------------ outputs
# Every file play.py writes into --out.
OUTPUT_FILES = ("policy.pt", "policy.onnx", "scene.xml", "rollout.npz", "rollout.mp4", "rollout_mujoco.npz",
                "summary.json")
OUTPUT_DIRS = ("scene_assets",)  # the files scene.xml names, where it names any


def check_out_dir(path, overwrite: bool) -> Path:
    """Check the output folder before anything is computed or written: a
    folder (or none yet), empty unless ``overwrite``, and writable."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise LapWarpError(f"--out {out} is a file, not a folder")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise LapWarpError(f"output folder {out} exists and is not empty; pass --overwrite or choose another --out")
    check_writable(out, "--out")
    return out


def prepare_out_dir(path, overwrite: bool) -> Path:
    """Create the checked output folder. With ``overwrite``, the files of an
    earlier export are removed first, so none of them is left to pass for this
    one's (other files are kept)."""
    out = check_out_dir(path, overwrite)
    out.mkdir(parents=True, exist_ok=True)
    if overwrite:
        for name in OUTPUT_FILES:
            (out / name).unlink(missing_ok=True)
        for name in OUTPUT_DIRS:
            shutil.rmtree(out / name, ignore_errors=True)
    return out


def save_record(path: Path, record: dict) -> None:
    with atomic_path(path) as tmp:
        np.savez_compressed(tmp, **record)


def ctrl_limits(task) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-actuator command range [J] (CPU) that MuJoCo applies to ``ctrl``; +-inf where unlimited."""
    mjm = task.sim.mjm
    low = torch.full((mjm.nu,), -torch.inf)
    high = torch.full((mjm.nu,), torch.inf)
    for i in range(mjm.nu):
        # ctrllimited: 0 false, 1 true, 2 auto (limited where a range is given)
        flag = int(mjm.actuator_ctrllimited[i])
        lo, hi = (float(v) for v in mjm.actuator_ctrlrange[i])
        if flag == 1 or (flag == 2 and lo < hi):
            low[i], high[i] = lo, hi
    return low, high


# ---------------------------------------------------------------- recording
class Recorder:
    """Per-step snapshots kept on the task's device until ``arrays``."""

    def __init__(self, task):
        self.task = task
        self.terms = list(task.rewards.terms)
        mjm = task.sim.mjm
        self.gear = torch.tensor(mjm.actuator_gear[:, 0], dtype=torch.float32, device=task.device)
        self.ctrl_low, self.ctrl_high = (t.to(task.device) for t in ctrl_limits(task))
        self.steps: dict[str, list[torch.Tensor]] = {}
        self.held_command = held_command_term(task)

    def _add(self, key: str, value: torch.Tensor) -> None:
        self.steps.setdefault(key, []).append(value.detach().clone())

    def before_step(self, obs: torch.Tensor) -> None:
        """Record s_t (call before the step, after ``refresh_derived``)."""
        t = self.task
        self._add("time", t.sim.time)
        self._add("qpos", t.sim.qpos)
        self._add("qvel", t.sim.qvel)
        self._add("xpos_w", t.sim.xpos_w)
        self._add("obs", obs)
        self._add("episode_step", t.episode_steps)
        self._add("phase", t.phase)
        self._add("command_vel_w", t.command_vel_w)
        self._add("command_dir", t.command_dir)
        heading = torch.stack((torch.cos(t.command_dir), torch.sin(t.command_dir)), -1)
        speeds = [(r.base.lin_vel_w[:, :2] * heading).sum(-1) for r in t.robots.values()]
        self._add("forward_speed", torch.stack(speeds).mean(0))
        self._add("foot_force", torch.cat([r.foot_forces for r in t.robots.values()], -1))
        if self.held_command is not None:  # a body-frame velocity command: what its tracking is judged on
            self._add("velocity_command_b", self.held_command.command)
            base = t.robot.base
            self._add("base_vel_b", torch.cat((base.lin_vel_b[:, :2], base.ang_vel_b[:, 2:]), -1))
        for key, value in t.recorded_state().items():
            self._add(key, value)

    def after_step(self, raw_action: torch.Tensor | None, reward: torch.Tensor, done: torch.Tensor) -> None:
        """Record a_t, r_t and the flags of the step just taken."""
        t = self.task
        if raw_action is not None:
            self._add("raw_action", raw_action)
        command = t.actuated  # what went to ctrl: the action term's output after latency and motor strength
        self._add("command", command)
        if t.sim.track_force:  # a force that changes within the step: its mean over the sub-steps
            self._add("torque", t.sim.force_mean * self.gear)
        else:
            self._add("torque", torch.maximum(torch.minimum(command, self.ctrl_high), self.ctrl_low) * self.gear)
        self._add("reward", reward)
        for name in self.terms:
            self._add(f"reward_{name}", t.rewards.last_values[name])
        self._add("done", done.bool())
        self._add("time_out", t.time_out)
        self._add("terminated", t.terminated)
        self._add("nonfinite", t.nonfinite)
        self._add("capacity_overflow", t.capacity_overflow)
        self._add("fall_terms", t.terminations.last_values)
        if hasattr(t, "last_success"):  # a task with its own success (the rod task)
            self._add("success", t.last_success)
            self._add("reached", t.last_reached)

    def arrays(self, metadata: dict) -> dict:
        """The record as numpy arrays (one host transfer), with names and metadata."""
        t = self.task
        out = {k: torch.stack(v).cpu().numpy() for k, v in self.steps.items()}
        for k, v in out.items():
            if v.dtype == np.float64:
                out[k] = v.astype(np.float32)
        mjm = t.sim.mjm
        # The actuated joints in actuator order (with their robot's prefix where a scene has several).
        joints = t.sim.names(mujoco.mjtObj.mjOBJ_JOINT, mjm.njnt)
        out["joint_names"] = np.array([joints[int(j)] for j in mjm.actuator_trnid[:, 0]], dtype=np.str_)
        out["body_names"] = np.array(t.sim.names(mujoco.mjtObj.mjOBJ_BODY, mjm.nbody), dtype=np.str_)
        out["reward_terms"] = np.array(self.terms, dtype=np.str_)
        out["fall_term_names"] = np.array(t.terminations.names, dtype=np.str_)
        out["foot_names"] = np.array([r.prefix + g for r in t.robots.values() for g in r.cfg.foot_geoms], dtype=np.str_)
        out["model_sha256"] = np.array(",".join(model_checksum(resolve_path(r.cfg.model)) for r in t.robots.values()))
        out["control_dt"] = np.float64(t.control_dt)
        meta = metadata | {"reward_weights": t.rewards.weights,
                           "trunk_bodies": {n: r.prefix + r.cfg.trunk_body for n, r in t.robots.items()},
                           "robots": list(t.robots),
                           "torque_units": "command: torque / gear in ctrlrange; torque: N m"}
        out["metadata"] = np.array(json.dumps(meta, sort_keys=True))
        return out


def refresh_derived(task) -> None:
    """Recompute body positions etc. from qpos / qvel: after a physics step they
    belong to the last sub-step's start. Changes no state the next step uses."""
    task.sim.forward()


def run_rollout(task, act, steps: int, refresh=refresh_derived, progress=None, command=None) -> Recorder:
    """Step ``task`` ``steps`` times with ``act(obs TensorDict) -> raw action``;
    ``progress(done)`` is called after each step; ``command`` (a
    ``lap_warp.output.commands.CommandSchedule``) sets the velocity command of
    each step before the policy sees it. After the first step, a record that
    would not fit in memory is refused."""
    if steps < 1:
        raise LapWarpError(f"--steps must be >= 1, got {steps}")
    recorder = Recorder(task)
    obs = task.get_observations()
    with torch.no_grad():
        for step in range(steps):
            if command is not None:  # after the step's resets, which draw the task's own command
                command.apply(task, step)
                obs = task.compute_observations()
            refresh(task)
            recorder.before_step(obs[OBS_GROUP])
            raw = act(obs)
            obs, reward, done, _ = task.step(raw)
            recorder.after_step(raw, reward, done)
            if step == 0:
                check_record_fits(recorder, steps)
            if progress is not None:
                progress(step + 1)
    task.sim.check_capacity(worlds=False)
    return recorder


def check_record_fits(recorder: Recorder, steps: int) -> None:
    """Refuse a rollout whose record would not fit: its snapshots stay on the task's
    device until the end, and are then stacked and copied to the host (twice the size)."""
    per_step = sum(v[0].numel() * v[0].element_size() for v in recorder.steps.values())
    need = 2 * steps * per_step
    free, where = free_memory(str(recorder.task.device))
    if need > free:
        raise LapWarpError(f"--steps {steps} x {recorder.task.num_envs} worlds: the rollout record would take about "
                           f"{need / 2**30:.1f} GiB ({per_step / 1024:.0f} KiB a step), more than the "
                           f"{free / 2**30:.1f} GiB {where}; record fewer steps or worlds")


class Progress:
    """Progress lines of a long loop: ``[lap-warp] warp rollout: 200/1000 steps,
    48 steps/s, ETA 0:00:17``, the first once the first items give a rate
    (``first_s`` after the first one, which may compile or capture), then every
    ``every_s``, and a last line with the total time."""

    def __init__(self, label: str, total: int, unit: str = "steps", first_s: float = 2.0, every_s: float = 10.0,
                 clock=time.monotonic, out=print):
        self.label, self.total, self.unit = label, total, unit
        self.first_s, self.every_s, self.clock, self.out = first_s, every_s, clock, out
        self.started = clock()
        self.first_done = self.printed = None

    def __call__(self, done: int) -> None:
        now = self.clock()
        if self.first_done is None:
            self.first_done = now
        if done >= self.total:
            self.out(f"[lap-warp] {self.label}: {self.total} {self.unit} in {now - self.started:.1f} s", flush=True)
            return
        waited = now - (self.printed if self.printed is not None else self.first_done)
        if done < 2 or waited < (self.every_s if self.printed is not None else self.first_s):
            return
        rate = (done - 1) / max(now - self.first_done, 1e-9)
        eta = datetime.timedelta(seconds=int((self.total - done) / rate))
        self.out(f"[lap-warp] {self.label}: {done}/{self.total} {self.unit}, {rate:,.1f} {self.unit}/s, ETA {eta}",
                 flush=True)
        self.printed = now


# ------------------------------------------------------------------ summary
def summarize(record: dict, style_term: str = "style") -> dict:
    """The paper's metric on the first episode of each world (``first_episodes``:
    task and style returns, fall share; episodes still running at the end are
    not scored), then per-step means and statistics of every episode of one
    record (numpy arrays)."""
    done, time_out = record["done"], record["time_out"]
    falls = record_falls(record)
    lengths = (record["episode_step"][done] + 1).astype(int)
    steps, worlds = done.shape
    summary = {
        "first_episodes": scores_of_record(record),
        "steps": int(steps),
        "num_envs": int(worlds),
        "reward_per_step": float(record["reward"].mean()),
        "task_reward_per_step": _mean_or_none(record, "reward_task"),
        "style_reward_per_step": _mean_or_none(record, f"reward_{style_term}"),
        "reward_terms_per_step": {str(n): float(record[f"reward_{n}"].mean()) for n in record["reward_terms"]},
        "forward_speed_mean": float(record["forward_speed"].mean()),
        "episodes_ended": int(done.sum()),
        "episode_lengths": lengths.tolist(),
        "episode_length_mean": float(lengths.mean()) if lengths.size else None,
        # Episodes still running at the end count with the steps they have had.
        "episode_length_mean_with_running": float(
            np.concatenate((lengths, (record["episode_step"][-1] + 1)[~done[-1]])).mean()
        ),
        "falls": int(falls.sum()),
        "time_outs": int(time_out.sum()),
        "diverged": int(record["nonfinite"].sum()),
        "capacity_resets": int(record["capacity_overflow"].sum()),
        "falls_per_world_episode": float(falls.sum() / (done.sum() + (~done[-1]).sum())),
    }
    if "velocity_command_b" in record:
        summary["velocity"] = velocity_tracking(record)
    return summary


def velocity_tracking(record: dict, skip_s: float = EvalCfg.velocity_skip_s) -> dict:
    """The RMS of the base's body-frame velocity after each step (forward, lateral, yaw rate) against
    the step's command, over every world's steps from ``skip_s`` into its episode on: the evaluation's
    ``track_rms``, and the deploy runner's, of the commands the rollout held. A step that ends an
    episode is not counted (the state after it is the next episode's start)."""
    after = record["episode_step"][1:]  # the state after step t is the one recorded before step t + 1
    counted = after >= int(round(skip_s / float(record["control_dt"])))
    error = (record["base_vel_b"][1:] - record["velocity_command_b"][:-1]).astype(np.float64)[counted]
    rms = np.sqrt((error ** 2).mean(0)) if error.size else [None] * 3
    return {"skip_s": skip_s, "counted_steps": int(counted.sum()),
            "track_rms": {axis: None if v is None else float(v) for axis, v in zip(AXES, rms)}}


def _mean_or_none(record: dict, key: str):
    return float(record[key].mean()) if key in record else None
