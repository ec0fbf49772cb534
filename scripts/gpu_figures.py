"""The GPU figures of docs/benchmarks.md and docs/results.md, in one process
(kernels compile once): the benchmark, then the training grids.

    python scripts/gpu_figures.py --out results/ [--stages bench 2m 4096 transfer]

Each stage writes its JSON into --out as soon as it ends (the grids after
every run), so a run cut short keeps what it finished.
"""

from __future__ import annotations

import argparse
import sys
import time
import traceback
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from lap_warp import bench, sweep  # noqa: E402

BASE = ["a1_flat", "a1_flat_latent", "a1_flat_style", "a1_flat_latent_style"]
TRANSFER = ["a1_flat_x2", "a1_flat_x2_latent", "a1_flat_x4", "a1_flat_x4_latent", "a1_anydir", "a1_anydir_latent"]


def stages(out: Path) -> dict[str, list]:
    return {
        "bench": [
            (bench.main, ["--task", "a1_flat_latent", "--num_envs", "4096", "8192", "--steps", "200", "--json", str(out / "bench_latent.json")]),
            (bench.main, ["--task", "a1_flat", "--num_envs", "4096", "8192", "--steps", "200",
                          "--train_iterations", "3", "--json", str(out / "bench_flat.json")]),
        ],
        # Capacities near what the rollout uses, against the model-derived bound: does the size cost time?
        "capacity": [
            (bench.main, ["--task", "a1_flat_latent", "--num_envs", "4096", "--train_iterations", "3",
                          "--set", "sim.nconmax=24", "sim.njmax=128", "--json", str(out / "bench_small_capacity.json")]),
        ],
        # The paper's budget: 2M env steps, few enough worlds for ~160 PPO updates.
        "2m": [(sweep.main, ["--tasks", *BASE, "--seeds", "0", "1", "2", "--num_envs", "512", "--env_steps", "2e6",
                             "--log_root", "logs/sweeps", "--out", str(out / "sweep_2m.json")])],
        # What one GPU does in well under a minute per run at 4096 worlds.
        "4096": [(sweep.main, ["--tasks", *BASE, "--seeds", "0", "--num_envs", "4096", "--max_iterations", "50",
                               "--log_root", "logs/sweeps", "--out", str(out / "sweep_4096.json")])],
        "transfer": [(sweep.main, ["--tasks", *TRANSFER, "--seeds", "0", "--num_envs", "4096", "--max_iterations", "40",
                                   "--log_root", "logs/sweeps", "--out", str(out / "sweep_transfer.json")])],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True)
    parser.add_argument("--stages", nargs="+", default=["bench", "2m", "capacity", "4096", "transfer"])
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plan = stages(out)
    failed = 0
    for name in args.stages:
        for fn, argv in plan[name]:
            started = time.time()
            print(f"[figures] {name}: {' '.join(argv)}", flush=True)
            try:
                fn(argv)
            except Exception:  # the next stage still runs
                failed += 1
                traceback.print_exc()
            print(f"[figures] {name} took {time.time() - started:.0f} s", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
