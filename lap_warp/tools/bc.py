"""Behavioural cloning of a task's demonstration (``lap_warp.learn.bc``).

    python -m lap_warp.tools.bc --task a1_flat_style --epochs 2000
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lap_warp.cli_args import add_task_args, check_at_least, run_main


def main(argv=None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_task_args(parser)
    parser.add_argument("--epochs", type=int, default=2000, help="full-batch Adam steps")
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--log_root", default="logs")
    parser.add_argument("--run_name", default="bc")
    args = parser.parse_args(argv)
    check_at_least(epochs=(args.epochs, 1))
    from lap_warp.cli import resolve_task_cfg, select_task

    select_task(args)  # before the slow imports
    from lap_warp.learn.bc import clone

    task_name, task_class, cfg, device = resolve_task_cfg(args, evaluates=True)
    return clone(task_name, task_class, cfg, device, args.epochs, args.lr, Path(args.log_root), args.run_name)


if __name__ == "__main__":
    run_main(main)
