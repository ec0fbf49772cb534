"""Throughput benchmark: the physics ceiling, the task's env step, and training.

    python -m lap_warp.tools.bench --task a1_flat_latent --num_envs 4096 8192 16384 --json bench.json
    python -m lap_warp.tools.bench --cold --task a1_flat_latent --empty_cache   (lap_warp.tools.coldstart)
    python -m lap_warp.tools.bench --all --num_envs 4096 --json all.json --resume   (lap_warp.tools.bench_all)

For each size, after warm-up (compilation and graph capture excluded):
  1. physics: device time of the physics sub-steps inside the real env step
     (events around the physics graph, over a rollout with resets), and the
     same graph replayed alone on a snapshot of the rollout's states;
  2. env steps/s of the task's full step with random actions and resets;
  3. training steps/s of the real rsl-rl runner (collection and learning).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from lap_warp.cli_args import add_task_args, check_at_least, run_main
from lap_warp.files import check_output_file, write_json
from lap_warp.paths import source_commit


def fmt(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def print_table(rows: list[dict], task_name: str, device: str) -> None:
    print(f"\nlap-warp benchmark: task {task_name} on {device}")
    header = f"{'envs':>7} {'env steps/s':>12} {'physics %':>9} {'phys sub/s':>11} {'alone sub/s':>11} " \
             f"{'train st/s':>11} {'train/env':>9} {'learn %':>7} {'contacts':>8} {'rows max':>11} {'slv lim %':>9} {'slv it':>8} " \
             f"{'mem GiB':>7} {'start s':>7}"
    print(header)
    print("-" * len(header))
    for r in rows:
        print(
            f"{r['num_envs']:>7} {r['env_steps_per_s']:>12,.0f} {fmt(r['physics_share'] and 100 * r['physics_share'], '9.1f')} "
            f"{fmt(r['physics_substeps_per_s_in_step'], '11,.0f')} {fmt(r.get('physics_alone_substeps_per_s'), '11,.0f')} "
            f"{r['train_steps_per_s']:>11,.0f} {r['train_over_env']:>9.2f} {100 * r['train_learn_share']:>7.1f} "
            f"{r['contacts_per_world']:>4.1f}/{r['nconmax']:<3} {r['rows_per_world_max']:>5}/{r['njmax']:<5} "
            f"{100 * r['solver_limit_share']:>9.1f} {r['solver_iterations_mean']:>4.1f}/{r['solver_iterations_max']:<3} "
            f"{fmt(r.get('device_memory_used_gib'), '7.1f')} {r['startup_s']:>7.1f}"
        )
    print("\nms per control step of all worlds: physics | task (rest of the env step) | policy + storage | PPO update "
          "| torch calls a step")
    below_noise = False
    for r in rows:
        t = r["ms_per_step"]
        # policy + storage is a difference of two timings (a training step less a random-action env step);
        # below zero it says only that the difference is lost in their noise.
        rest = t["policy_and_storage"]
        below_noise |= rest < 0
        print(f"{r['num_envs']:>7}  {fmt(t['physics'], '8.3f')} | {fmt(t['task'], '8.3f')} | "
              f"{format(rest, '8.3f') if rest >= 0 else '     <0*'} | {t['ppo_update']:8.3f} | "
              f"{fmt(r.get('torch_calls_per_step'), '6.0f')}   ({r.get('update', '?')})")
    if below_noise:
        print("* the training rollout's env steps ran faster than the random-action ones: "
              "policy + storage is below the two timings' noise (more --steps and --train_iterations narrow it)")


SPREAD_KEYS = ("env_steps_per_s", "train_steps_per_s", "physics_share", "train_over_env")


def spread(rows: list[dict]) -> dict[int, dict[str, tuple[float, float, float, float]]]:
    """Per size, for each headline figure over the repeats: (mean, std, min, max)."""
    out: dict[int, dict] = {}
    for n in dict.fromkeys(r["num_envs"] for r in rows):
        mine = [r for r in rows if r["num_envs"] == n]
        out[n] = {}
        for key in SPREAD_KEYS:
            values = np.array([r[key] for r in mine if r[key] is not None], dtype=float)
            if len(values):
                out[n][key] = (float(values.mean()), float(values.std()), float(values.min()), float(values.max()))
    return out


def print_spread(rows: list[dict]) -> None:
    print("\nrun-to-run spread over the repeats: mean ± std (min – max)")
    for n, figures in spread(rows).items():
        cells = []
        for key, (m, s, lo, hi) in figures.items():
            spec = ",.0f" if key.endswith("per_s") else ".3f"
            cells.append(f"{key} {m:{spec}} ± {s:{spec}} ({lo:{spec}} – {hi:{spec}})")
        print(f"{n:>7}  " + "; ".join(cells))


def main(argv=None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    # --cold and --all are benchmarks of their own, with their own flags.
    for flag, module in (("--cold", "coldstart"), ("--all", "bench_all")):
        if flag in argv:
            import importlib

            importlib.import_module(f"lap_warp.tools.{module}").main([a for a in argv if a != flag])
            return
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_task_args(parser, several_sizes=True)
    parser.add_argument("--steps", type=int, default=300, help="env steps timed per size")
    parser.add_argument("--train_iterations", type=int, default=5, help="PPO iterations timed per size")
    parser.add_argument("--warmup_steps", type=int, default=50, help="untimed env steps after start-up, per size")
    parser.add_argument("--repeats", type=int, default=1,
                        help="measure each size this many times (a fresh task each time): the run-to-run spread")
    parser.add_argument("--cold", action="store_true",
                        help="instead: the start-up's breakdown by phase (python -m lap_warp.tools.coldstart --help)")
    parser.add_argument("--all", action="store_true",
                        help="instead: one task per robot and action kind (python -m lap_warp.tools.bench_all --help)")
    parser.add_argument("--json", help="write the results to this file")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --json")
    args = parser.parse_args(argv)
    # Before any world is built: a bad size or count must not cost the sizes measured before it.
    check_at_least(num_envs=(args.num_envs, 1), steps=(args.steps, 1), train_iterations=(args.train_iterations, 1),
                   warmup_steps=(args.warmup_steps, 0), repeats=(args.repeats, 1))
    if args.json:
        check_output_file(args.json, "--json", args.overwrite)
    # After parsing, so that --help and a malformed argument answer at once.
    import torch

    from lap_warp.cli import resolve_task_cfg
    from lap_warp.tools.throughput import bench_size

    task_name, task_class, cfg, device = resolve_task_cfg(args)
    sizes = args.num_envs or [cfg.env.num_envs]
    rows = []
    for repeat in range(args.repeats):
        for n in sizes:
            cfg.env.num_envs = n
            row = bench_size(task_class, cfg, device, args.steps, args.train_iterations, args.warmup_steps)
            rows.append(row | {"repeat": repeat})
            print(json.dumps(rows[-1]), flush=True)
    print_table(rows, task_name, device)
    if args.repeats > 1:
        print_spread(rows)
    if args.json:
        meta = {"task": task_name, "device": device, "gpu": torch.cuda.get_device_name() if device != "cpu" else "cpu",
                "commit": source_commit(), "argv": argv,
                "steps": args.steps, "train_iterations": args.train_iterations, "date": time.strftime("%Y-%m-%d %H:%M")}
        write_json(args.json, {"meta": meta, "results": rows}, indent=2)


if __name__ == "__main__":
    run_main(main)
