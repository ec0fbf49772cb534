"""The argument parsing and error handling that every front end shares.

It imports neither torch nor the simulation, so a front end that parses its
arguments before its heavy imports answers ``--help`` and a malformed
argument at once.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from typing import Callable

from lap_warp.errors import Interrupted, LapWarpError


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
    parser.add_argument("--no_randomization", action="store_true",
                        help="leave out the event terms that randomise the worlds (friction, mass, motor strength, "
                             "latency, pushes, ...), keeping those that start or place them; observation noise stays")


def run_main(main: Callable[[], None]) -> None:
    """Run a front end: a user error is one line on stderr and exit code 2; a
    run stopped by a signal says what it saved and exits with 128 + the signal;
    a reader that closes the output early (``--list | head``) ends it quietly."""
    try:
        main()
    except LapWarpError as e:
        # One line whatever a message quotes (a library's error may span several).
        print("error: " + "; ".join(line.strip() for line in str(e).splitlines() if line.strip()), file=sys.stderr)
        raise SystemExit(2) from None
    except Interrupted as e:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # what was to be saved is: another Ctrl-C changes nothing
        print(f"[lap-warp] {e}", file=sys.stderr)
        raise SystemExit(e.exit_code) from None
    except KeyboardInterrupt:  # Ctrl-C outside a training loop: nothing to save
        print("[lap-warp] interrupted", file=sys.stderr)
        raise SystemExit(128 + signal.SIGINT) from None
    except BrokenPipeError:
        # Point stdout at /dev/null so that the interpreter's final flush cannot fail again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        raise SystemExit(128 + signal.SIGPIPE) from None


def check_at_least(**flags: tuple) -> None:
    """Each ``flag=(value, least)`` given on the command line is at least ``least``
    (a list of values, each of them); the first that is not is one error line."""
    for flag, (value, least) in flags.items():
        for v in value if isinstance(value, (list, tuple)) else [value]:
            if v is not None and not v >= least:  # "not >=" refuses a NaN as well
                raise LapWarpError(f"--{flag} must be >= {least}, got {v}")
