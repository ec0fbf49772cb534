"""The contract with rsl-rl 5.5 in one place: the VecEnv adapter, the runner
config, atomic checkpoints and resuming."""

from __future__ import annotations

from pathlib import Path

import torch
from rsl_rl.env import VecEnv
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils.logger import Logger

from lap_warp.errors import LapWarpError
from lap_warp.files import atomic_path
from lap_warp.task_cfg import RunnerCfg


class RslRlVecEnv(VecEnv):
    """rsl-rl's view of a task. Time-outs are reported in ``extras`` so PPO
    bootstraps them; episode statistics are reported once per rollout."""

    def __init__(self, task, cfg_dict: dict | None = None):
        self.task = task
        self.num_envs = task.num_envs
        self.num_actions = task.num_actions
        self.max_episode_length = task.max_episode_length
        self.device = task.device
        self.cfg = cfg_dict or {}
        self.log_interval = task.cfg.runner.num_steps_per_env
        self._steps = 0

    @property
    def episode_length_buf(self) -> torch.Tensor:
        return self.task.episode_length_buf

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        self.task.episode_length_buf.copy_(value)

    def get_observations(self):
        return self.task.get_observations()

    def step(self, actions: torch.Tensor):
        obs, reward, done, extras = self.task.step(actions)
        self._steps += 1
        if self._steps % self.log_interval == 0:
            extras["log"] = self.task.pop_episode_log()
        return obs, reward, done.long(), extras


def runner_dict(cfg: RunnerCfg, run_name: str = "") -> dict:
    """rsl-rl 5.5's nested training config from our flat, typed one."""
    model = {
        "class_name": "rsl_rl.models.MLPModel",
        "hidden_dims": list(cfg.hidden_dims),
        "activation": cfg.activation,
        "obs_normalization": cfg.obs_normalization,
    }
    return {
        "num_steps_per_env": cfg.num_steps_per_env,
        "save_interval": cfg.save_interval,
        "run_name": run_name,
        "logger": "tensorboard",
        # rsl-rl's NaN check reads three device values back every step (a host
        # sync); the task guarantees finite outputs instead: a diverged world
        # is reset before its observation and its reward is zeroed.
        "check_for_nan": False,
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "actor": model
        | {"distribution_cfg": {"class_name": "rsl_rl.modules.GaussianDistribution", "init_std": cfg.init_std}},
        "critic": dict(model),
        "algorithm": {
            "class_name": _algorithm_class(cfg),
            "learning_rate": cfg.learning_rate,
            "schedule": cfg.schedule,
            "desired_kl": cfg.desired_kl,
            "num_learning_epochs": cfg.num_learning_epochs,
            "num_mini_batches": cfg.num_mini_batches,
            "clip_param": cfg.clip_param,
            "gamma": cfg.gamma,
            "lam": cfg.lam,
            "entropy_coef": cfg.entropy_coef,
            "value_loss_coef": cfg.value_loss_coef,
            "max_grad_norm": cfg.max_grad_norm,
        },
    }


def _algorithm_class(cfg: RunnerCfg) -> str:
    if cfg.graph_update:
        return "lap_warp.ppo:GraphedPPO"
    return "lap_warp.ppo:SyncFreePPO" if cfg.sync_free_update else "rsl_rl.algorithms.PPO"


def atomic_torch_save(obj, path: str | Path) -> None:
    """A crash leaves the previous checkpoint intact, never a truncated one."""
    with atomic_path(path) as tmp:
        torch.save(obj, tmp)


class EpisodeLogger(Logger):
    """rsl-rl's logger without a host sync per step.

    rsl-rl's own logger copies the returns of finished episodes to the host
    at every step; this one sums them on the device and hands rsl-rl the mean
    return and length of the episodes that ended in the iteration, once per
    iteration (so "Mean reward" is that mean, not a mean over the last 100
    episodes)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        zero = lambda: torch.zeros((), device=self.device)  # noqa: E731
        self._ended, self._ended_return, self._ended_length = zero(), zero(), zero()

    def process_env_step(self, rewards, dones, extras, intrinsic_rewards=None) -> None:
        if self.writer is None:
            return
        if "log" in extras:
            self.ep_extras.append(extras["log"])
        self.cur_reward_sum += rewards
        self.cur_episode_length += 1
        ended = dones > 0
        self._ended += ended.sum()
        self._ended_return += torch.where(ended, self.cur_reward_sum, 0.0).sum()
        self._ended_length += torch.where(ended, self.cur_episode_length, 0.0).sum()
        self.cur_reward_sum.masked_fill_(ended, 0.0)
        self.cur_episode_length.masked_fill_(ended, 0.0)

    def flush_ended(self) -> None:
        """Move the iteration's ended-episode means into rsl-rl's buffers."""
        count, total_return, total_length = torch.stack((self._ended, self._ended_return, self._ended_length)).tolist()
        if count > 0:  # otherwise the previous iteration's means stand
            self.rewbuffer.clear()
            self.lenbuffer.clear()
            self.rewbuffer.append(total_return / count)
            self.lenbuffer.append(total_length / count)
            for total in (self._ended, self._ended_return, self._ended_length):
                total.zero_()

    def log(self, *args, **kwargs) -> None:
        if self.writer is not None:
            self.flush_ended()
        super().log(*args, **kwargs)


class Runner(OnPolicyRunner):
    """rsl-rl's on-policy runner with atomic checkpoints that also name the
    task, and a logger that keeps the rollout free of host syncs."""

    task_name: str = ""

    def __init__(self, env, train_cfg: dict, log_dir: str | None = None, device: str = "cpu"):
        super().__init__(env, train_cfg, log_dir=log_dir, device=device)
        self.logger = EpisodeLogger(
            log_dir=log_dir, cfg=self.cfg, env_cfg=self.env.cfg, num_envs=self.env.num_envs,
            is_distributed=self.is_distributed, gpu_world_size=self.gpu_world_size,
            gpu_global_rank=self.gpu_global_rank, device=self.device,
        )

    def save(self, path: str, infos: dict | None = None) -> None:
        state = self.alg.save()
        state["iter"] = self.current_learning_iteration
        state["infos"] = (infos or {}) | {"task": self.task_name}
        atomic_torch_save(state, path)
        self.logger.save_model(path, self.current_learning_iteration)

    def load_checkpoint(self, path: Path) -> int:
        """Load weights, optimiser and iteration; returns the next iteration."""
        try:
            state = torch.load(path, weights_only=False, map_location=self.device)
        except Exception as e:  # a truncated or foreign file
            raise LapWarpError(f"cannot read checkpoint {path}: {e}") from None
        saved_task = (state.get("infos") or {}).get("task")
        if saved_task and self.task_name and saved_task != self.task_name:
            raise LapWarpError(f"checkpoint {path} is from task '{saved_task}', not '{self.task_name}'")
        try:
            self.alg.load(state, None, True)
        except RuntimeError as e:
            raise LapWarpError(f"checkpoint {path} does not fit this task's networks: {e}") from None
        # rsl-rl stores the iteration it saved at; training resumes after it.
        self.current_learning_iteration = int(state["iter"]) + 1
        return self.current_learning_iteration


def checkpoint_iteration(path: Path) -> int:
    return int(path.stem.split("_")[-1])


def latest_checkpoint(run_dir: Path) -> Path:
    ckpts = sorted(run_dir.glob("model_*.pt"), key=checkpoint_iteration)
    if not ckpts:
        raise LapWarpError(f"no checkpoint (model_<iteration>.pt) in {run_dir}")
    return ckpts[-1]


def new_run_dir(parent: Path, name: str) -> Path:
    """A folder made for this run alone: ``name``, or ``name_2``, ``name_3``...
    when another run (started in the same second, as a sweep's parallel jobs
    are) already has it. Made with one exclusive mkdir, so two processes
    cannot both take the same one and mix their logs and checkpoints."""
    parent.mkdir(parents=True, exist_ok=True)
    for n in range(1, 1000):
        path = parent / (name if n == 1 else f"{name}_{n}")
        try:
            path.mkdir()
            return path
        except FileExistsError:
            continue
    raise LapWarpError(f"no free run folder for {name} under {parent} (999 taken)")


def find_checkpoint(spec: str, log_root: Path, task_name: str) -> Path:
    """A checkpoint from a file, a run folder, or ``latest`` (newest run of the task)."""
    if spec == "latest":
        task_dir = log_root / task_name
        runs = sorted((d for d in task_dir.glob("*") if d.is_dir() and any(d.glob("model_*.pt"))), key=lambda d: d.stat().st_mtime)
        if not runs:
            raise LapWarpError(f"no runs with checkpoints under {task_dir}")
        return latest_checkpoint(runs[-1])
    path = Path(spec)
    if path.is_dir():
        return latest_checkpoint(path)
    if path.is_file():
        return path
    raise LapWarpError(f"checkpoint not found: {spec} (give a file, a run folder, or 'latest')")
