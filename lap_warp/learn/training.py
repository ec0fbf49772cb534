"""Training a registered task with rsl-rl PPO: the loop behind train.py and
the sweeps (``lap_warp.tools.sweep``), with everything a run does around it.

Every input is checked before anything is written (task, overrides, device,
the checkpoint's task and network shapes, the log folder); the run folder
and its config.yaml are made only then. Ctrl-C or SIGTERM stops the run
after its iteration with a checkpoint; a new run that fails before its
first checkpoint removes its folder. The task and its config come resolved
from the command line (``lap_warp.cli.run_training``).
"""

from __future__ import annotations

import shutil
import time
from datetime import datetime
from pathlib import Path

import torch
import yaml

from lap_warp.config import to_dict
from lap_warp.errors import LapWarpError
from lap_warp.files import atomic_path, check_writable
from lap_warp.learn.distributed import rank_setup, single_process
from lap_warp.learn.evaluation import Evaluator
from lap_warp.learn.rl import (
    FINISHED_MARK,
    RslRlVecEnv,
    Runner,
    check_checkpoint_task,
    find_checkpoint,
    latest_checkpoint,
    mark_finished,
    new_run_dir,
    runner_dict,
)
from lap_warp.learn.stopping import GracefulStop


def write_config(path: Path, task_name: str, device: str, cfg) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(yaml.safe_dump({"task": task_name, "device": device} | to_dict(cfg), sort_keys=False))


def remove_run_dir(runner, log_dir: Path) -> None:
    if runner.logger.writer is not None:
        runner.logger.writer.close()
    shutil.rmtree(log_dir, ignore_errors=True)


def train(args, task_name: str, task_class: type, cfg, device: str, notices=(), make_videos=None) -> Path:
    """Train the resolved task as train.py's arguments ``args`` say (budget, resume,
    run name, log root, logger); ``notices`` are printed once every input has passed;
    ``make_videos(task_class, cfg, device)``, if given, makes the films of the run
    (``lap_warp.output.training_video.TrainingVideos``). Returns the run folder."""
    ranks = rank_setup(args.device) if args.distributed else single_process(device)  # without torchrun: fails here
    device, cfg.env.seed = ranks.device, ranks.seed(cfg.env.seed)
    if args.max_iterations is not None:
        cfg.runner.max_iterations = args.max_iterations
    if args.eval_every is not None:
        cfg.eval.every = args.eval_every
    log_root = Path(args.log_root)
    notices = list(notices)
    checkpoint = find_checkpoint(args.resume, log_root, task_name, notify=notices.append) if args.resume else None
    if checkpoint is not None:
        check_checkpoint_task(checkpoint, task_name)  # before the costly set-up
    if ranks.is_main:
        check_writable(checkpoint.parent if checkpoint else log_root / task_name, "--log_root")
    for notice in notices:
        print(notice)
    ranks_note = f" (rank {ranks.rank} of {ranks.world_size})" if ranks.world_size > 1 else ""
    print(f"[lap-warp] task {task_name}: {cfg.env.num_envs} envs on {device}{ranks_note}")
    started = time.time()
    task = task_class(cfg, device)
    print(f"[lap-warp] simulation ready in {time.time() - started:.1f} s "
          f"(nconmax {task.sim.nconmax}, njmax {task.sim.njmax} per world)")
    print(task.rewards.table())
    evaluator = None
    if ranks.is_main and Evaluator.wanted(cfg):  # its own worlds, so training's are never disturbed
        evaluator = Evaluator(task_class, cfg, device)
        print(f"[lap-warp] evaluation: {cfg.eval.num_envs} worlds x one {cfg.env.episode_length}-step episode "
              f"of the mean action, at {', '.join(f'{f:.0%}' for f in cfg.eval.at) or 'no fixed point'}"
              f"{f' and every {cfg.eval.every} iterations' if cfg.eval.every else ''}")

    videos = make_videos(task_class, cfg, device) if make_videos is not None and ranks.is_main else None
    if videos is not None:
        how = "rendered in the background" if videos.plan.render else "states only (--video_later)"
        print(f"[lap-warp] videos: {videos.plan.worlds} world(s) x {videos.plan.seconds:g} s after every "
              f"{videos.plan.every} iterations, {how}")

    torch.manual_seed(cfg.env.seed)  # the networks' initial weights and PPO's sampling
    env = RslRlVecEnv(task, to_dict(cfg))
    runner = Runner(env, runner_dict(cfg.runner, args.run_name, getattr(args, "logger", "tensorboard")),
                    device=device, verbose=args.verbose)
    runner.task_name = task_name
    runner.evaluator = evaluator
    runner.videos = videos
    if checkpoint is not None:
        start = runner.load_checkpoint(checkpoint)  # refuses networks of other shapes
        afresh = f" (its checkpoint has no state of the curricula {', '.join(runner.curricula_afresh)}: they start " \
                 f"afresh)" if runner.curricula_afresh else ""
        print(f"[lap-warp] resumed from {checkpoint} at iteration {start}{afresh}")
        if args.until is not None:
            if args.until <= start:
                raise LapWarpError(f"{checkpoint} is at iteration {start} already: nothing left until {args.until}")
            cfg.runner.max_iterations = args.until - start

    # Every input is valid: only now is the run folder made and written.
    with GracefulStop() as stop:
        runner.stop = stop
        if checkpoint is not None:
            log_dir = checkpoint.parent  # a resumed run goes on writing in its own folder
            if ranks.is_main:  # finished again only when this piece ends as asked
                (log_dir / FINISHED_MARK).unlink(missing_ok=True)
        else:
            stamp = datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
            name = f"{stamp}_{args.run_name}" if args.run_name else stamp
            # Only the main rank writes; the others never use their folder's name.
            log_dir = new_run_dir(log_root / task_name, name) if ranks.is_main else log_root / task_name / name
        if ranks.is_main:
            write_config(log_dir / "config.yaml", task_name, device, cfg)
            runner.set_log_dir(log_dir)
            if evaluator is not None:
                evaluator.log_dir = log_dir
            if videos is not None:
                videos.start(log_dir)
        print(f"[lap-warp] run folder {log_dir}", flush=True)
        try:
            runner.learn(cfg.runner.max_iterations,
                         init_at_random_ep_len=cfg.runner.init_at_random_ep_len and checkpoint is None,
                         budget_start=0 if args.until is not None else None)
        except BaseException:
            if ranks.is_main and checkpoint is None and not any(log_dir.glob("model_*.pt")):
                remove_run_dir(runner, log_dir)  # a run that failed before its first checkpoint leaves no folder
            raise
    task.sim.check_capacity()
    if ranks.is_main:
        mark_finished(log_dir, latest_checkpoint(log_dir))  # what play.py's --checkpoint latest takes
    writer = getattr(runner.logger, "writer", None)
    if writer is not None:
        writer.close()  # flush the TensorBoard events now, not on interpreter exit
    print(f"[lap-warp] done: {log_dir}")
    return log_dir
