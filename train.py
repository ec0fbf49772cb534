"""Train a registered task with rsl-rl PPO.

    python train.py --task a1_flat_latent                 # GPU if present
    python train.py --task a1_flat --device cpu --max_iterations 2
    python train.py --task a1_flat --resume latest        # continue the newest run
    python train.py --list

Runs are written to logs/<task>/<run>/: checkpoints model_<it>.pt (atomic),
the resolved config (config.yaml) and TensorBoard events.
"""

from __future__ import annotations

import argparse
import time
from datetime import datetime
from pathlib import Path

import yaml

from lap_warp.cli import add_task_args, resolve_task_cfg, run_main
from lap_warp.config import to_dict
from lap_warp.errors import LapWarpError
from lap_warp.rl import Runner, RslRlVecEnv, find_checkpoint, runner_dict


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_task_args(parser)
    parser.add_argument("--max_iterations", type=int, help="PPO iterations to run (default: runner.max_iterations)")
    parser.add_argument("--resume", metavar="CKPT", help="checkpoint file, run folder, or 'latest' of this task")
    parser.add_argument("--run_name", default="", help="suffix of the run folder name")
    parser.add_argument("--log_root", default="logs", help="folder holding logs/<task>/<run>")
    return parser.parse_args(argv)


def main(argv=None) -> Path:
    args = parse_args(argv)
    task_name, task_class, cfg, device = resolve_task_cfg(args)
    if args.max_iterations is not None:
        if args.max_iterations < 1:
            raise LapWarpError(f"--max_iterations must be >= 1, got {args.max_iterations}")
        cfg.runner.max_iterations = args.max_iterations
    log_root = Path(args.log_root)
    checkpoint = find_checkpoint(args.resume, log_root, task_name) if args.resume else None
    if checkpoint is not None:
        log_dir = checkpoint.parent  # a resumed run goes on writing in its own folder
    else:
        stamp = datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
        log_dir = log_root / task_name / (f"{stamp}_{args.run_name}" if args.run_name else stamp)
    log_dir.mkdir(parents=True, exist_ok=True)

    print(f"[lap-warp] task {task_name}: {cfg.env.num_envs} envs on {device}; run folder {log_dir}")
    started = time.time()
    task = task_class(cfg, device)
    print(f"[lap-warp] simulation ready in {time.time() - started:.1f} s "
          f"(nconmax {task.sim.nconmax}, njmax {task.sim.njmax} per world)")
    print(task.rewards.table())
    (log_dir / "config.yaml").write_text(yaml.safe_dump({"task": task_name, "device": device} | to_dict(cfg), sort_keys=False))

    train_cfg = runner_dict(cfg.runner, args.run_name)
    env = RslRlVecEnv(task, to_dict(cfg))
    runner = Runner(env, train_cfg, log_dir=str(log_dir), device=device)
    runner.task_name = task_name
    if checkpoint is not None:
        start = runner.load_checkpoint(checkpoint)
        print(f"[lap-warp] resumed from {checkpoint} at iteration {start}")
    runner.learn(cfg.runner.max_iterations, init_at_random_ep_len=cfg.runner.init_at_random_ep_len and checkpoint is None)
    task.sim.check_capacity()
    writer = getattr(runner.logger, "writer", None)
    if writer is not None:
        writer.close()  # flush the TensorBoard events now, not on interpreter exit
    print(f"[lap-warp] done: {log_dir}")
    return log_dir


if __name__ == "__main__":
    run_main(main)
