"""The GPU figures of docs/benchmarks.md and docs/results.md: the benchmark,
then the training grids.

    python scripts/gpu_figures.py --out results/ [--stages bench 2m+transfer] [--parallel] [--time_limit S]

Every job writes its JSON into --out as soon as it ends (the grids after
every run), so a run cut short keeps what it finished, and the same
command into the same --out runs only what is missing. By default the jobs
run one after another in this process (kernels compile once), stages in
the order given. With --parallel each job of a grid stage runs as its own
process, all at once (and those of 'a+b' together), logging to
<out>/<job>.log: a grid of 512 worlds leaves most of the GPU idle, so its
tasks share one card at little cost to each (their wall-clock times are
then not comparable; their learning curves are). The benchmark stages
always run alone. --time_limit bounds the whole run, so a call on a
time-boxed machine returns with what finished. Merge a grid's files for
the report:

    python -m lap_warp.tools.report --merge results/sweep_2m_*.json --plot docs/img/sweep_2m.png
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from lap_warp.tools import bench, sweep  # noqa: E402

BASE = ["a1_flat", "a1_flat_latent", "a1_flat_style", "a1_flat_latent_style"]
TRANSFER = ["a1_flat_x2", "a1_flat_x4", "a1_anydir"]  # each with and without the prior
BENCH_STAGES = {"bench", "spread", "ppo", "graphed", "graphed_spread", "solver", "candidate", "capacity", "defaults"}
# The defaults before the graphed update and 5 / 10 iterations (2026-12-15): rsl-rl's own update and a
# converged solver. The stages that made the figures of those days pin them, so that they reproduce.
OLD = ["--set", "runner.graph_update=false", "sim.iterations=10", "sim.ls_iterations=20"]
EAGER = ["--set", "runner.graph_update=false"]  # rsl-rl's update (or the sync-free one); solver settings beside
GRAPHED_IT10 = ["--set", "runner.graph_update=true", "sim.iterations=10", "sim.ls_iterations=20"]
GRAPHED_IT5 = ["--set", "runner.graph_update=true", "sim.iterations=5", "sim.ls_iterations=10"]


def grid(out: Path, name: str, tasks: list[str], *args: str) -> tuple[str, object, list[str]]:
    argv = ["--tasks", *tasks, *args, "--log_root", "logs/sweeps", "--out", str(out / f"{name}.json"), "--resume"]
    return name, sweep, argv


def stages(out: Path) -> dict[str, list]:
    """Stage -> jobs (name, module with main(argv), argv)."""
    def latent_bench(name: str, *args: str, sizes: tuple[str, ...] = ("4096",)) -> tuple:
        return name, bench, ["--task", "a1_flat_latent", "--num_envs", *sizes, "--steps", "200", *args,
                             "--json", str(out / f"{name}.json")]

    return {
        # The defaults as they are: the headline of docs/benchmarks.md, with its spread and larger sizes.
        "defaults": [
            latent_bench("bench_defaults_repeats", "--repeats", "3"),
            latent_bench("bench_defaults_sizes", sizes=("8192", "16384")),
        ],
        "bench": [
            latent_bench("bench_latent", *OLD, sizes=("4096", "8192")),
            ("bench_flat", bench, ["--task", "a1_flat", "--num_envs", "4096", "8192", "--steps", "200",
                                   "--train_iterations", "3", *OLD, "--json", str(out / "bench_flat.json")]),
        ],
        # The run-to-run spread of the same version, and the update without host reads against rsl-rl's.
        "spread": [latent_bench("bench_latent_repeats", "--repeats", "3", *OLD)],
        "ppo": [latent_bench("bench_sync_free_ppo", *OLD, "runner.sync_free_update=true", sizes=("4096", "8192"))],
        # The graphed update and policy, with the converged and the cheaper solver, and the old
        # defaults last in the same process (the baseline on the same card and version).
        "graphed": [
            latent_bench("bench_graphed_ppo", *GRAPHED_IT10),
            latent_bench("bench_graphed_it5_ls10", *GRAPHED_IT5, sizes=("4096", "8192")),
            latent_bench("bench_baseline", *OLD),
        ],
        # The run-to-run spread of the graphed runs, with both solvers.
        "graphed_spread": [
            latent_bench("bench_graphed_repeats", "--repeats", "3", *GRAPHED_IT10),
            latent_bench("bench_graphed_it5_ls10_repeats", "--repeats", "3", *GRAPHED_IT5),
        ],
        # Fewer solver iterations or a looser tolerance, with rsl-rl's update: what the physics saves
        # (on a GPU the solver loops until the last world converges).
        "solver": [
            latent_bench(f"bench_solver_{name}", *EAGER, *settings)
            for name, settings in (("it5_ls10", ["sim.iterations=5", "sim.ls_iterations=10"]),
                                   ("it3_ls6", ["sim.iterations=3", "sim.ls_iterations=6"]),
                                   ("tol1e-6", ["sim.iterations=10", "sim.ls_iterations=20", "sim.tolerance=1e-6"]))
        ],
        # The levers of the sync-free update: it with a cheaper solver (fewer iterations, or the same
        # iterations with a looser tolerance).
        "candidate": [
            latent_bench(f"bench_candidate_{name}", *EAGER, "runner.sync_free_update=true", *settings,
                         sizes=("4096", "8192"))
            for name, settings in (("it5_ls10", ["sim.iterations=5", "sim.ls_iterations=10"]),
                                   ("tol1e-6", ["sim.iterations=10", "sim.ls_iterations=20", "sim.tolerance=1e-6"]))
        ],
        # Capacities near what the rollout uses, against the model-derived bound: does the size cost time?
        "capacity": [latent_bench("bench_small_capacity", "--train_iterations", "3",
                                  "--set", "sim.nconmax=24", "sim.njmax=128")],
        # The paper's budget: 2M env steps, few enough worlds for ~160 PPO updates; one job per method.
        "2m": [grid(out, f"sweep_2m_{t}", [t], "--seeds", "0", "1", "2", "--num_envs", "512", "--env_steps", "2e6", *OLD)
               for t in BASE],
        # The seeds the first 2M grid (2026-12-15) did not finish.
        "2m_seed2": [grid(out, f"sweep_2m_seed2_{t}", [t], "--seeds", "2", "--num_envs", "512", "--env_steps", "2e6", *OLD)
                     for t in BASE[1:]],
        # Does a cheaper solver learn as well? Against the 2M grid's a1_flat_latent (same seeds and budget).
        "solver_learning": [grid(out, f"sweep_2m_latent_it5_ls10_s{seed}", ["a1_flat_latent"], "--seeds", str(seed),
                                 "--num_envs", "512", "--env_steps", "2e6", *EAGER, "sim.iterations=5",
                                 "sim.ls_iterations=10") for seed in (0, 1, 2)],
        # Does the graphed update learn as rsl-rl's does? Against the 4096 grid's a1_flat_latent (same seeds).
        "graphed_learning": [grid(out, "sweep_4096_latent_graphed", ["a1_flat_latent"], "--seeds", "0", "1", "2",
                                  "--num_envs", "4096", "--max_iterations", "50", *GRAPHED_IT10)],
        # The fastest candidate as training runs it: the graphed update with the cheaper solver.
        "graphed_it5_learning": [grid(out, "sweep_4096_latent_graphed_it5_ls10", ["a1_flat_latent"],
                                      "--seeds", "0", "1", "2", "--num_envs", "4096", "--max_iterations", "50",
                                      *GRAPHED_IT5)],
        # The defaults against the old ones, five seeds each, in one call (run the two with --parallel).
        "defaults_learning": [grid(out, f"sweep_4096_latent_{name}", ["a1_flat_latent"], "--seeds", "0", "1", "2", "3",
                                   "4", "--num_envs", "4096", "--max_iterations", "50", *settings)
                              for name, settings in (("defaults", []), ("old_defaults", OLD))],
        # What one GPU does in well under a minute per run at 4096 worlds.
        "4096": [grid(out, "sweep_4096", BASE, "--seeds", "0", "--num_envs", "4096", "--max_iterations", "50", *OLD)],
        # The seeds the first 4096 grid (2026-12-15) did not run; one job per method.
        "4096_seeds12": [grid(out, f"sweep_4096_seeds12_{t}", [t], "--seeds", "1", "2", "--num_envs", "4096",
                              "--max_iterations", "50", *OLD) for t in BASE],
        # The 0.23 m/s prior and demo on faster and any-direction commands; one job per task pair.
        "transfer": [grid(out, f"sweep_transfer_{t}", [t, f"{t}_latent"], "--seeds", "0", "--num_envs", "4096",
                          "--max_iterations", "40", *OLD) for t in TRANSFER],
    }


class TimeLimit(BaseException):
    """The run's --time_limit was reached during an in-process job (not an
    Exception, so a job's own error handling does not swallow it)."""


def _alarm(*_):
    raise TimeLimit


def remaining(deadline: float | None) -> float:
    return float("inf") if deadline is None else deadline - time.time()


def run_here(name: str, module, argv: list[str], deadline: float | None = None) -> bool:
    left = remaining(deadline)
    if left <= 1:
        print(f"[figures] {name} skipped: time limit", flush=True)
        return False
    started = time.time()
    print(f"[figures] {name}: {' '.join(argv)}", flush=True)
    if deadline is not None:
        signal.signal(signal.SIGALRM, _alarm)
        signal.alarm(int(left))
    try:
        module.main(argv)
        ok = True
    except (Exception, TimeLimit):  # the next job still runs (or is skipped, past the limit)
        traceback.print_exc()
        ok = False
    finally:
        signal.alarm(0)
    print(f"[figures] {name} took {time.time() - started:.0f} s", flush=True)
    return ok


def run_parallel(jobs: list, out: Path, deadline: float | None = None) -> int:
    """Every job as its own process, all at once; those still running at the
    deadline are stopped (a grid file keeps its finished runs). Returns the
    number of jobs that failed or were stopped."""
    if remaining(deadline) <= 1:
        print(f"[figures] {', '.join(j[0] for j in jobs)} skipped: time limit", flush=True)
        return len(jobs)
    procs = []
    for name, module, argv in jobs:
        log = open(out / f"{name}.log", "w")
        cmd = [sys.executable, "-m", module.__name__, *argv]
        print(f"[figures] {name} (parallel): {' '.join(argv)}", flush=True)
        procs.append((name, subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT), log, time.time()))
    failed = 0
    try:
        for name, proc, log, started in procs:
            try:
                code = proc.wait(timeout=None if deadline is None else max(remaining(deadline), 0.01))
            except subprocess.TimeoutExpired:
                continue  # stopped below
            failed += code != 0
            print(f"[figures] {name} exit {code} after {time.time() - started:.0f} s", flush=True)
    finally:  # past the deadline, or this process stopped (e.g. by `timeout`): stop the jobs too
        for name, proc, log, started in procs:
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
                failed += 1
                print(f"[figures] {name} stopped after {time.time() - started:.0f} s", flush=True)
            log.close()
    return failed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True)
    parser.add_argument("--stages", nargs="+", default=["defaults", "bench", "capacity", "2m+4096+transfer"],
                        help="run in this order; with --parallel, 'a+b' runs the jobs of grid stages a and b at once")
    parser.add_argument("--parallel", action="store_true", help="run each grid stage's jobs as processes, all at once")
    parser.add_argument("--time_limit", type=float, default=None,
                        help="seconds: no job starts after this, and those running then are stopped (for a "
                             "time-boxed machine: the finished files are kept, and the same command resumes)")
    args = parser.parse_args(argv)
    deadline = None if args.time_limit is None else time.time() + args.time_limit
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plan = stages(out)
    groups = [group.split("+") for group in args.stages]
    unknown = [s for group in groups for s in group if s not in plan]
    if unknown:
        parser.error(f"unknown stage(s) {unknown}; known: {sorted(plan)}")
    benches_joined = [g for g in groups if len(g) > 1 and any(s in BENCH_STAGES for s in g)]
    if benches_joined:
        parser.error(f"benchmark stages run alone, not joined with '+': {['+'.join(g) for g in benches_joined]}")
    failed = 0
    for group in groups:
        jobs = [job for s in group for job in plan[s]]
        if args.parallel and group[0] not in BENCH_STAGES:
            failed += run_parallel(jobs, out, deadline)
        else:
            failed += sum(not run_here(*job, deadline=deadline) for job in jobs)
    return 1 if failed else 0


if __name__ == "__main__":
    # SIGTERM (as `timeout` sends) unwinds like Ctrl-C, so the parallel jobs are stopped with this process.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    raise SystemExit(main())
