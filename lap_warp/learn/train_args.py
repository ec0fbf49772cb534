"""train.py's arguments, parsed without importing torch or the simulation."""

from __future__ import annotations

import argparse
import importlib.util
import os

from lap_warp.cli_args import add_task_args, check_at_least
from lap_warp.errors import LapWarpError

LOGGERS = ("tensorboard", "wandb")


def parse_args(argv=None, description: str = __doc__):
    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_task_args(parser)
    budget = parser.add_mutually_exclusive_group()
    budget.add_argument("--max_iterations", type=int, help="PPO iterations to run (default: runner.max_iterations)")
    budget.add_argument("--until", type=int, metavar="N",
                        help="with --resume: train until the run has N iterations in all, evaluated at the "
                             "points of those N (a run cut short, finished as if it never was)")
    parser.add_argument("--preset", metavar="NAME",
                        help="learner preset, runner.preset: 'paper' (stable-baselines3's PPO as the paper ran it, "
                             "docs/training.md); --config and --set still win")
    parser.add_argument("--resume", metavar="CKPT", help="checkpoint file, run folder, or 'latest' of this task")
    parser.add_argument("--run_name", default="", help="suffix of the run folder name")
    parser.add_argument("--log_root", default="logs", help="folder holding logs/<task>/<run>")
    parser.add_argument("--distributed", action="store_true",
                        help="one rank per GPU under torchrun; --num_envs is per GPU, rank 0 logs and saves")
    parser.add_argument("--verbose", action="store_true", help="rsl-rl's full block per iteration, not one line")
    parser.add_argument("--eval_every", type=int, metavar="K",
                        help="also evaluate whole episodes after every K-th iteration (eval.every); "
                             "they run at 10, 25, 50 and 100 %% of the iterations anyway (eval.at)")
    media = parser.add_argument_group("videos and loggers")
    media.add_argument("--logger", choices=LOGGERS, default="tensorboard",
                       help="where the metrics, the resolved config and the videos go: TensorBoard events in the "
                            "run folder, or also Weights & Biases (the extra 'wandb'; WANDB_MODE=offline works "
                            "without an account, WANDB_PROJECT names the project, default lap-warp)")
    media.add_argument("--video_every", type=int, metavar="K",
                       help="film evaluation worlds after every K-th iteration into <run>/videos/iter_<it>.mp4 "
                            "and the logger, rendered in the background")
    media.add_argument("--video_seconds", type=float, default=4.0, help="length of each film (default 4 s)")
    media.add_argument("--video_worlds", type=int, default=2, help="worlds filmed side by side (default 2)")
    media.add_argument("--video_later", action="store_true",
                       help="with --video_every: record the states only (videos/iter_<it>.npz), for a machine "
                            "without OpenGL; python -m lap_warp.tools.render RUN films them where one exists")
    return parser.parse_args(argv)


def check_counts(args) -> None:
    """The iteration counts given on the command line are whole and positive, and
    the run name names a folder inside the log root."""
    check_at_least(max_iterations=(args.max_iterations, 1), eval_every=(args.eval_every, 1),
                   video_every=(args.video_every, 1), video_worlds=(args.video_worlds, 1))
    if not 0 < args.video_seconds <= 600:  # "not 0 <" refuses a NaN as well
        raise LapWarpError(f"--video_seconds must be in (0, 600], got {args.video_seconds}")
    if args.video_later and not args.video_every:
        raise LapWarpError("--video_later needs --video_every K")
    if args.logger == "wandb" and importlib.util.find_spec("wandb") is None:
        raise LapWarpError("--logger wandb: the wandb package is not installed; pip install -e '.[wandb]' "
                           "(the optional extra 'wandb')")
    if args.until is not None and (args.until < 1 or not args.resume):
        raise LapWarpError("--until N needs --resume and N >= 1 (without a checkpoint, use --max_iterations)")
    # The run folder is <log_root>/<task>/<date>_<run_name>: a separator would put it elsewhere.
    if any(sep and sep in args.run_name for sep in ("/", "\\", os.sep, os.altsep, "\0")):
        raise LapWarpError(f"--run_name must be a plain name, without '/': got {args.run_name!r} "
                           "(runs go into --log_root/<task>/<date>_<run_name>)")
