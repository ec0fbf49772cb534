"""Fill Warp's kernel cache for tasks, without training: for container images
and caches shared by a cluster's jobs.

    python -m lap_warp.tools.warm --task a1_flat_latent h1_walk_latent
    WARP_CACHE_PATH=/shared/warp-cache python -m lap_warp.tools.warm --task a1_flat_latent --device cuda:0

For each task, on the given device, it builds the task and the worlds of its
evaluations on a few worlds, steps them (MuJoCo Warp's kernels are compiled
and the physics graph captured), and runs two PPO iterations of tiny
rollouts, so that every Warp module a training run of the task launches is
in the cache. Nothing else is written: no run folder, no checkpoint. Warp
keys its cache by device architecture and its own version, so warm on the
kind of machine that will train.
"""

from __future__ import annotations

import argparse
import copy
import time

from lap_warp.cli_args import check_at_least, run_main

WARM_ENVS = 4  # few worlds: Warp's kernels do not depend on their number
WARM_STEPS_PER_ENV = 2


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m lap_warp.tools.warm", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", nargs="+", required=True, help="registered task names (see train.py --list)")
    p.add_argument("--device", help="'cpu' or 'cuda:K' (default: the GPU if present, else the CPU)")
    p.add_argument("--num_envs", type=int, default=WARM_ENVS, help=f"worlds per task (default {WARM_ENVS})")
    p.add_argument("--config", action="append", default=[], help="YAML file of config overrides (repeatable)")
    p.add_argument("--set", nargs="+", action="extend", default=[], metavar="KEY=VALUE",
                   help="config overrides of every task, as a training run will have them (the physics ones matter)")
    p.add_argument("--import", dest="imports", action="append", default=[], metavar="MODULE",
                   help="module or .py file that registers extra tasks (repeatable)")
    p.add_argument("--load_workers", type=int, default=0,
                   help="first load every imported Warp module on this many threads (Warp's force_load)")
    return p


def task_args(args, name: str) -> argparse.Namespace:
    """The arguments of ``lap_warp.cli.resolve_task_cfg`` for one of the tasks."""
    # Tiny rollouts in one minibatch (any count divides them); the user's overrides after, so that they stand.
    tiny = [f"runner.num_steps_per_env={WARM_STEPS_PER_ENV}", "runner.num_mini_batches=1"]
    return argparse.Namespace(task=name, list=False, num_envs=args.num_envs, seed=None, device=args.device,
                              config=args.config, set=tiny + args.set, imports=[])


def warm(task_class, cfg, device: str, log) -> None:
    """Everything a training run of ``cfg`` launches on Warp, on tiny sizes."""
    from lap_warp.learn.evaluation import Evaluator
    from lap_warp.tools.startup import first_iterations, random_actions

    with log.phase("task and its first steps"):
        task = task_class(cfg, device)
        for _ in range(2):
            task.step(random_actions(task))
    if Evaluator.wanted(cfg):
        with log.phase("evaluation worlds and their first steps"):
            eval_cfg = copy.deepcopy(cfg)
            eval_cfg.eval.num_envs = cfg.env.num_envs
            evaluator = Evaluator(task_class, eval_cfg, device)
            evaluator.task.reset_all(keep_place=False)
            for _ in range(2):
                evaluator.task.step(random_actions(evaluator.task))
    first_iterations(task, cfg, device, log, iterations=2)


def main(argv=None) -> None:
    args = parser().parse_args(argv)
    check_at_least(num_envs=(args.num_envs, 1), load_workers=(args.load_workers, 0))
    for spec in args.imports:
        from lap_warp.registry import import_user_module

        import_user_module(spec)
    from lap_warp.registry import get_task

    for name in args.task:  # every name before the first slow build
        get_task(name)
    from lap_warp.cli import resolve_task_cfg
    from lap_warp.tools.startup import StartupLog, preload_modules

    resolved = [resolve_task_cfg(task_args(args, name), notify=lambda _: None) for name in args.task]
    import torch
    import warp as wp

    log = StartupLog(sync=torch.cuda.synchronize if resolved[0][3].startswith("cuda") else None)
    print(f"[lap-warp] Warp kernel cache: {wp.config.kernel_cache_dir}")
    with log.recording():
        if args.load_workers:
            with log.phase("preload"):
                preload_modules(resolved[0][3], args.load_workers)
        for name, task_class, cfg, device in resolved:
            started, before = time.perf_counter(), len(log.modules)
            warm(task_class, cfg, device, log)
            mine = log.modules[before:]
            compiled = sum(m["compiled"] for m in mine)
            print(f"[lap-warp] {name} on {device}: {compiled} Warp modules compiled, {len(mine) - compiled} "
                  f"read from the cache, in {time.perf_counter() - started:.1f} s", flush=True)


if __name__ == "__main__":
    run_main(main)
