"""One benchmark row per robot and action kind, resumable across calls.

    python -m lap_warp.tools.bench_all --num_envs 4096 --json all.json --resume
    python -m lap_warp.tools.bench --all --num_envs 4096 --json all.json --resume     (the same)

Each task runs ``python -m lap_warp.tools.bench`` in a process of its own
(a fresh start, as the benchmarks page's rows are measured), and its row
(env steps/s, physics share, training steps/s and their ratio) is added to
--json as soon as it is done. With --resume, a task already in --json is not
run again, so a list longer than one call's time limit finishes over several
calls with the same arguments; a task that failed is tried again.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from lap_warp.cli_args import check_at_least, run_main
from lap_warp.errors import LapWarpError
from lap_warp.files import check_output_file, write_json

# A1 torque and latent, A1 joint targets, H1, the rod, half-cheetah, ant, humanoid.
ALL_TASKS = ("a1_flat", "a1_flat_latent", "a1_flat_position", "h1_walk_latent", "a1x2_rod_latent_style",
             "halfcheetah_latent", "ant_latent", "humanoid_latent")
# What a row was measured with: a resumed --json must have been written with the same.
SETTINGS = ("num_envs", "steps", "train_iterations", "warmup_steps", "device", "config", "set")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m lap_warp.tools.bench_all", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", nargs="+", default=list(ALL_TASKS), help=f"tasks (default: {' '.join(ALL_TASKS)})")
    p.add_argument("--num_envs", type=int, help="worlds of every task (default: each task's own)")
    p.add_argument("--steps", type=int, default=500, help="env steps timed per task")
    p.add_argument("--train_iterations", type=int, default=5, help="PPO iterations timed per task")
    p.add_argument("--warmup_steps", type=int, default=50, help="untimed env steps after start-up")
    p.add_argument("--device", help="'cpu' or 'cuda:K' (default: the GPU if present, else the CPU)")
    p.add_argument("--config", action="append", default=[], help="YAML file of config overrides (repeatable)")
    p.add_argument("--set", nargs="+", action="extend", default=[], metavar="KEY=VALUE",
                   help="config overrides of every task")
    p.add_argument("--json", required=True, help="the results, written after every task")
    p.add_argument("--resume", action="store_true", help="go on with an existing --json: skip the tasks it holds")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --json")
    return p


def settings_of(args) -> dict:
    return {key: getattr(args, key) for key in SETTINGS}


def load_previous(args) -> list[dict]:
    """The rows of an existing --json to go on with (--resume), or none; refuses
    a file written with other settings, or one that is not this tool's."""
    path = Path(args.json)
    if args.resume and path.is_file():
        try:
            data = json.loads(path.read_text())
            settings, rows = data["settings"], data["rows"]
        except (ValueError, KeyError, TypeError):
            raise LapWarpError(f"--json {path} is not a bench --all result; choose another --json") from None
        if settings != settings_of(args):
            differ = ", ".join(f"{k} {settings.get(k)!r} there, {v!r} now" for k, v in settings_of(args).items()
                               if settings.get(k) != v)
            raise LapWarpError(f"--json {path} was measured with other settings ({differ}): repeat them, "
                               "or choose another --json")
        return rows
    if path.is_file() and not args.overwrite:
        raise LapWarpError(f"--json {path} exists; pass --resume to go on with it, --overwrite to replace it, "
                           "or choose another --json")
    check_output_file(path, "--json")
    return []


def bench_command(args, task: str, result: Path) -> list[str]:
    command = [sys.executable, "-m", "lap_warp.tools.bench", "--task", task, "--steps", str(args.steps),
               "--train_iterations", str(args.train_iterations), "--warmup_steps", str(args.warmup_steps),
               "--json", str(result)]
    if args.num_envs is not None:
        command += ["--num_envs", str(args.num_envs)]
    if args.device:
        command += ["--device", args.device]
    for path in args.config:
        command += ["--config", path]
    if args.set:
        command += ["--set", *args.set]
    return command


ROW_KEYS = ("num_envs", "env_steps_per_s", "physics_share", "train_steps_per_s", "train_over_env",
            "train_learn_share", "startup_s", "ms_per_step", "update", "device_memory_used_gib")


def run_task(args, task: str, scratch: Path) -> dict:
    result = scratch / f"{task}.json"
    started = time.time()
    done = subprocess.run(bench_command(args, task, result))
    if done.returncode != 0:
        return {"task": task, "error": f"bench exited with code {done.returncode}", "date": time.strftime("%Y-%m-%d %H:%M")}
    data = json.loads(result.read_text())
    row = data["results"][0]
    return {"task": task} | {k: row.get(k) for k in ROW_KEYS} | {
        "gpu": data["meta"]["gpu"], "commit": data["meta"]["commit"], "date": data["meta"]["date"],
        "wall_s": time.time() - started}


def fmt(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def print_rows(rows: list[dict]) -> None:
    print("\nlap-warp benchmark, one task per robot and action kind")
    header = f"{'task':<24} {'envs':>6} {'env steps/s':>12} {'physics %':>9} {'train st/s':>11} {'train/env':>9} " \
             f"{'learn %':>7} {'gpu':<24} {'commit':<10}"
    print(header)
    print("-" * len(header))
    for r in rows:
        if "error" in r:
            print(f"{r['task']:<24} {r['error']}")
            continue
        share = r["physics_share"]
        print(f"{r['task']:<24} {r['num_envs']:>6} {r['env_steps_per_s']:>12,.0f} "
              f"{fmt(share and 100 * share, '.1f'):>9} {r['train_steps_per_s']:>11,.0f} {r['train_over_env']:>9.2f} "
              f"{100 * r['train_learn_share']:>7.1f} {r['gpu']:<24} {r['commit']:<10}")


def main(argv=None) -> None:
    args = parser().parse_args(argv)
    check_at_least(num_envs=(args.num_envs, 1), steps=(args.steps, 1), train_iterations=(args.train_iterations, 1),
                   warmup_steps=(args.warmup_steps, 0))
    from lap_warp.registry import get_task

    for task in args.tasks:  # an unknown name before any task runs
        get_task(task)
    if len(set(args.tasks)) != len(args.tasks):
        raise LapWarpError("--tasks names a task twice")
    rows = load_previous(args)
    finished = {r["task"] for r in rows if "error" not in r}
    rows = [r for r in rows if r["task"] in finished]  # a failed task is tried again
    todo = [t for t in args.tasks if t not in finished]
    if finished & set(args.tasks):
        print(f"[lap-warp] --resume: {len(finished & set(args.tasks))} of {len(args.tasks)} tasks done in "
              f"{args.json}; running {' '.join(todo) or 'none'}", flush=True)
    scratch = Path(tempfile.mkdtemp(prefix="lap_warp_bench_all_"))
    try:
        for task in todo:
            print(f"[lap-warp] bench --all: {task}", flush=True)
            rows.append(run_task(args, task, scratch))
            write_json(args.json, {"settings": settings_of(args), "argv": sys.argv[1:] if argv is None else argv,
                                   "cpu_count": os.cpu_count(), "rows": rows}, indent=2)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    order = {t: i for i, t in enumerate(args.tasks)}
    print_rows(sorted((r for r in rows if r["task"] in order), key=lambda r: order[r["task"]]))
    failed = [r["task"] for r in rows if "error" in r]
    if failed:
        raise LapWarpError(f"{len(failed)} task(s) failed: {' '.join(failed)} (their output is above); "
                           "--resume runs them again")


if __name__ == "__main__":
    run_main(main)
