"""Where one PPO update's time goes: host time against GPU time, and the
kernel launches, from torch's profiler (the figures of docs/benchmarks.md).

    python scripts/profile_update.py --task a1_flat_latent --num_envs 4096 [--set runner.sync_free_update=true]

Two training iterations run first (compilation, warm-up and, for the graphed
update, its capture); the third iteration's update is profiled.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import torch  # noqa: E402
from torch.profiler import ProfilerActivity, profile  # noqa: E402

import tasks  # noqa: E402, F401  (registers the built-in tasks)
from lap_warp.cli import resolve_task_cfg  # noqa: E402
from lap_warp.cli_args import add_task_args, run_main  # noqa: E402
from lap_warp.config import to_dict  # noqa: E402
from lap_warp.learn.rl import Runner, RslRlVecEnv, runner_dict  # noqa: E402


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_task_args(parser)
    parser.add_argument("--rows", type=int, default=25, help="rows of the per-operator table")
    args = parser.parse_args(argv)
    _, task_class, cfg, device = resolve_task_cfg(args)
    task = task_class(cfg, device)
    runner = Runner(RslRlVecEnv(task, to_dict(cfg)), runner_dict(cfg.runner), log_dir=None, device=device)
    runner.learn(2)
    update, profiled = runner.alg.update, {}
    cuda = torch.device(device).type == "cuda"
    activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if cuda else [])

    def profiled_update():
        if cuda:
            torch.cuda.synchronize()
        with profile(activities=activities) as prof:
            out = update()
            if cuda:
                torch.cuda.synchronize()
        profiled["prof"] = prof
        return out

    runner.alg.update = profiled_update
    runner.learn(1)
    events = profiled["prof"].key_averages()
    sort = "cuda_time_total" if cuda else "cpu_time_total"
    print(events.table(sort_by=sort, row_limit=args.rows))
    launches = sum(e.count for e in events if e.key in ("cudaLaunchKernel", "cudaLaunchKernelExC", "cudaGraphLaunch"))
    print(f"update of {type(runner.alg).__name__} at {task.num_envs} worlds: "
          f"{launches} kernel / graph launches (with the profiler's overhead in the host times above)")


if __name__ == "__main__":
    run_main(main)
