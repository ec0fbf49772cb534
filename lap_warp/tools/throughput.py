"""Timing of a task's step, its physics and its training, at one size: the
measurements behind ``python -m lap_warp.tools.bench``."""

from __future__ import annotations

import time

import torch

from lap_warp.config import to_dict
from lap_warp.learn.rl import RslRlVecEnv, Runner, runner_dict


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


class TorchCalls(torch.overrides.TorchFunctionMode):
    """Counts the torch functions and tensor methods called inside the block: on a GPU each
    is at least one kernel launch, and a step outside its graphed physics is bound by them."""

    def __init__(self):
        super().__init__()
        self.count = 0

    def __torch_function__(self, func, types, args=(), kwargs=None):
        self.count += 1
        return func(*args, **(kwargs or {}))


def torch_calls_per_step(task, steps: int = 5) -> float:
    """The torch calls of one control step of ``task``, the mean of ``steps`` (after one)."""
    action = random_actions(task)
    task.step(action)
    with TorchCalls() as calls:
        for _ in range(steps):
            task.step(action)
    return calls.count / steps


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
    result["torch_calls_per_step"] = torch_calls_per_step(task)  # untimed: the count slows the host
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
