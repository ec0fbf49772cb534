"""Cold start: where a fresh process's time goes until its first PPO iterations.

    python -m lap_warp.tools.coldstart --task a1_flat_latent --empty_cache --json coldstart.json
    python -m lap_warp.tools.bench --cold --task a1_flat_latent --empty_cache     (the same)

Each measurement is a new Python process, timed by phase: the interpreter's
start, the imports (torch; MuJoCo and MuJoCo Warp; the task and the
learner), Warp's runtime, the task's set-up (the model build: MjModel,
put_model, make_data, and the rest), the first env step (where MuJoCo Warp's
kernels are first launched and the physics graph is captured), the
learner's set-up, and the first two PPO iterations (collection and update;
on a GPU the graphed update captures its CUDA graph in the second). Each
Warp module load is listed with its phase and whether Warp compiled the
module or read it from its kernel cache.

--empty_cache measures twice in a temporary Warp kernel cache (and CUDA
compute cache), removed afterwards, so that the user's caches are left
alone: first empty (cold), then filled by that first run (warm). Without
it, one process uses the caches as they are.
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

from lap_warp.cli_args import add_task_args, check_at_least, run_main
from lap_warp.errors import LapWarpError
from lap_warp.files import check_output_file, write_json


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m lap_warp.tools.coldstart", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_task_args(p)
    p.add_argument("--empty_cache", action="store_true",
                   help="measure in a temporary, empty Warp kernel cache and CUDA compute cache (then again warm)")
    p.add_argument("--iterations", type=int, default=2, help="PPO iterations timed after start-up (default 2)")
    p.add_argument("--load_workers", type=int, default=0,
                   help="before the task's set-up, load every imported Warp module on this many threads "
                        "(Warp's force_load(max_workers)); 0, the default: Warp loads each module at its first launch")
    p.add_argument("--json", help="write the breakdown to this file")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --json")
    p.add_argument("--child_result", help=argparse.SUPPRESS)  # the measuring process writes its result here
    p.add_argument("--child_spawned_at", type=float, help=argparse.SUPPRESS)
    return p


# ------------------------------------------------------------------ the measured process
def measure(args) -> dict:
    """One start-up, in this process (fresh: nothing heavy imported yet)."""
    entered = time.time()
    from lap_warp.tools.startup import StartupLog

    log = StartupLog()
    if args.child_spawned_at is not None:
        log.add_phase("interpreter start", entered - args.child_spawned_at)
    with log.recording():
        with log.phase("import torch"):
            import torch
        with log.phase("import MuJoCo, MuJoCo Warp, Warp (lap_warp.sim)"):
            import lap_warp.sim
        with log.phase("start Warp's runtime (devices)"):
            lap_warp.sim.init_warp()
        with log.phase("import the task and the learner; resolve the config"):
            from lap_warp.cli import resolve_task_cfg
            from lap_warp.tools.startup import first_iterations, preload_modules, random_actions

            task_name, task_class, cfg, device = resolve_task_cfg(args)
            import lap_warp.learn.rl  # noqa: F401  (rsl-rl)
        if device.startswith("cuda"):
            log.sync = torch.cuda.synchronize
        if args.load_workers:
            with log.phase(f"preload the imported Warp modules ({args.load_workers} threads)"):
                preloaded = preload_modules(device, args.load_workers)
        import mujoco_warp

        build, put, make = ("task set-up: model build (MjModel)", "task set-up: put_model",
                            "task set-up: make_data")
        log.reserve(build, put, make)
        with (log.timed(task_class, "_build_model", build), log.timed(mujoco_warp, "put_model", put),
              log.timed(mujoco_warp, "make_data", make)):
            with log.phase("task set-up: the rest (managers, prior, first resets)"):
                task = task_class(cfg, device)
        with log.phase("first env step (physics graph captured)"):
            task.step(random_actions(task))
        first_iterations(task, cfg, device, log, args.iterations)
    gpu = torch.cuda.get_device_name(torch.device(device)) if device.startswith("cuda") else "cpu"
    return {"task": task_name, "device": device, "gpu": gpu, "num_envs": cfg.env.num_envs,
            "load_workers": args.load_workers, "preloaded_modules": preloaded if args.load_workers else 0,
            "kernel_cache": _kernel_cache_dir(), "phases": log.rows(), "modules": log.modules} | log.summary()


def _kernel_cache_dir() -> str:
    import warp as wp

    return str(wp.config.kernel_cache_dir)


# ------------------------------------------------------------------ the front end
def spawn(argv: list[str], env: dict, result: Path) -> dict:
    """``measure`` in a new process; its output passes through."""
    command = [sys.executable, "-m", "lap_warp.tools.coldstart", *argv, "--child_result", str(result),
               "--child_spawned_at", repr(time.time())]
    done = subprocess.run(command, env=env)
    if done.returncode == 2:  # a user's error, told in one line by the process
        raise SystemExit(2)
    if done.returncode != 0:
        raise LapWarpError(f"the measured process failed (exit code {done.returncode}); its output is above")
    return json.loads(result.read_text())


def print_breakdown(run: dict, label: str) -> None:
    print(f"\nstart-up of {run['task']} ({run['num_envs']} worlds on {run['device']}), {label}")
    header = f"{'phase':<58} {'wall s':>8} {'compiled':>13} {'from cache':>13} {'rest s':>8}"
    print(header)
    print("-" * len(header))
    for p in run["phases"]:
        compiled = f"{p.get('compiled', 0):>3} / {p.get('compiled_s', 0.0):6.2f}" if p.get("compiled") else "-"
        cached = f"{p.get('cached', 0):>3} / {p.get('cached_s', 0.0):6.2f}" if p.get("cached") else "-"
        rest = p.get("rest_s", p["wall_s"])
        rest = "overlap" if rest is None else f"{rest:.2f}"
        print(f"{p['phase']:<58} {p['wall_s']:>8.2f} {compiled:>13} {cached:>13} {rest:>8}")
    print(f"{'total':<58} {run['total_s']:>8.2f} {run['modules_compiled']:>3} / {run['compile_s']:6.2f} "
          f"{run['modules_cached']:>3} / {run['cached_s']:6.2f}")
    print("(compiled, from cache: Warp modules, count / seconds; overlap: loads on several threads, "
          "their seconds add up to more than the phase's)")


def print_modules(run: dict) -> None:
    print(f"\nWarp module loads, in order ({run['kernel_cache']}):")
    for m in run["modules"]:
        how = "compiled" if m["compiled"] else "cached"
        print(f"  {m['seconds']:8.3f} s  {how:<8}  {m['module']:<64} {m['phase']}")


def main(argv=None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser().parse_args(argv)
    if args.child_result:
        write_json(args.child_result, measure(args))
        return
    check_at_least(iterations=(args.iterations, 1), load_workers=(args.load_workers, 0), num_envs=(args.num_envs, 1))
    if args.json:
        check_output_file(args.json, "--json", args.overwrite)
    from lap_warp.cli import select_task

    select_task(args)  # an unknown task is one line here, before any process starts
    child_argv = [a for a in argv if a not in ("--overwrite", "--empty_cache")]
    if args.json:  # the parent writes the JSON
        i = child_argv.index("--json")
        del child_argv[i:i + 2]
    scratch = Path(tempfile.mkdtemp(prefix="lap_warp_coldstart_"))
    runs = []
    try:
        env = dict(os.environ)
        if args.empty_cache:
            env["WARP_CACHE_PATH"] = str(scratch / "warp")
            env["CUDA_CACHE_PATH"] = str(scratch / "cuda")  # the driver's compute cache (PTX to SASS)
        for label in (("empty caches (cold)", "the caches that run filled (warm)") if args.empty_cache
                      else ("the caches as they are",)):
            run = spawn(child_argv, env, scratch / f"run{len(runs)}.json") | {"caches": label}
            runs.append(run)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)  # the temporary caches too
    for run in runs:
        print_breakdown(run, run["caches"])
    print_modules(runs[0])
    if args.json:
        from lap_warp.paths import source_commit

        meta = {"commit": source_commit(), "argv": argv, "date": time.strftime("%Y-%m-%d %H:%M"),
                "cpu_count": os.cpu_count()}
        write_json(args.json, {"meta": meta, "runs": runs}, indent=2)


if __name__ == "__main__":
    run_main(main)
