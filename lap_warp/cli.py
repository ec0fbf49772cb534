"""What the command-line front ends (train.py, play.py, the tools) share once
their arguments are parsed: the task, its config with every override, the
device; and a training run from train.py's arguments.

Importing it loads neither torch nor Warp: the task's name is checked, and
``--list`` answered, before either is (``select_task``).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from lap_warp.config import (
    Rule,
    at_least,
    check_no_nan,
    check_values,
    each,
    load_yaml,
    one_of,
    parse_overrides,
    positive,
)
from lap_warp.errors import LapWarpError
from lap_warp.registry import get_task, import_user_module, task_names

if TYPE_CHECKING:
    from lap_warp.task_cfg import TaskCfg

CPU_DEFAULT_ENVS = 16  # a CPU run is a smoke run: few worlds
CPU_DEFAULT_EVAL_ENVS = 32  # and so are its evaluations


def default_device() -> str:
    """The first GPU that both torch and Warp can use, else the CPU."""
    import torch
    import warp as wp

    from lap_warp.sim import init_warp

    init_warp()

    if torch.cuda.is_available():
        try:
            if wp.get_cuda_device_count() > 0:
                return "cuda:0"
        except Exception:
            pass
    return "cpu"


def check_device(device: str) -> None:
    """A device both torch and Warp can use, or a one-line error that says why not."""
    from lap_warp.sim import init_warp

    init_warp()  # the first use of Warp (quietly): here, where each front end resolves its device
    if device == "cpu":
        return
    import torch
    import warp as wp

    if device != "cuda" and not (device.startswith("cuda:") and device[5:].isdigit()):
        raise LapWarpError(f"--device must be 'cpu' or 'cuda:K', got '{device}'")
    if not torch.cuda.is_available():
        build = f"CUDA {torch.version.cuda}" if torch.version.cuda else "a CPU-only build"
        raise LapWarpError(f"--device {device}: torch sees no CUDA GPU here (torch {torch.__version__}, {build}); "
                           "use --device cpu")
    index = int(device[5:]) if ":" in device else 0
    count = torch.cuda.device_count()
    if index >= count:
        raise LapWarpError(f"--device {device}: this machine has {count} CUDA GPU(s), cuda:0 to cuda:{count - 1}")
    try:
        warp_count = wp.get_cuda_device_count()
    except Exception as e:
        raise LapWarpError(f"--device {device}: Warp cannot use CUDA: {e}") from None
    if index >= warp_count:
        raise LapWarpError(f"--device {device}: Warp sees {warp_count} CUDA device(s) (driver or CUDA too old?)")


def select_task(args) -> str:
    """The task the arguments name, with the user's modules imported (``--import``);
    ``--list`` prints the registered tasks and exits. Nothing heavy is imported."""
    for spec in args.imports:
        import_user_module(spec)
    if args.list:
        for name in task_names():
            print(f"{name:<28} {get_task(name).description}")
        raise SystemExit(0)
    if not args.task:
        raise LapWarpError(f"--task is required; --list shows the {len(task_names())} registered tasks")
    get_task(args.task)  # an unknown name is refused here
    return args.task


def resolve_task_cfg(args, notify=print, evaluates: bool = False) -> tuple[str, type, TaskCfg, str]:
    """(task name, task class, config with every override applied, device).

    ``notify`` takes the notices (such as the CPU's smaller world count), so that a
    caller with more inputs to check can hold them back until those pass. ``evaluates``: the
    caller evaluates the policy, and the CPU caps the evaluation worlds as it caps the training's."""
    from lap_warp.task_cfg import configured

    entry = get_task(select_task(args))
    cfg = entry.make_cfg()
    preset = getattr(args, "preset", None)  # train.py's --preset: runner.preset, under --config and --set
    updates = ([{"runner": {"preset": preset}}] if preset is not None else []) \
        + [load_yaml(path) for path in args.config] + [parse_overrides(args.set)]
    cfg = configured(cfg, updates)
    if getattr(args, "no_randomization", False):
        from lap_warp.mdp.events import nominal_events

        cfg.events = nominal_events(cfg.events)
    device = args.device or default_device()
    check_device(device)

    def capped(section) -> bool:  # only the task's built-in default is capped; a number the user gave stands
        return device == "cpu" and not any("num_envs" in (update.get(section) or {}) for update in updates)

    if args.num_envs is not None:
        cfg.env.num_envs = args.num_envs[0] if isinstance(args.num_envs, list) else args.num_envs
    elif cfg.env.num_envs > CPU_DEFAULT_ENVS and capped("env"):
        notify(f"[lap-warp] on the CPU: {CPU_DEFAULT_ENVS} worlds, not the task's default {cfg.env.num_envs} "
               "(--num_envs or env.num_envs sets them)")
        cfg.env.num_envs = CPU_DEFAULT_ENVS
    if evaluates and cfg.eval.num_envs > CPU_DEFAULT_EVAL_ENVS and capped("eval"):
        notify(f"[lap-warp] on the CPU: evaluations on {CPU_DEFAULT_EVAL_ENVS} worlds, not the task's default "
               f"{cfg.eval.num_envs} (eval.num_envs sets them)")
        cfg.eval.num_envs = CPU_DEFAULT_EVAL_ENVS
    if args.seed is not None:
        cfg.env.seed = args.seed
    check_task_values(cfg)
    return args.task, entry.task_class, cfg, device


# What the task-level values may be, by path in TaskCfg (the simulation's and the runner's
# rules live with them: lap_warp.sim.core.SIM_RULES, lap_warp.learn.rl.RUNNER_RULES).
TASK_RULES = {
    "env.num_envs": at_least(1),
    "env.episode_length": at_least(1),
    "env.capacity_check_interval": at_least(1),
    "observations.clip": positive(),
    "eval.num_envs": at_least(0),
    "eval.at": each(Rule(lambda v: 0 < v <= 1, "in (0, 1]")),
    "eval.every": at_least(0),
    "eval.velocity": one_of("final", "all", "off"),
    "eval.velocity_skip_s": at_least(0.0),
    "eval.push_velocity": at_least(0.0),
    "eval.push_interval_s": positive(),
    "eval.terrain": one_of("final", "all", "off"),
    "eval.terrain_speed": positive(),
}


def check_task_values(cfg: TaskCfg) -> None:
    """Every value of the resolved config means something, not only has its type:
    ranges, choices, non-empty lists, no NaN; one line for the first that does not."""
    from lap_warp.learn.rl import check_runner_cfg
    from lap_warp.mdp.start_state import check_params as check_start_state
    from lap_warp.sim.core import check_sim_cfg
    from lap_warp.sim.terrain import check_terrain_cfg

    check_no_nan(cfg)
    check_values(cfg, TASK_RULES)
    for name, event in cfg.events.items():  # the start state's parameters (lap_warp.mdp.start_state.PARAM_RULES)
        if event.func == "start_state":
            check_start_state(event.params, f"events.{name}.params.")
    check_sim_cfg(cfg.sim)
    if cfg.terrain is not None:
        check_terrain_cfg(cfg.terrain)
    check_runner_cfg(cfg.runner, cfg.env.num_envs)


def run_training(argv=None, args=None) -> Path:
    """Train as ``train.py argv`` does (or with its arguments ``args`` parsed already);
    returns the run folder."""
    from lap_warp.learn.train_args import check_counts, parse_args

    args = args if args is not None else parse_args(argv)
    check_counts(args)  # before the task's set-up prints anything
    select_task(args)  # before the slow imports
    make_videos = None
    if getattr(args, "video_every", None):
        from lap_warp.output.training_video import TrainingVideos, video_plan

        plan = video_plan(args)  # before anything imports mujoco: it chooses MUJOCO_GL

        def make_videos(task_class, cfg, device):
            return TrainingVideos(plan, task_class, cfg, device)
    from lap_warp.learn.training import train

    notices = []  # printed once the checkpoint and the log folder pass too
    task_name, task_class, cfg, device = resolve_task_cfg(args, notify=notices.append, evaluates=True)
    return train(args, task_name, task_class, cfg, device, notices, make_videos)
