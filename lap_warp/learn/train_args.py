"""train.py's arguments, parsed without importing torch or the simulation."""

from __future__ import annotations

import argparse
import os

from lap_warp.cli_args import add_task_args, check_at_least
from lap_warp.errors import LapWarpError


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
    return parser.parse_args(argv)


def check_counts(args) -> None:
    """The iteration counts given on the command line are whole and positive, and
    the run name names a folder inside the log root."""
    check_at_least(max_iterations=(args.max_iterations, 1), eval_every=(args.eval_every, 1))
    if args.until is not None and (args.until < 1 or not args.resume):
        raise LapWarpError("--until N needs --resume and N >= 1 (without a checkpoint, use --max_iterations)")
    # The run folder is <log_root>/<task>/<date>_<run_name>: a separator would put it elsewhere.
    if any(sep and sep in args.run_name for sep in ("/", "\\", os.sep, os.altsep, "\0")):
        raise LapWarpError(f"--run_name must be a plain name, without '/': got {args.run_name!r} "
                           "(runs go into --log_root/<task>/<date>_<run_name>)")
