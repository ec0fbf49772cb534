"""Behavioural cloning: the policy network regressed on the demonstration
(the command: ``python -m lap_warp.tools.bc``).

Each demonstration step becomes one world of the task, set to the demo's
state with the demo's phase, so the observation is the one the task itself
builds from that state; the target is the demo's torque command at that step.
The actor of the same network PPO trains (the runner's, with its observation
normaliser, fitted on these observations) is regressed on the pairs with
Adam, its mean output against the command. The result is an ordinary run
folder (``config.yaml``, ``model_<epochs>.pt``): ``play.py`` plays it, and a
whole-episode evaluation of it (``eval.jsonl``, the paper's metric) is run
at the end (``eval.num_envs`` worlds). Only torque-action tasks: the demo's actions are torque commands.
"""

from __future__ import annotations

import time
from datetime import datetime
from pathlib import Path

import torch

from lap_warp.config import to_dict
from lap_warp.errors import LapWarpError
from lap_warp.files import check_writable
from lap_warp.learn.evaluation import Evaluator
from lap_warp.learn.rl import RslRlVecEnv, Runner, new_run_dir, runner_dict
from lap_warp.learn.training import write_config
from lap_warp.paths import resolve_path
from lap_warp.prior.demos import load_demo


def demo_pairs(task) -> tuple[torch.Tensor, torch.Tensor]:
    """(observations [T, obs], torque commands [T, J]) of the task's demonstration,
    one world per step (the task must have ``T`` worlds)."""
    demo = task.demo
    if demo is None:
        raise LapWarpError("behavioural cloning needs style.demo (the demonstration to clone)")
    steps = demo.length
    if task.num_envs != steps:
        raise LapWarpError(f"the task has {task.num_envs} worlds, the demo {steps} steps: one world per step")
    everything = torch.ones(steps, dtype=torch.bool, device=task.device)
    task.sim.reset(everything, demo.qpos, demo.qvel)
    task.phase = torch.arange(steps, device=task.device)
    task.episode_steps.fill_(1)  # past its first step: the contact sensors read this state's forces
    task.sim.forward()
    return task.compute_observations(), demo.actions.clone()


def clone(task_name: str, task_class: type, cfg, device: str, epochs: int, lr: float, log_root: Path,
          run_name: str) -> Path:
    """Clone the demonstration of the resolved task into a new run under ``log_root``; returns its folder."""
    if cfg.actions.type != "torque":
        raise LapWarpError(f"task {task_name} acts through '{cfg.actions.type}' actions; behavioural cloning "
                           "regresses torque commands: choose a torque task (a1_flat, a1_flat_style)")
    check_writable(log_root / task_name, "--log_root")
    cfg.env.num_envs = load_demo(resolve_path(cfg.style.demo)).num_steps if cfg.style.demo else 1
    torch.manual_seed(cfg.env.seed)
    task = task_class(cfg, device)
    obs, target = demo_pairs(task)
    runner = Runner(RslRlVecEnv(task, to_dict(cfg)), runner_dict(cfg.runner, run_name), device=device)
    runner.task_name = task_name
    actor = runner.alg.get_policy()
    actor.train()
    actor.update_normalization(obs)  # the normaliser fitted on the demo's observations
    optimiser = torch.optim.Adam([p for p in actor.parameters() if p.requires_grad], lr=lr)
    started = time.time()
    for epoch in range(epochs):
        loss = torch.nn.functional.mse_loss(actor(obs), target)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        if (epoch + 1) % max(1, epochs // 10) == 0:
            print(f"[bc] epoch {epoch + 1}/{epochs}: mse {loss.item():.3e}", flush=True)
    actor.eval()
    stamp = datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
    run_dir = new_run_dir(log_root / task_name, f"{stamp}_{run_name}")
    write_config(run_dir / "config.yaml", task_name, device, cfg)
    runner.current_learning_iteration = epochs
    runner.save(str(run_dir / f"model_{epochs}.pt"), infos={"behavioural_cloning": {
        "epochs": epochs, "lr": lr, "final_mse": loss.item(), "pairs": int(target.shape[0])}})
    print(f"[bc] {target.shape[0]} pairs, final mse {loss.item():.3e} in {time.time() - started:.1f} s: {run_dir}")

    # Judged like every other policy: whole episodes of its mean action on worlds of their own.
    if cfg.eval.num_envs > 0:
        evaluator = Evaluator(task_class, cfg, device)
        evaluator.log_dir = run_dir
        evaluator.run(actor, epochs, env_steps=0, train_time_s=time.time() - started)
    return run_dir
