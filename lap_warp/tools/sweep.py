"""Run a grid of trainings (tasks x seeds) in one process and collect their curves.

    python -m lap_warp.tools.sweep --tasks a1_flat a1_flat_latent --seeds 0 1 2 \\
        --num_envs 256 --env_steps 2e6 --out results/sweep_2m.json

Each run is an ordinary ``train.py`` run (its own folder under --log_root);
one process for the whole grid compiles the kernels once. After every run
the curves (per iteration: the per-step task and style rewards over the
rollout and over the episodes that ended, falls, episode length, throughput) are read back
from its TensorBoard file, its whole-episode evaluations (the paper's metric,
``lap_warp.learn.evaluation``) from its eval.jsonl, and the JSON is rewritten, so a grid cut short
keeps every run it finished; ``--resume`` runs only what such a file lacks,
continuing a run that was cut short from its last checkpoint (an existing
file is never overwritten without ``--resume`` or ``--overwrite``).
``python -m lap_warp.tools.report`` turns the JSON into tables and plots.
With ``--backend ray`` (the ``grid`` extra) each run is a job of its own
through Ray, side by side on a local instance or on a cluster (``--address``).
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import json
import math
import time
from pathlib import Path

from lap_warp.cli_args import check_at_least, run_main
from lap_warp.config import parse_overrides
from lap_warp.errors import LapWarpError
from lap_warp.files import check_output_file, write_json
from lap_warp.paths import source_commit
from lap_warp.tools import mps

# TensorBoard tags kept in the curves (rsl-rl's own and the task's episode logs).
CURVE_TAGS = {
    "task_per_step": "Rollout/task_per_step",
    "style_per_step": "Rollout/style_per_step",
    "episode_task_per_step": "Episode_Metric/task_per_step",
    "episode_style_per_step": "Episode_Metric/style_per_step",
    "fall": "Episode/fall",
    "episode_length": "Episode/length",
    "mean_return": "Train/mean_reward",
    "total_fps": "Perf/total_fps",
    "collection_s": "Perf/collection_time",
    "learning_s": "Perf/learning_time",
}


def trained_by(run_dir: Path) -> list[str]:
    """The code versions that trained a run, from its newest checkpoint ('unknown' where it lacks them)."""
    from lap_warp.learn.rl import latest_checkpoint, read_checkpoint

    return list(read_checkpoint(latest_checkpoint(run_dir)).get("commits", ["unknown"]))


def read_curves(run_dir: Path) -> dict[str, list]:
    """Scalars of one run's TensorBoard events, by iteration."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run_dir), size_guidance={"scalars": 0})
    acc.Reload()
    have = set(acc.Tags()["scalars"])
    curves: dict[str, list] = {}
    for key, tag in CURVE_TAGS.items():
        if tag in have:
            events = acc.Scalars(tag)
            curves[key] = [[int(e.step), float(e.value)] for e in events]
    return curves


def previous_runs(out: Path, meta: dict, resume: bool, overwrite: bool) -> list[dict]:
    """The runs of an earlier grid in ``out`` to keep (``resume``), after
    checking that it is the same grid; none if ``out`` is new or ``overwrite``."""
    if not out.exists() or overwrite:
        return []
    if not resume:
        raise LapWarpError(f"{out} exists: pass --resume to run only what it lacks, or --overwrite to start afresh")
    try:
        earlier = json.loads(out.read_text())
        runs, earlier_meta = earlier["runs"], earlier["meta"]
    except (ValueError, KeyError, TypeError) as e:
        raise LapWarpError(f"cannot resume from {out}: not a grid file ({e})") from None
    for key in ("num_envs", "env_steps", "max_iterations", "set"):
        if earlier_meta.get(key) != meta[key]:
            raise LapWarpError(f"cannot resume from {out}: its {key} is {earlier_meta.get(key)!r}, "
                               f"this grid's is {meta[key]!r}")
    return runs


def cut_run(task_root: Path, run_name: str) -> Path | None:
    """The newest folder of a run named ``run_name`` that holds a checkpoint (one cut short
    by a signal, a crash or a time limit), or None."""
    folders = sorted(d for d in task_root.glob(f"*_{run_name}") if d.is_dir() and any(d.glob("model_*.pt")))
    return folders[-1] if folders else None


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", required=True)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--num_envs", type=int, required=True)
    budget = parser.add_mutually_exclusive_group(required=True)
    budget.add_argument("--env_steps", type=float, help="env steps per run (sets the iterations)")
    budget.add_argument("--max_iterations", type=int)
    parser.add_argument("--device")
    parser.add_argument("--log_root", default="logs/sweeps")
    parser.add_argument("--out", required=True, help="JSON file of all runs' curves")
    parser.add_argument("--set", nargs="+", action="extend", default=[], metavar="KEY=VALUE",
                        help="config overrides for every run (may be given more than once)")
    existing = parser.add_mutually_exclusive_group()
    existing.add_argument("--resume", action="store_true", help="keep the runs already in --out, run the rest")
    existing.add_argument("--overwrite", action="store_true", help="start --out afresh")
    parser.add_argument("--backend", choices=("local", "ray"), default="local",
                        help="run the grid in this process, one run after another (local), or each run as a job "
                             "through Ray (the grid extra): side by side on a local Ray instance, or on --address")
    parser.add_argument("--address", metavar="auto|HEAD",
                        help="with --backend ray: the Ray cluster to run on; --out is written here")
    parser.add_argument("--capacity", type=int, help="with --backend ray: runs side by side, in 512-world units "
                        "(a run of N worlds counts ceil(N / 1024)); default 12 on a GPU, 1 on the CPU")
    parser.add_argument("--mps", choices=("auto", "on", "off"),
                        help="with --backend ray on this machine's GPU: run the jobs under a private CUDA MPS "
                             "daemon (as lap_warp.reproduce does; default auto: where the driver has one)")
    args = parser.parse_args(argv)  # --help and a malformed argument answer before the slow imports
    check_at_least(num_envs=(args.num_envs, 1), max_iterations=(args.max_iterations, 1), capacity=(args.capacity, 1))
    if args.backend != "ray" and (args.address is not None or args.capacity is not None or args.mps is not None):
        raise LapWarpError("--address, --capacity and --mps are --backend ray's: pass it with them")
    if args.address is not None and args.mps == "on":
        raise LapWarpError("--mps on starts a daemon on this machine only: on a cluster, start one on each node "
                           "before 'ray start' (docs/reproducing.md)")
    if args.backend == "ray":
        from lap_warp.tools import grid

        grid.ray_module()  # a missing extra is one line, before anything is written
    if args.env_steps is not None and not 0 < args.env_steps < math.inf:
        raise LapWarpError(f"--env_steps must be a positive number, got {args.env_steps:g}")
    for flag, values in (("--tasks", args.tasks), ("--seeds", args.seeds)):
        if len(set(values)) < len(values):  # the second of a pair would be a second run of one (task, seed)
            raise LapWarpError(f"{flag} names {sorted({v for v in values if values.count(v) > 1})} more than once")
    from lap_warp.cli import run_training  # every run of the grid is an ordinary training run, as train.py's
    from lap_warp.learn.evaluation import read_evals
    from lap_warp.learn.rl import checkpoint_iteration, latest_checkpoint
    from lap_warp.registry import get_task
    from lap_warp.task_cfg import configured

    # Each task's rollout length as its runs will see it; a bad task name or
    # override fails here, before the first run, not after hours.
    overrides = parse_overrides(args.set)
    steps_per_env = {name: configured(get_task(name).make_cfg(), [overrides]).runner.num_steps_per_env
                     for name in args.tasks}

    out = Path(args.out)
    check_output_file(out, "--out")
    meta = {"num_envs": args.num_envs, "env_steps": args.env_steps, "max_iterations": args.max_iterations,
            "set": args.set, "date": time.strftime("%Y-%m-%d %H:%M")}
    results = {"meta": meta, "runs": previous_runs(out, meta, args.resume, args.overwrite)}
    done = {(r["task"], r["seed"]) for r in results["runs"]}
    if args.backend == "ray":
        _run_on_ray(args, out, results, done, steps_per_env)
        return
    commit = source_commit()  # per run: a resumed grid may hold runs of several versions
    # Seeds outermost: a grid cut short still has every task at its first seeds.
    for seed in args.seeds:
        for name in args.tasks:
            if (name, seed) in done:
                print(f"[sweep] {name} seed {seed}: in {out} already", flush=True)
                continue
            steps_per_iteration = args.num_envs * steps_per_env[name]
            iterations = args.max_iterations or math.ceil(args.env_steps / steps_per_iteration)
            run_name = f"sweep_s{seed}_n{args.num_envs}"
            train_args = ["--task", name, "--seed", str(seed), "--num_envs", str(args.num_envs),
                          "--run_name", run_name, "--log_root", args.log_root]
            cut = cut_run(Path(args.log_root) / name, run_name) if args.resume else None
            if cut is not None:  # a run of this grid stopped before it ended: continued from its checkpoint
                print(f"[sweep] {name} seed {seed}: continuing {cut}", flush=True)
                train_args += ["--resume", str(cut), "--until", str(iterations)]
            else:
                train_args += ["--max_iterations", str(iterations)]
            if args.device:
                train_args += ["--device", args.device]
            if args.set:
                train_args += ["--set", *args.set]
            print(f"[sweep] {name} seed {seed}: {iterations} iterations x {args.num_envs} envs", flush=True)
            started = time.time()
            continued_at = checkpoint_iteration(latest_checkpoint(cut)) + 1 if cut is not None else None
            finished = continued_at is not None and continued_at >= iterations
            run_dir = cut if finished else run_training(train_args)  # finished: only its collection was lost
            run = {"task": name, "seed": seed, "num_envs": args.num_envs, "iterations": iterations,
                   "steps_per_iteration": steps_per_iteration, "wall_s": time.time() - started,
                   "commit": commit if continued_at is None else " + ".join(trained_by(Path(run_dir))),
                   "run_dir": str(run_dir), "curves": read_curves(Path(run_dir)), "evals": read_evals(Path(run_dir))}
            if continued_at is not None:  # its wall_s is this last piece's alone
                run["continued_at"] = continued_at
            results["runs"].append(run)
            write_json(out, results, indent=None)
            gc.collect()  # free the finished run's worlds and graphs before the next one
            print(f"[sweep] {name} seed {seed} done in {time.time() - started:.0f} s", flush=True)


def _run_on_ray(args, out: Path, results: dict, done: set, steps_per_env: dict) -> None:
    """Each run of the grid as a job through Ray (``lap_warp.tools.grid``): a sweep of that one run, writing
    its own file under ``--log_root``, whose run joins ``--out`` here as it ends. A cut run continues from
    its checkpoint (each job's sweep runs with ``--resume``)."""
    import os
    import signal

    import ray

    from lap_warp.errors import Interrupted
    from lap_warp.tools import grid

    root = Path(args.log_root).resolve()
    parts = Path(".sweep_parts") / out.stem  # under the root: the jobs' files travel with them on a cluster
    budget = ["--env_steps", f"{args.env_steps:g}"] if args.env_steps is not None else \
        ["--max_iterations", str(args.max_iterations)]
    jobs = []
    for seed in args.seeds:
        for name in args.tasks:
            if (name, seed) in done:
                print(f"[sweep] {name} seed {seed}: in {out} already", flush=True)
                continue
            part = parts / f"{name}_s{seed}"
            argv = ["-m", "lap_warp.tools.sweep", "--tasks", name, "--seeds", str(seed), "--num_envs",
                    str(args.num_envs), *budget, "--log_root", str(root), "--out", str(root / f"{part}.json"),
                    "--resume"] + (["--set", *args.set] if args.set else []) + \
                (["--device", args.device] if args.device else [])
            runs = f"{name}/*_sweep_s{seed}_n{args.num_envs}"
            jobs.append(grid.GridJob(f"{name}_s{seed}", tuple(argv), log=f"{part}.log",
                                     progress=f"{runs}/progress.jsonl", files=(runs, f"{part}.json")))
    if not jobs:
        return
    cluster = grid.connect(args.address, num_cpus=None if args.address or _on_gpu(args.device) else
                           (args.capacity or 1))
    try:
        on_gpu = args.device != "cpu" and ray.cluster_resources().get("GPU", 0) > 0
        capacity = args.capacity or (grid.CARD_CAPACITY if on_gpu else 1)
        units = grid.world_units(args.num_envs)
        jobs = [dataclasses.replace(job, gpu_share=grid.gpu_share(units, capacity) if on_gpu else 0.0,
                                    num_cpus=1.0 if on_gpu else float(min(units, capacity))) for job in jobs]

        def collect(job, outcome):
            run = json.loads((root / parts / f"{job.key}.json").read_text())["runs"][0]
            results["runs"].append(run)
            write_json(out, results, indent=None)

        under_mps = not cluster and mps.wanted(args.mps or "auto", on_gpu, capacity)
        daemon = mps.Daemon()
        if under_mps:
            try:
                daemon.start()
            except LapWarpError as e:
                if args.mps == "on":
                    raise
                print(f"[sweep] {e}: the jobs share the GPU by time slices instead", flush=True)
                under_mps = False
        env = {k: os.environ[k] for k in mps.Daemon.VARIABLES if k in os.environ} if under_mps else {}
        runner = grid.RayGrid(root, jobs, collect, log=lambda s: print(s.replace("[grid]", "[sweep]"), flush=True),
                              env=env, ship="auto" if cluster else "never")
        print(f"[sweep] {len(jobs)} runs through Ray "
              f"({'the cluster at ' + args.address if cluster else 'a local instance'}"
              f"{', under MPS' if under_mps else ''})", flush=True)

        def stop(signum, frame):
            runner.stop()
            raise Interrupted(f"stopped; --resume continues the cut runs from their checkpoints ({out})", signum)

        signal.signal(signal.SIGINT, stop)
        signal.signal(signal.SIGTERM, stop)
        try:
            runner.run()
        finally:  # the jobs have ended: the daemon can go
            daemon.stop()
    finally:
        ray.shutdown()
    if runner.failed:
        raise LapWarpError(f"{len(runner.failed)} runs failed: their logs are under {root / parts}")


def _on_gpu(device: str | None) -> bool:
    import torch

    return (device or ("cuda" if torch.cuda.is_available() else "cpu")).startswith("cuda")


if __name__ == "__main__":
    run_main(main)
