"""The paper's results, every table and figure from one command.

    python -m lap_warp.reproduce --out results/paper                  # every paper group that can run here
    python -m lap_warp.reproduce --out results/deploy --only velocity --time_limit 540 --resume
    python -m lap_warp.reproduce --out results/paper --only main transfer --time_limit 540 --resume
    python -m lap_warp.reproduce --out /tmp/smoke --smoke              # the plumbing of main, on the CPU

Groups (the paper's do not overlap, nor do the last three; see ``lap_warp.reproduce.groups``):
  main         the A1's seven methods (PPO, + style, latent, latent + style, refTorques + style,
               resRL + style, behavioural cloning) at 2M env steps, 5 seeds; the first four also
               at 4096 worlds x 300 iterations, 3 seeds
  transfer     x2, x3, x4 and any direction, each for PPO, + style, latent, latent + style (2M, 3 seeds)
  sensitivity  a1_flat_latent at w in {0, .1, .3, .5, .7, 1} and latent size in {1, 2, 4, 6, 8, 12}
  style        style weight in {.1, .33, .5, .7} for PPO + style and latent + style
  position     joint-target control, with and without a joint-position prior
  h1, rod      the H1 (5M) and rod (3M) tasks' four methods, and at 4096 x 300 (3 seeds)
  gym          the Gymnasium systems whose demo and prior are made (half-cheetah, ant, humanoid):
               PPO, latent, latent + style at 4096 x 300 and at a tenth of it, 3 seeds
  seeds        main's four A1 methods at 2M (10 seeds) and 4096 x 300, h1's at 5M, rod's at 3M (5 seeds),
               rerun in one code version
  worlds       a1_flat and a1_flat_latent at 2M on 16, 64 and 4096 worlds, today's settings, 5 seeds
  optimiser    the same two at 2M with the paper preset (stable-baselines3's PPO, 16 worlds), 5 seeds
Beyond the paper, run only when named (--only), at 4096 worlds x 1000 iterations:
  velocity     a1_velocity (3 seeds), a1_velocity_latent (2), a1_velocity_position and h1_velocity (1):
               randomisation on, judged by the velocity evaluation's tracking, falls and pushes
  rough        a1_rough and a1_rough_perceptive (2 seeds), a1_rough_latent (1): the terrain curriculum,
               judged by the terrain evaluation's crossings and climbs

Every job is one ordinary training run (its folder under OUT/logs); it runs
side by side with others on the card and writes OUT/runs/<job>.json when it
ends. ``--resume`` runs only the jobs without a result, continuing a cut run
from its checkpoint; ``--time_limit S`` stops the running jobs (they save a
checkpoint) shortly before S seconds, and near the limit starts only jobs
expected to end in time, so the grid can run in 10-minute pieces. On a GPU
the jobs run under a private CUDA MPS daemon where the driver has one
(``--mps``; ``lap_warp.tools.mps``), so that their kernels overlap. At the
end, and after every piece, OUT/report.md holds the tables, plots (OUT/img)
and the claims table of whatever has finished, and what is left;
OUT/summary.json is the grid's compact record (``lap_warp.reproduce.summary``);
OUT/bundle.tar.gz carries them and the results.

``--backend ray`` runs the same jobs through Ray (the ``grid`` extra;
``lap_warp.tools.grid``): a local instance that packs them onto the card
with fractional GPU requests, or with ``--address`` a Ray cluster, the
results written here. The local scheduler stays the default.
"""

from __future__ import annotations

import argparse
import signal
import time
from pathlib import Path

from lap_warp.cli_args import check_at_least
from lap_warp.errors import LapWarpError
from lap_warp.tools import mps
from lap_warp.tools.grid import CARD_CAPACITY


def _on_gpu(device: str | None) -> bool:
    import torch

    return (device or ("cuda" if torch.cuda.is_available() else "cpu")).startswith("cuda")


def main(argv=None) -> Path:
    from lap_warp.reproduce import groups

    # The prog is named: run as a package (-m), argparse would call it "__main__.py".
    parser = argparse.ArgumentParser(prog="python -m lap_warp.reproduce", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, help="folder of the grid: results, logs, report")
    parser.add_argument("--only", nargs="+", choices=groups.GROUPS,
                        help="groups to run (default: the paper's and the untangling ones; velocity and rough "
                             "only by name)")
    parser.add_argument("--budgets", nargs="+", metavar="BUDGET",
                        help="only the jobs of these budgets (e.g. 4096x300, 2M)")
    existing = parser.add_mutually_exclusive_group()
    existing.add_argument("--resume", action="store_true", help="run only the jobs that have no result in --out")
    existing.add_argument("--report_only", action="store_true", help="write the report of --out and run nothing")
    parser.add_argument("--time_limit", type=float, metavar="S", help="stop cleanly before S seconds")
    parser.add_argument("--capacity", type=int, help="jobs side by side, in 512-world units "
                        "(a 4096-world run counts 4; default 12 on a GPU, 1 on the CPU); with --backend ray, "
                        "a job asks for its units over this of one GPU")
    parser.add_argument("--backend", choices=("local", "ray"), default="local",
                        help="run the jobs with this package's scheduler on this machine (local), or through Ray "
                             "(the grid extra): a local Ray instance, or the cluster at --address")
    parser.add_argument("--address", metavar="auto|HEAD",
                        help="with --backend ray: the Ray cluster to run on ('auto': the one this machine is "
                             "part of; HEAD: host:port of its head); results are written here, where this runs")
    parser.add_argument("--device", help="'cpu' or 'cuda:K' (default: the GPU if present, else the CPU)")
    parser.add_argument("--mps", choices=mps.MODES, default="auto",
                        help="run the side-by-side jobs under a private CUDA MPS daemon, whose concurrent kernels "
                             "make small runs several times faster (auto: on a GPU where the driver has it)")
    parser.add_argument("--smoke", action="store_true", help="the plumbing of main on the CPU: tiny runs, 1 seed")
    parser.add_argument("--adopt", nargs="+", default=[], metavar="SWEEP_JSON",
                        help="take the finished runs of earlier sweeps as the results of the jobs they ran "
                             "(same task, seed, worlds, iterations and training overrides)")
    args = parser.parse_args(argv)  # --help and a malformed argument answer before the slow imports
    from lap_warp.files import check_writable
    from lap_warp.paths import source_commit
    from lap_warp.reproduce import summary
    from lap_warp.reproduce.scheduler import adopt, result_path
    from lap_warp.tools.report import load as load_sweep

    if args.time_limit is not None and args.time_limit <= 0:
        raise LapWarpError(f"--time_limit must be > 0 s, got {args.time_limit:g}")
    check_at_least(capacity=(args.capacity, 1))
    # Ray's workers run elsewhere (another folder, another node): they get the grid's paths in full.
    out = Path(args.out).resolve() if args.backend == "ray" else Path(args.out)
    names = args.only or (["main"] if args.smoke else list(groups.PAPER_GROUPS))
    if args.smoke and set(names) != {"main"}:
        raise LapWarpError("--smoke runs the plumbing of main only: drop --only or pass --only main")
    device = "cpu" if args.smoke and not args.device else args.device
    skipped = {n: why for n in names if (why := groups.missing(n))}
    jobs = [j for n in names if n not in skipped for j in groups.group_jobs(n, out)]
    if args.budgets:
        known = sorted({j.budget for j in jobs})
        unknown = [b for b in args.budgets if b not in known]
        if unknown:
            raise LapWarpError(f"--budgets {' '.join(unknown)}: the chosen groups' budgets are {', '.join(known)}")
        jobs = [j for j in jobs if j.budget in args.budgets]
    if args.smoke:
        jobs = groups.smoke(jobs)
    for path in args.adopt:  # every file is checked before the first adopted run is written
        try:
            load_sweep(path)
        except LapWarpError as e:
            raise LapWarpError(f"--adopt: {e}") from None
    if args.address is not None and args.backend != "ray":
        raise LapWarpError("--address names a Ray cluster: pass --backend ray with it")
    if args.address is not None and args.mps == "on":
        raise LapWarpError("--mps on starts a daemon on this machine only: on a cluster, start one on each node "
                           "before 'ray start' (docs/reproducing.md) and pass --mps off")
    if args.backend == "ray" and not args.report_only:
        from lap_warp.tools import grid

        grid.ray_module()  # a missing extra is one line, before anything is written
    if args.mps == "on" and not args.report_only and args.address is None:  # its error comes before anything is written
        mps.wanted("on", _on_gpu(device), args.capacity or CARD_CAPACITY)
    check_writable(out, "--out")
    todo = [j for j in jobs if not result_path(out, j).exists()]
    if len(todo) < len(jobs) and not (args.resume or args.report_only):
        raise LapWarpError(f"{out} holds {len(jobs) - len(todo)} finished jobs of this grid: pass --resume to run "
                           "the rest, or choose another --out")
    if args.adopt:
        adopted = adopt(out, todo, [Path(p) for p in args.adopt])
        print(f"[reproduce] adopted {len(adopted)} finished runs from {len(args.adopt)} sweep files")
        todo = [j for j in todo if j not in adopted]
    header = f"Groups: {', '.join(names)}; code {source_commit()}; report of {time.strftime('%Y-%m-%d %H:%M')}."
    if args.smoke:
        header += ("\n\n**Smoke run: tiny CPU runs under the grid's labels; the figures are not results.** Its "
                   f"episodes of {groups.SMOKE_EPISODE} steps are too short to say whether a policy walks: the "
                   "report has no walk column.")
    if args.report_only:
        path = summary.write(out, jobs, skipped, header, walks=not args.smoke)
        print(f"[reproduce] report: {path}")
        return path

    cluster = False
    ray_up = args.backend == "ray" and bool(todo)  # nothing to run: no Ray to start
    if ray_up:
        from lap_warp.tools import grid

        # A local instance gets the CPUs the jobs may use (on a GPU, Ray counts the machine's own).
        cpus = None if args.address or _on_gpu(device) else (args.capacity or 1)
        cluster = grid.connect(args.address, num_cpus=cpus)
    try:
        return _run_on_device(args, out, jobs, todo, skipped, header, device, cluster)
    finally:
        if ray_up:
            import ray

            ray.shutdown()


def _run_on_device(args, out, jobs, todo, skipped, header, device, cluster) -> Path:
    """Fits the priors the jobs need, starts the MPS daemon where wanted, and runs the jobs."""
    from lap_warp.paths import resolve_path
    from lap_warp.prior import fit as prior
    from lap_warp.reproduce import groups

    if cluster:  # the jobs run on the cluster's nodes, whatever this machine has
        import ray

        on_gpu = device != "cpu" and ray.cluster_resources().get("GPU", 0) > 0
    else:
        on_gpu = _on_gpu(device)
    capacity = args.capacity or (CARD_CAPACITY if on_gpu else 1)
    under_mps = not cluster and mps.wanted(args.mps, on_gpu, capacity)
    for name, why in skipped.items():
        print(f"[reproduce] skipping group {name}: {why}")
    for k in sorted({j.latent_dim for j in todo if j.latent_dim}):
        path = groups.prior_path(out, k)
        stale = _stale_prior(path, k)
        if stale:
            print(f"[reproduce] fitting the A1 prior of latent size {k} ({stale}): {path}")
            path.parent.mkdir(parents=True, exist_ok=True)
            prior.main(["--demo", str(resolve_path(groups.A1_DEMO)), "--latent-dim", str(k), "--out", str(path)])
    daemon = mps.Daemon()
    if under_mps:
        try:
            daemon.start()
            print("[reproduce] MPS daemon started; it is quit when the grid ends", flush=True)
        except LapWarpError as e:
            if args.mps == "on":
                raise
            print(f"[reproduce] {e}: the jobs share the GPU by time slices instead", flush=True)
            under_mps = False
    try:
        return _run(args, out, jobs, todo, skipped, header, capacity, device, on_gpu, under_mps, cluster)
    finally:  # a stop, a crash or the normal end: the jobs have exited, so the daemon can go
        daemon.stop()


def _stale_prior(path: Path, latent_dim: int) -> str:
    """Why the sensitivity prior at ``path`` must be fitted (again), or "" if it fits the A1 demo as it is now:
    a prior made elsewhere (or before the demo was re-recorded) is used only if it was fitted on this demo."""
    import torch

    from lap_warp.paths import resolve_path
    from lap_warp.prior.demos import file_checksum
    from lap_warp.reproduce import groups

    if not path.exists():
        return "none yet"
    try:
        meta = torch.load(path, map_location="cpu", weights_only=True)
        fitted = (meta["demo_sha256"], int(meta["latent_dim"]))
    except Exception:  # unreadable or not a prior: fitting it again replaces it
        return "the file there is not a prior"
    if fitted != (file_checksum(resolve_path(groups.A1_DEMO)), latent_dim):
        return "the one there was fitted on another demo or latent size"
    return ""


def _run(args, out, jobs, todo, skipped, header, capacity, device, on_gpu, under_mps, cluster) -> Path:
    """Runs the jobs (under the daemon where ``under_mps``) and writes the report."""
    from lap_warp.reproduce import summary
    from lap_warp.reproduce.scheduler import result_path

    ran_on = {"device": "cuda" if on_gpu else "cpu", "mps": under_mps, "capacity": capacity}
    where = f"{'the GPU' if on_gpu else 'the CPU'}{' under MPS' if under_mps else ''}"
    if args.backend == "ray" and todo:
        scheduler = _ray_grid(args, out, jobs, todo, capacity, device, on_gpu, under_mps, cluster, ran_on)
        share = f"a unit asks for 1/{capacity} of a GPU" if on_gpu else f"{capacity} CPUs"
        print(f"[reproduce] {len(todo)} of {len(jobs)} jobs to run through Ray "
              f"({'the cluster at ' + args.address if cluster else 'a local instance on ' + where}), {share}",
              flush=True)
    else:
        scheduler = _local_scheduler(args, out, jobs, todo, capacity, device, on_gpu, under_mps, ran_on, where)
    if on_gpu and capacity > 1 and not under_mps and not cluster and args.mps == "auto" and not mps.available():
        print(f"[reproduce] {mps.CONTROL} not found: the jobs share the GPU by time slices, which is slower",
              flush=True)

    def interrupted(signum, frame):
        print(f"[reproduce] {signal.Signals(signum).name}: stopping the running jobs (they save and exit)", flush=True)
        scheduler.stop()
        path = summary.write(out, jobs, skipped, header, walks=not args.smoke)
        print(f"[reproduce] report of what finished: {path}")
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGINT, interrupted)
    signal.signal(signal.SIGTERM, interrupted)
    scheduler.run()
    path = summary.write(out, jobs, skipped, header, walks=not args.smoke)
    left = len(jobs) - sum(1 for j in jobs if result_path(out, j).exists())
    print(f"[reproduce] {len(scheduler.done)} jobs done now, {len(scheduler.failed)} failed, {left} left; "
          f"report: {path}; bundle: {out / 'bundle.tar.gz'}")
    if scheduler.failed:
        raise LapWarpError(f"{len(scheduler.failed)} jobs failed: their logs are under {out / 'logs'}")
    return path


def _local_scheduler(args, out, jobs, todo, capacity, device, on_gpu, under_mps, ran_on, where):
    from lap_warp.reproduce.scheduler import Scheduler

    scheduler = Scheduler(out, todo, capacity, device, args.time_limit, log=lambda s: print(s, flush=True),
                          under_mps=under_mps, ran_on=ran_on, finished_jobs=[j for j in jobs if j not in todo])
    expected = scheduler.expected_left_s()
    print(f"[reproduce] {len(todo)} of {len(jobs)} jobs to run, {capacity} units side by side on "
          f"{where}: expected {expected / 60:.0f} min"
          + (" (the table's rates are a GPU's; the progress lines follow the runs' own ETAs)"
             if not on_gpu and not scheduler.finished else ""),
          flush=True)
    return scheduler


def _ray_grid(args, out, jobs, todo, capacity, device, on_gpu, under_mps, cluster, ran_on):
    """The jobs as Ray tasks (``lap_warp.tools.grid``); each one done is collected here, where this runs.
    Each is expected to take what the local scheduler expects of it (finished jobs like it, else the table),
    the rest of it for a cut one."""
    import os

    from lap_warp.reproduce.scheduler import collect, done_share, earlier_walls, expected_s, grid_job
    from lap_warp.tools import grid

    by_key = {job.key: job for job in todo}
    env = {k: os.environ[k] for k in mps.Daemon.VARIABLES if k in os.environ} if under_mps else {}
    walls = earlier_walls(out, [j for j in jobs if j not in todo], ran_on)
    specs = [grid_job(job, out, device, capacity, on_gpu,
                      expected_s(job, walls, under_mps) * (1.0 - done_share(job, out))) for job in todo]
    return grid.RayGrid(out, specs,
                        collect=lambda spec, outcome: collect(by_key[spec.key], out, outcome.wall_s, ran_on),
                        time_limit_s=args.time_limit, log=lambda s: print(s, flush=True), env=env,
                        ship="auto" if cluster else "never")
