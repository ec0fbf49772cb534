"""The contract with rsl-rl 5.5 in one place: the VecEnv adapter, the runner
config, atomic checkpoints and resuming (its logger: ``lap_warp.learn.episode_log``)."""

from __future__ import annotations

import contextlib
import io
import os
import signal
from pathlib import Path

import torch
import yaml
from rsl_rl.env import VecEnv
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils.log_writer import LogWriter

from lap_warp.config import at_least, between, check_values, non_empty, one_of, positive, to_dict
from lap_warp.errors import Interrupted, LapWarpError
from lap_warp.files import atomic_path, write_json
from lap_warp.learn.episode_log import EpisodeLogger
from lap_warp.learn.loggers import logger_cfg
from lap_warp.learn.stopping import GracefulStop
from lap_warp.paths import source_commit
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


# rsl-rl 5.5's activation names (rsl_rl.utils.resolve_nn_activation) and PPO's schedules.
ACTIVATIONS = ("elu", "selu", "relu", "crelu", "lrelu", "tanh", "sigmoid", "softplus", "gelu", "swish", "mish",
               "identity")
RUNNER_RULES = {
    "num_steps_per_env": at_least(1),
    "max_iterations": at_least(1),
    "save_interval": at_least(1),
    "hidden_dims": non_empty(at_least(1)),
    "activation": one_of(*ACTIVATIONS),
    "init_std": positive(),
    "learning_rate": positive(),
    "schedule": one_of("adaptive", "fixed"),
    "desired_kl": positive(),
    "num_learning_epochs": at_least(1),
    "num_mini_batches": at_least(1),
    "clip_param": positive(),
    "gamma": between(0.0, 1.0),
    "lam": between(0.0, 1.0),
    "entropy_coef": at_least(0.0),
    "value_loss_coef": at_least(0.0),
    "max_grad_norm": positive(),
    "adam_eps": positive(),
    "paper_rollout": at_least(1),
}
RSL_RL_ADAM_EPS = 1e-8  # torch's default, which rsl-rl's own update keeps


def check_runner_cfg(cfg: RunnerCfg, num_envs: int) -> None:
    """The runner's values mean something, and a minibatch holds at least one sample."""
    check_values(cfg, RUNNER_RULES, "runner.")
    if num_envs * cfg.num_steps_per_env < cfg.num_mini_batches:
        raise LapWarpError(f"runner.num_mini_batches {cfg.num_mini_batches} is more than the {num_envs} x "
                           f"{cfg.num_steps_per_env} samples of a rollout (env.num_envs x runner.num_steps_per_env)")
    if cfg.advantage_per_minibatch and num_envs * cfg.num_steps_per_env < 2 * cfg.num_mini_batches:
        raise LapWarpError(f"runner.advantage_per_minibatch needs 2 samples a minibatch at least (their std): "
                           f"{num_envs} x {cfg.num_steps_per_env} samples in {cfg.num_mini_batches} minibatches")
    if cfg.adam_eps != RSL_RL_ADAM_EPS and _algorithm_class(cfg) == "rsl_rl.algorithms.PPO":
        raise LapWarpError(f"runner.adam_eps {cfg.adam_eps:g} needs lap_warp's update (runner.graph_update or "
                           f"runner.sync_free_update true): rsl-rl's own keeps Adam's {RSL_RL_ADAM_EPS:g}")


def runner_dict(cfg: RunnerCfg, run_name: str = "", logger: str = "tensorboard") -> dict:
    """rsl-rl 5.5's nested training config from our flat, typed one; ``logger``: train.py's ``--logger``."""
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
        "logger": logger_cfg(logger),
        # rsl-rl's NaN check reads three device values back every step (a host
        # sync); the task guarantees finite outputs instead: a diverged world
        # is reset before its observation and its reward is zeroed.
        "check_for_nan": False,
        "tf32_matmul": cfg.tf32_matmul,
        "obs_groups": {"actor": ["policy"], "critic": ["critic" if cfg.privileged_critic else "policy"]},
        "actor": model | {"distribution_cfg": {"class_name": "rsl_rl.modules.GaussianDistribution",
                                               "init_std": cfg.init_std, "std_type": "log" if cfg.log_std else "scalar"}},
        "critic": dict(model),
        "orthogonal_init": cfg.orthogonal_init,  # read by Runner, not rsl-rl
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
            "use_clipped_value_loss": cfg.clipped_value_loss,
            "normalize_advantage_per_mini_batch": cfg.advantage_per_minibatch,
        # lap_warp's update alone takes an epsilon (check_runner_cfg refuses another for rsl-rl's own).
        } | ({"adam_eps": cfg.adam_eps} if _takes_adam_eps(cfg) else {}),
    }


def _takes_adam_eps(cfg: RunnerCfg) -> bool:
    return cfg.adam_eps != RSL_RL_ADAM_EPS and _algorithm_class(cfg) != "rsl_rl.algorithms.PPO"


def _algorithm_class(cfg: RunnerCfg) -> str:
    if cfg.graph_update:
        return "lap_warp.learn.ppo:GraphedPPO"
    return "lap_warp.learn.ppo:SyncFreePPO" if cfg.sync_free_update else "rsl_rl.algorithms.PPO"


def atomic_torch_save(obj, path: str | Path) -> None:
    """A crash leaves the previous checkpoint intact, never a truncated one."""
    with atomic_path(path) as tmp:
        torch.save(obj, tmp)


class Runner(OnPolicyRunner):
    """rsl-rl's on-policy runner with atomic checkpoints that also name the
    task, a logger that keeps the rollout free of host syncs, and a clean
    stop: with ``stop`` (a ``GracefulStop``) set, a signal ends training
    after the iteration it arrives in, with a checkpoint of that iteration."""

    task_name: str = ""
    stop: GracefulStop | None = None
    evaluator = None  # a lap_warp.learn.evaluation.Evaluator, on the rank that logs
    videos = None  # films of the policy (lap_warp.output.training_video.TrainingVideos), on the rank that logs
    progress = 0.0  # iterations done over the run's, for terms that follow training
    train_time_before_s = 0.0  # training time of the pieces before a resume (rsl-rl's clock starts at 0)
    commits_before: tuple = ()  # the code versions that trained the pieces before a resume
    curricula_afresh: list = []  # curricula with a state that the loaded checkpoint lacked (they start afresh)
    guidance_state: dict = {}
    _saved_at = -1  # the iteration whose checkpoint _save_checkpoint_once wrote

    def __init__(self, env, train_cfg: dict, log_dir: str | None = None, device: str = "cpu", verbose: bool = False):
        # Process-wide in torch: set from each run's config, so that one run's choice never leaks into the next.
        torch.backends.cuda.matmul.allow_tf32 = bool(train_cfg.get("tf32_matmul", False))
        # rsl-rl prints the networks and observation sets it builds (some 30 lines): with --verbose only.
        with contextlib.nullcontext() if verbose else contextlib.redirect_stdout(io.StringIO()):
            super().__init__(env, train_cfg, log_dir=log_dir, device=device)
        if train_cfg.get("orthogonal_init"):
            orthogonal_init(self.alg.actor.mlp, output_gain=0.01)
            orthogonal_init(self.alg.critic.mlp, output_gain=1.0)
        self.logger = EpisodeLogger(
            log_dir=log_dir, cfg=self.cfg, env_cfg=self.env.cfg, num_envs=self.env.num_envs,
            is_distributed=self.is_distributed, gpu_world_size=self.gpu_world_size,
            gpu_global_rank=self.gpu_global_rank, device=self.device,
        )
        self.logger.verbose = verbose
        self.logger.on_iteration = self._after_iteration
        self.logger.extra_left_s = self._evaluations_left_s
        self.logger.before_stop = self._finish_videos
        self.commit = source_commit()  # the code this process trains with, recorded in its checkpoints

    def set_log_dir(self, log_dir: str | Path | None) -> None:
        """Where the logs and checkpoints go, set once every input is checked."""
        self.logger.log_dir = None if log_dir is None else str(log_dir)

    def _set_progress(self, done_iterations: int) -> None:
        """Action terms that follow training (a decaying guidance) learn where it is."""
        self.progress = done_iterations / max(1, self._run_end)
        self.guidance_state = self.env.task.set_training_progress(self.progress)

    def _evaluations_left_s(self, it: int) -> float:
        """The seconds of the evaluations still to run, the one after iteration ``it`` among them
        (its log line comes first): the ETA's share of them."""
        expected = getattr(self.evaluator, "expected_left_s", None)  # an evaluator of one's own may not say
        return expected(it) if expected is not None else 0.0

    def _after_iteration(self, it: int) -> None:
        self._set_progress(it + 1)
        if self.logger.writer is not None:
            for key, value in self.guidance_state.items():
                self.logger.writer.add_scalar(f"Train/{key}", value, it + 1)
        if self.evaluator is not None:
            if self.evaluator.due(it):
                # Every evaluation's weights get their checkpoint, before it: a kill during the
                # evaluation loses no training, and a result names the weights that earned it.
                self._save_checkpoint_once(it)
            self.evaluator(it, self)
        if self.videos is not None:
            self.videos(it, self)
        if self.stop is not None:
            signum = self.stop.agreed(self.is_distributed, self.device)
            if signum:
                raise _StopNow(signum)

    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False,
              budget_start: int | None = None) -> None:
        """``budget_start=0``: a run continued after a cut, evaluated at the points of the whole budget."""
        self._run_end = self.current_learning_iteration + num_learning_iterations
        self._set_progress(self.current_learning_iteration)
        if self.evaluator is not None:
            self.evaluator.plan(self.current_learning_iteration, num_learning_iterations, budget_start)
        try:
            self._learn_stopping(num_learning_iterations, init_at_random_ep_len)
        except BaseException:
            if self.videos is not None:  # the states of a film not rendered yet stay, for lap_warp.tools.render
                self.videos.finish(pending=False)
            raise

    def _finish_videos(self) -> None:
        """Wait for the films still rendering and hand the writer those it has not logged yet."""
        if self.videos is None:
            return
        self.videos.finish()
        if isinstance(self.logger.writer, LogWriter):  # after the last iteration's scalars (W&B's steps only rise)
            for video in self.videos.made():
                self.logger.writer.save_video(video, self.current_learning_iteration + 1)

    def _learn_stopping(self, num_learning_iterations: int, init_at_random_ep_len: bool) -> None:
        """rsl-rl's loop, ended by a stop signal (``_StopNow``) or Ctrl-C with what they save."""
        try:
            super().learn(num_learning_iterations, init_at_random_ep_len)
        except _StopNow as stop:
            it = self.current_learning_iteration
            if self.logger.writer is None:  # a rank that does not write
                raise Interrupted(f"stopped after iteration {it}; rank 0 saves the checkpoint", stop.signum) from None
            path = self._save_checkpoint_once(it)
            self.logger.writer.close()
            raise Interrupted(f"stopped after iteration {it}; checkpoint {path} "
                              f"(continue with --resume {os.path.dirname(path)})", stop.signum) from None
        except KeyboardInterrupt:
            if self.logger.writer is not None:
                self.logger.writer.close()
            saved = run_checkpoints(self.logger.log_dir) if self.logger.log_dir else []
            last = f"the newest checkpoint is {saved[-1]}" if saved else "no checkpoint was saved"
            raise Interrupted(f"stopped at once, the iteration unsaved; {last}", signal.SIGINT) from None

    def _save_checkpoint_once(self, it: int) -> str:
        """model_<it>.pt, written once per iteration (on the rank that logs): an evaluation's, a stop's."""
        path = os.path.join(self.logger.log_dir, f"model_{it}.pt")
        if self.logger.writer is not None and self._saved_at != it:
            self.save(path)
            self._saved_at = it
        return path

    def save(self, path: str, infos: dict | None = None) -> None:
        state = self.alg.save()
        state["iter"] = self.current_learning_iteration
        state["train_time_s"] = self.train_time_s()
        state["commits"] = self.commits()
        state["infos"] = (infos or {}) | {"task": self.task_name}
        curricula = self._curricula()
        if curricula is not None:
            state["curriculum"] = curricula.state_dict()  # a resumed run goes on from the curricula's state
        atomic_torch_save(state, path)
        self.logger.save_model(path, self.current_learning_iteration)

    def load_checkpoint(self, path: Path, policy_only: bool = False) -> int:
        """Load weights, optimiser and iteration; returns the next iteration. ``policy_only``: the
        actor alone, for a runner that only acts (play, the viewers): the critic's inputs may differ
        there (privileged terms of events left out) without changing the policy's."""
        state = read_checkpoint(path, self.device)
        check_checkpoint_task(path, self.task_name, state)
        try:
            self.alg.load(state, {"actor": True} if policy_only else None, True)
        except RuntimeError as e:
            raise LapWarpError(f"checkpoint {path} does not fit this task's networks: {_first_mismatch(e)}") from None
        # rsl-rl stores the iteration it saved at; training resumes after it.
        self.current_learning_iteration = int(state["iter"]) + 1
        self.train_time_before_s = float(state.get("train_time_s", 0.0))  # 0 for checkpoints that lack it
        self.commits_before = tuple(state.get("commits", ("unknown",)))
        curricula = self._curricula()
        if curricula is not None:
            self.curricula_afresh = curricula.load_state_dict(state.get("curriculum") or {})
        return self.current_learning_iteration

    def _curricula(self):
        """The training task's curriculum manager, or None (an environment without a task)."""
        return getattr(getattr(self.env, "task", None), "curriculum", None)

    def commits(self) -> list[str]:
        """The code versions that trained this run, in order ('unknown' for a piece whose checkpoint lacks it)."""
        return list(dict.fromkeys([*self.commits_before, self.commit]))

    def train_time_s(self) -> float:
        """Training time of the whole run so far, the pieces before a resume included."""
        return self.train_time_before_s + float(self.logger.tot_time)


def orthogonal_init(mlp: torch.nn.Module, output_gain: float) -> None:
    """stable-baselines3's initialisation of a policy's network, in place: orthogonal weights of
    gain sqrt 2 in the hidden layers and ``output_gain`` in the last, zero biases."""
    linears = [m for m in mlp.modules() if isinstance(m, torch.nn.Linear)]
    for i, layer in enumerate(linears):
        torch.nn.init.orthogonal_(layer.weight, gain=output_gain if i == len(linears) - 1 else 2 ** 0.5)
        torch.nn.init.zeros_(layer.bias)


class _StopNow(Exception):
    """Raised after an iteration's log, when a stop was asked for, to leave rsl-rl's loop."""

    def __init__(self, signum: int):
        self.signum = signum


def read_checkpoint(path: Path, device="cpu") -> dict:
    try:
        state = torch.load(path, weights_only=False, map_location=device)
    except Exception as e:  # a truncated or foreign file
        raise LapWarpError(f"cannot read checkpoint {path}: {e}") from None
    if not isinstance(state, dict) or "iter" not in state:
        raise LapWarpError(f"cannot read checkpoint {path}: not an rsl-rl checkpoint")
    return state


def check_checkpoint_task(path: Path, task_name: str, state: dict | None = None) -> None:
    """Refuse a checkpoint trained on another task (``infos["task"]``), read before any set-up."""
    state = read_checkpoint(path) if state is None else state
    saved_task = (state.get("infos") or {}).get("task")
    if saved_task and task_name and saved_task != task_name:
        raise LapWarpError(f"checkpoint {path} is from task '{saved_task}', not '{task_name}'")


def checkpoint_iteration(path: Path) -> int:
    return int(path.stem.split("_")[-1])


def run_checkpoints(run_dir: Path) -> list[Path]:
    """A run folder's checkpoints (model_<iteration>.pt), oldest first."""
    return sorted(Path(run_dir).glob("model_*.pt"), key=checkpoint_iteration)


def latest_checkpoint(run_dir: Path) -> Path:
    ckpts = run_checkpoints(run_dir)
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


# What shapes the networks and their checkpoint (the critic's inputs, the std's parameter).
NETWORK_FIELDS = ("hidden_dims", "activation", "obs_normalization", "privileged_critic", "log_std")


def saved_run_config(checkpoint: Path) -> dict:
    """The run's saved config (config.yaml beside the checkpoint) as a dict; empty where there is none."""
    saved = checkpoint.parent / "config.yaml"
    return (yaml.safe_load(saved.read_text()) or {}) if saved.is_file() else {}


def apply_run_networks(cfg, checkpoint: Path, overrides: list[str]) -> None:
    """Network sizes from the run's saved config (config.yaml beside the
    checkpoint), so a run trained with other sizes loads; --set wins."""
    runner = saved_run_config(checkpoint).get("runner") or {}
    for name in NETWORK_FIELDS:
        if name in runner and not any(s.startswith(f"runner.{name}=") for s in overrides):
            value = runner[name]
            setattr(cfg.runner, name, tuple(value) if isinstance(value, list) else value)


def load_runner(task_class, cfg, device: str, checkpoint: Path, task_name: str):
    """The task and a runner holding the checkpoint's policy, as train.py builds them, to act."""
    task = task_class(cfg, device)
    return task, policy_runner(task, cfg, device, checkpoint, task_name)


def policy_runner(task, cfg, device: str, checkpoint: Path, task_name: str) -> Runner:
    """A runner on ``task``'s worlds holding the checkpoint's policy (and curricula), to act."""
    env = RslRlVecEnv(task, to_dict(cfg))
    runner = Runner(env, runner_dict(cfg.runner), log_dir=None, device=device)
    runner.task_name = task_name
    runner.load_checkpoint(checkpoint, policy_only=True)
    return runner


# Written into a run folder when its training ends as asked (not when it is stopped or fails).
FINISHED_MARK = "finished.json"


def mark_finished(run_dir: Path, checkpoint: Path) -> None:
    write_json(Path(run_dir) / FINISHED_MARK, {"checkpoint": Path(checkpoint).name})


def find_checkpoint(spec: str, log_root: Path, task_name: str, finished_only: bool = False, notify=print) -> Path:
    """A checkpoint from a file, a run folder, or ``latest``: the newest checkpoint
    of the task's newest run, or with ``finished_only`` of its newest run that
    finished (``FINISHED_MARK``; the newest run at all where none did). ``latest``
    says in one line (``notify``) which run it took."""
    if spec == "latest":
        task_dir = log_root / task_name
        runs = sorted((d for d in task_dir.glob("*") if d.is_dir() and any(d.glob("model_*.pt"))),
                      key=lambda d: d.stat().st_mtime)
        if not runs:
            raise LapWarpError(f"no runs with checkpoints under {task_dir}")
        finished = sorted((d for d in runs if (d / FINISHED_MARK).is_file()),
                          key=lambda d: (d / FINISHED_MARK).stat().st_mtime)
        if finished_only and finished:
            run = finished[-1]
            newer = runs[runs.index(run) + 1:]
            why = f"the newest finished run; {len(newer)} newer unfinished run(s) passed over" if newer else \
                "the newest run, finished"
        elif finished_only:
            run, why = runs[-1], f"no run of {task_name} finished: the newest, stopped or still running"
        else:
            run = runs[-1]
            why = "the newest run" + (", finished" if run in finished else ", unfinished")
        checkpoint = latest_checkpoint(run)
        notify(f"[lap-warp] {spec}: {checkpoint} ({why})")
        return checkpoint
    path = Path(spec)
    if path.is_dir():
        return latest_checkpoint(path)
    if path.is_file():
        return path
    raise LapWarpError(f"checkpoint not found: {spec} (give a file, a run folder, or 'latest')")


def _first_mismatch(error: RuntimeError) -> str:
    """torch's load_state_dict error (a header, then a line per tensor) as one line: the first tensor's."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    details = lines[1:] or lines
    more = f" (and {len(details) - 1} more)" if len(details) > 1 else ""
    return details[0].rstrip(".") + more
