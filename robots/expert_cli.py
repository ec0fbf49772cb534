"""The command line that every expert's recorder shares.

``python -m robots.<name>.expert --out DEMO.npz [--overwrite] [its own flags]``:
``--out`` must name a .npz file and, without ``--overwrite``, one that does not
exist yet; both are checked before the expert runs, since the file is to hold
its result. The demo's metadata records the command in the form the docs give
it (``python -m <module> <arguments>``), whatever interpreter ran it.
An expert's ``main(argv=None)`` calls ``expert_main`` (the A1's directly, the
others through ``robots.open_loop`` or ``robots.policy_expert``) and, run as a
program, ``run_main(main)``: a bad input is one line on stderr.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from typing import Callable

from lap_warp.errors import LapWarpError
from lap_warp.files import check_output_file


def recorded_command(module: str, argv: list[str] | None) -> str:
    """``python -m <module> <argv>`` (the process's own arguments where ``argv`` is None)."""
    return shlex.join(["python", "-m", module, *(sys.argv[1:] if argv is None else argv)])


def expert_main(argv: list[str] | None, module: str, description: str,
                record: Callable[[argparse.Namespace, str], None],
                add_flags: Callable[[argparse.ArgumentParser], None] | None = None) -> None:
    """Parse an expert's command line (``--out``, ``--overwrite`` and the flags ``add_flags``
    adds), check ``--out``, and hand the arguments and the command line to ``record``, which
    checks its own flags, runs the expert and writes the demo."""
    parser = argparse.ArgumentParser(prog=f"python -m {module}", description=description,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, help="demonstration .npz to write")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    if add_flags is not None:
        add_flags(parser)
    args = parser.parse_args(argv)
    if not args.out.endswith(".npz"):
        raise LapWarpError(f"--out must be a .npz file, got {args.out}")
    check_output_file(args.out, "--out", args.overwrite)
    record(args, recorded_command(module, argv))
