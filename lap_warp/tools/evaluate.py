"""Evaluate a trained policy without training: the evaluation a training run makes, on a checkpoint.

    python -m lap_warp.tools.evaluate --task a1_velocity --checkpoint logs/a1_velocity/<run>
    python -m lap_warp.tools.evaluate --task a1_velocity --checkpoint latest --out eval.json \\
        --set eval.num_envs=1024 eval.push_interval_s=3

Whole episodes of the policy's mean action on worlds of their own, in the paper's
metric (task return and fall share, each world one episode; ``eval.num_envs``
worlds, 256 by default, 32 on the CPU), and for a task with a velocity command
the velocity sets (the command grid's tracking with randomisation off, the
falls with it off and on, the push test; ``eval.velocity=off`` leaves them
out), and for a terrain task the terrain sets. The worlds take the
checkpoint's curricula (command ranges, terrain levels) and the run's seed,
and the policy acts as at the end of training: the same settings on the same
device give the figures of the training's own evaluation at that checkpoint. --checkpoint is a file, a run folder or 'latest'
(the newest finished run of the task under --log_root), as play.py's; the
task's config is its registered one with --config and --set applied, the
network sizes the run's. It prints the training's eval line; --out writes
the whole record as JSON (eval.jsonl's, with the per-command table).
Nothing is written before every input is checked.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from lap_warp.cli_args import run_main


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m lap_warp.tools.evaluate", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", required=True, help="registered task name (see train.py --list)")
    p.add_argument("--checkpoint", required=True, help="a checkpoint file, a run folder, or 'latest'")
    p.add_argument("--log_root", default="logs", help="where 'latest' looks (default: logs)")
    p.add_argument("--device", help="'cpu' or 'cuda:K' (default: the GPU if present, else the CPU)")
    p.add_argument("--seed", type=int, help="the evaluation worlds draw with this + eval.seed_offset (default: the "
                   "run's seed, as its training's evaluations drew)")
    p.add_argument("--config", action="append", default=[], help="YAML file of config overrides (repeatable)")
    p.add_argument("--set", nargs="+", action="extend", default=[], metavar="KEY=VALUE",
                   help="config overrides, e.g. eval.num_envs=1024 eval.velocity=off")
    p.add_argument("--import", dest="imports", action="append", default=[], metavar="MODULE",
                   help="module or .py file that registers extra tasks (repeatable)")
    p.add_argument("--out", help="JSON file of the whole evaluation record")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    return p


def main(argv=None) -> dict:
    args = parser().parse_args(argv)
    from lap_warp.cli import resolve_task_cfg
    from lap_warp.errors import LapWarpError
    from lap_warp.files import check_output_file, write_json
    from lap_warp.learn.evaluation import Evaluator
    from lap_warp.learn.rl import apply_run_networks, check_checkpoint_task, find_checkpoint, policy_runner
    from lap_warp.registry import import_user_module

    for spec in args.imports:
        import_user_module(spec)
    notices: list[str] = []
    task_args = argparse.Namespace(task=args.task, list=False, num_envs=1, seed=args.seed, device=args.device,
                                   config=args.config, set=args.set, imports=[])
    name, task_class, cfg, device = resolve_task_cfg(task_args, notify=notices.append, evaluates=True)
    Evaluator.wanted(cfg)  # a bad eval setting is one line here
    if cfg.eval.num_envs < 1:
        raise LapWarpError(f"eval.num_envs must be at least 1 to evaluate, got {cfg.eval.num_envs}")
    if args.out:
        check_output_file(args.out, "--out", overwrite=args.overwrite)
    checkpoint = find_checkpoint(args.checkpoint, Path(args.log_root), name, finished_only=True,
                                 notify=notices.append)
    check_checkpoint_task(checkpoint, name)
    apply_run_networks(cfg, checkpoint, args.set)
    if args.seed is None:  # the run's seed: its evaluation worlds are the training's own
        cfg.env.seed = run_seed(checkpoint, cfg.env.seed)
    for notice in notices:
        print(notice)

    print(f"[lap-warp] evaluate {name}: {cfg.eval.num_envs} worlds on {device}, {checkpoint}", flush=True)
    started = time.time()
    evaluator = Evaluator(task_class, cfg, device)
    runner = policy_runner(evaluator.task, cfg, device, checkpoint, name)
    iteration = runner.current_learning_iteration - 1
    # env_steps None: the training's count needs its world count, which the checkpoint does not hold.
    result = evaluator.run(runner.alg.get_policy(), iteration, None, runner.train_time_before_s, progress=1.0,
                           training_task=evaluator.task)
    result["checkpoint"] = str(checkpoint)
    if args.out:
        write_json(Path(args.out), result)
        print(f"[lap-warp] wrote {args.out}")
    print(f"[lap-warp] evaluated in {time.time() - started:.1f} s")
    return result


def run_seed(checkpoint: Path, default: int) -> int:
    """The seed in the run's saved config (config.yaml beside the checkpoint), else ``default``."""
    from lap_warp.learn.rl import saved_run_config

    seed = (saved_run_config(checkpoint).get("env") or {}).get("seed")
    return default if seed is None else int(seed)


if __name__ == "__main__":
    run_main(main)
