"""The rod scene's contact and constraint use against its capacities, on the CPU.

    .venv/bin/python scripts/rod_capacity_use.py [--worlds 8] [--steps 300]

Random torques (std 1) drive the worlds through falls and resets; the worst
step's contacts per world and the most constraint rows in one world are
printed beside ``sim.nconmax`` / ``sim.njmax`` (docs/benchmarks.md).
"""

import argparse

import torch

import tasks  # noqa: F401  (registers the built-in tasks)
from lap_warp.registry import get_task

parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
parser.add_argument("--worlds", type=int, default=8)
parser.add_argument("--steps", type=int, default=300)
args = parser.parse_args()
entry = get_task("a1x2_rod")
cfg = entry.make_cfg()
cfg.env.num_envs = args.worlds
task = entry.task_class(cfg, "cpu")
torch.manual_seed(0)
worst_contacts, worst_rows, falls = 0.0, 0, 0
for _ in range(args.steps):
    task.step(torch.randn(task.num_envs, task.num_actions))
    falls += int(task.terminated.sum())
    stats = task.sim.stats()
    worst_contacts = max(worst_contacts, stats["contacts_per_world"])
    worst_rows = max(worst_rows, stats["rows_per_world_max"])
print(f"nconmax {task.sim.nconmax}, njmax {task.sim.njmax}: at most {worst_contacts:.1f} contacts per world, "
      f"{worst_rows} rows in one world; {falls} falls in {args.steps} steps x {args.worlds} worlds")
