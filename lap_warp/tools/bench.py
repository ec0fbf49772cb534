"""Throughput benchmark: the physics ceiling, the task's env step, and training.

    python -m lap_warp.tools.bench --task a1_flat_latent --num_envs 4096 8192 16384 --json bench.json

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
import torch

import tasks  # noqa: F401  (registers the built-in tasks)
from lap_warp.cli import resolve_task_cfg
from lap_warp.cli_args import add_task_args, run_main
from lap_warp.config import to_dict
from lap_warp.errors import LapWarpError
from lap_warp.files import write_json
from lap_warp.paths import source_commit
from lap_warp.learn.rl import Runner, RslRlVecEnv, runner_dict


class Clock:
    """Wall-clock intervals that include all queued device work."""

    def __init__(self, device: torch.device):
        self.cuda = device.type == "cuda"

    def sync(self) -> None:
        if self.cuda:
            torch.cuda.synchronize()

    def now(self) -> float:
        self.sync()
        return time.perf_counter()


class PhysicsTimer:
    """Device events around every physics step of a task (CUDA only): a
    backend wrapped around the Sim's own."""

    def __init__(self, sim):
        self.sim = sim
        self.pairs: list[tuple] = []
        self.inner = sim.use_physics(self)

    def step(self) -> None:
        start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
        start.record()
        self.inner.step()
        end.record()
        self.pairs.append((start, end))

    def total_s(self) -> float:
        torch.cuda.synchronize()
        total = sum(s.elapsed_time(e) for s, e in self.pairs) / 1e3
        self.pairs.clear()
        return total

    def remove(self) -> None:
        self.sim.use_physics(self.inner)


def random_actions(task) -> torch.Tensor:
    # PPO's first actions: a unit Gaussian around zero.
    return torch.randn(task.num_envs, task.num_actions, device=task.device)


def bench_size(task_class, cfg, device: str, steps: int, train_iterations: int, warmup_steps: int = 50) -> dict:
    clock = Clock(torch.device(device))
    t0 = clock.now()
    task = task_class(cfg, device)
    for _ in range(10):  # compile, capture the graph
        task.step(random_actions(task))
    startup = clock.now() - t0
    n = task.num_envs
    for _ in range(warmup_steps):  # leave the start states behind
        task.step(random_actions(task))

    timer = PhysicsTimer(task.sim) if clock.cuda else None
    actions = [random_actions(task) for _ in range(8)]
    t0 = clock.now()
    for i in range(steps):
        task.step(actions[i % len(actions)])
    env_s = clock.now() - t0
    result = {
        "num_envs": n,
        "startup_s": startup,
        "env_steps_per_s": n * steps / env_s,
        "physics_substeps_per_s_in_step": None,
        "physics_share": None,
    }
    result |= task.sim.stats()
    phys_s = None
    if timer is not None:
        phys_s = timer.total_s()
        timer.remove()
        result["physics_share"] = phys_s / env_s
        result["physics_substeps_per_s_in_step"] = n * steps * cfg.sim.decimation / phys_s
        result["physics_alone_substeps_per_s"] = replay_alone(task, reps=min(steps, 100))
    task.sim.check_capacity(worlds=False)  # the task resets a world that ran out of rows

    env = RslRlVecEnv(task, to_dict(cfg))
    runner = Runner(env, runner_dict(cfg.runner), log_dir=None, device=device)
    learn_s = [0.0]
    update = runner.alg.update

    def timed_update():
        t = clock.now()
        out = update()
        learn_s[0] += clock.now() - t
        return out

    runner.alg.update = timed_update
    runner.learn(2)  # warm-up: the graphed update captures its step in the second
    learn_s[0] = 0.0
    t0 = clock.now()
    runner.learn(train_iterations)
    total = clock.now() - t0
    collected = n * cfg.runner.num_steps_per_env * train_iterations
    result["train_steps_per_s"] = collected / total
    result["train_collection_steps_per_s"] = collected / (total - learn_s[0])
    result["train_learn_share"] = learn_s[0] / total
    result["train_over_env"] = result["train_steps_per_s"] / result["env_steps_per_s"]
    captured = [what for what, flag in (("step", "graph_captured"), ("act", "act_graph_captured"))
                if getattr(runner.alg, flag, False)]
    result["update"] = type(runner.alg).__name__ + (f" ({' and '.join(captured)} captured)" if captured else "")
    # Where the time of one training step goes (ms per control step of all worlds).
    env_step_ms = 1e3 * env_s / steps
    collect_step_ms = 1e3 * (total - learn_s[0]) / (cfg.runner.num_steps_per_env * train_iterations)
    physics_ms = 1e3 * phys_s / steps if timer is not None else None
    result["ms_per_step"] = {
        "physics": physics_ms,
        "task": env_step_ms - physics_ms if physics_ms is not None else None,
        "env_step": env_step_ms,
        "policy_and_storage": collect_step_ms - env_step_ms,
        "ppo_update": 1e3 * learn_s[0] / (cfg.runner.num_steps_per_env * train_iterations),
    }
    if clock.cuda:
        free, total_mem = torch.cuda.mem_get_info()
        result["device_memory_used_gib"] = (total_mem - free) / 2**30
        result["torch_peak_gib"] = torch.cuda.max_memory_allocated() / 2**30
    return result


def replay_alone(task, reps: int) -> float:
    """Sub-steps/s of the physics graph alone, replayed from one snapshot of
    the rollout's states (restored before every replay, outside the timing)."""
    sim = task.sim
    views = (sim.qpos, sim.qvel, sim.ctrl, sim.qacc_warmstart)
    snapshot = [v.clone() for v in views]
    total = 0.0
    for _ in range(reps):
        for view, saved in zip(views, snapshot):
            view.copy_(saved)
        start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
        start.record()
        sim.step()
        end.record()
        end.synchronize()
        total += start.elapsed_time(end) / 1e3
    for view, saved in zip(views, snapshot):
        view.copy_(saved)
    return sim.num_worlds * reps * sim.cfg.decimation / total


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
    print("\nms per control step of all worlds: physics | task (rest of the env step) | policy + storage | PPO update")
    for r in rows:
        t = r["ms_per_step"]
        print(f"{r['num_envs']:>7}  {fmt(t['physics'], '8.3f')} | {fmt(t['task'], '8.3f')} | "
              f"{t['policy_and_storage']:8.3f} | {t['ppo_update']:8.3f}   ({r.get('update', '?')})")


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
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_task_args(parser, several_sizes=True)
    parser.add_argument("--steps", type=int, default=300, help="env steps timed per size")
    parser.add_argument("--train_iterations", type=int, default=5, help="PPO iterations timed per size")
    parser.add_argument("--warmup_steps", type=int, default=50, help="untimed env steps after start-up, per size")
    parser.add_argument("--repeats", type=int, default=1,
                        help="measure each size this many times (a fresh task each time): the run-to-run spread")
    parser.add_argument("--json", help="write the results to this file")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        raise LapWarpError(f"--repeats must be >= 1, got {args.repeats}")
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
                "commit": source_commit(), "argv": sys.argv[1:] if argv is None else list(argv),
                "steps": args.steps, "train_iterations": args.train_iterations, "date": time.strftime("%Y-%m-%d %H:%M")}
        write_json(args.json, {"meta": meta, "results": rows}, indent=2)


if __name__ == "__main__":
    run_main(main)
