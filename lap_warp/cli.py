"""Shared pieces of the command-line front ends (train.py, play.py, bench)."""

from __future__ import annotations

import argparse
import sys
from typing import Callable

import torch
import warp as wp

from lap_warp.config import load_yaml, merge, parse_overrides
from lap_warp.errors import LapWarpError
from lap_warp.registry import get_task, import_user_module, task_names
from lap_warp.task_cfg import TaskCfg

CPU_DEFAULT_ENVS = 16  # a CPU run is a smoke run: few worlds


def default_device() -> str:
    """The first GPU that both torch and Warp can use, else the CPU."""
    if torch.cuda.is_available():
        try:
            if wp.get_cuda_device_count() > 0:
                return "cuda:0"
        except Exception:
            pass
    return "cpu"


def add_task_args(parser: argparse.ArgumentParser, several_sizes: bool = False) -> None:
    parser.add_argument("--task", help="registered task name (see --list)")
    parser.add_argument("--list", action="store_true", help="list the registered tasks and exit")
    if several_sizes:
        parser.add_argument("--num_envs", type=int, nargs="+", help="numbers of batched worlds to measure")
    else:
        parser.add_argument("--num_envs", type=int, help="number of batched worlds")
    parser.add_argument("--seed", type=int, help="random seed of the task and the learner")
    parser.add_argument("--device", help="'cpu' or 'cuda:K' (default: the GPU if present, else the CPU)")
    parser.add_argument("--config", action="append", default=[], help="YAML file of config overrides (repeatable)")
    parser.add_argument("--set", nargs="+", action="extend", default=[], metavar="KEY=VALUE",
                        help="config overrides, e.g. --set rewards.task=1.0 env.num_envs=4096")
    parser.add_argument("--import", dest="imports", action="append", default=[], metavar="MODULE",
                        help="module or .py file that registers extra tasks (repeatable)")


def resolve_task_cfg(args) -> tuple[str, type, TaskCfg, str]:
    """(task name, task class, config with every override applied, device)."""
    for spec in args.imports:
        import_user_module(spec)
    if args.list:
        for name in task_names():
            print(f"{name:<28} {get_task(name).description}")
        raise SystemExit(0)
    if not args.task:
        raise LapWarpError(f"--task is required; registered tasks: {', '.join(task_names())}")
    entry = get_task(args.task)
    cfg = entry.make_cfg()
    for path in args.config:
        cfg = merge(cfg, load_yaml(path))
    cfg = merge(cfg, parse_overrides(args.set))
    device = args.device or default_device()
    if device != "cpu" and not device.startswith("cuda"):
        raise LapWarpError(f"--device must be 'cpu' or 'cuda:K', got '{device}'")
    if args.num_envs is not None:
        cfg.env.num_envs = args.num_envs[0] if isinstance(args.num_envs, list) else args.num_envs
    elif device == "cpu" and not any(s.startswith("env.num_envs=") for s in args.set):
        cfg.env.num_envs = min(cfg.env.num_envs, CPU_DEFAULT_ENVS)
    if args.seed is not None:
        cfg.env.seed = args.seed
    if cfg.env.num_envs < 1:
        raise LapWarpError(f"env.num_envs must be >= 1, got {cfg.env.num_envs}")
    return args.task, entry.task_class, cfg, device


def run_main(main: Callable[[], None]) -> None:
    """Run a front end: a user error is one line on stderr and exit code 2."""
    try:
        main()
    except LapWarpError as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
