"""The H1 demonstration: one gait cycle of the walking expert trained here.

No H1 expert can be downloaded, and an open-loop gait does not keep a
humanoid up, so the expert is a policy of this project's own trainer:

    python train.py --task h1_expert                      # joint targets through PD, gait rewards
    python -m robots.h1.expert --checkpoint logs/h1_expert/<run> --out robots/h1/walk_demo.npz

This plays the expert's mean action in ``--worlds`` worlds for ``--steps``
control steps from their resets. The expert must walk: no world may fall,
and its mean forward speed over the second half must be within
``--speed_tolerance`` of the target. Then, in the world whose speed is
closest to the target, the first whole gait cycle after ``--settle`` steps
that starts at phase 0 of the expert's clock becomes the demo: per control
step (100 Hz) the state the step started from and the torques the PD law
applied during it, averaged over the sub-steps and normalised by the motor
limits (torque / gear, in [-1, 1], as the torque tasks' actions).
Nothing is written unless every check passes.
"""

from __future__ import annotations

import argparse
import datetime
import math
import shlex
import sys
from pathlib import Path

import numpy as np
import torch

import tasks  # noqa: F401  (registers the built-in tasks)
from lap_warp.cli import run_main
from lap_warp.errors import LapWarpError
from lap_warp.learn.demos import Demonstration, model_checksum, save_demo
from lap_warp.learn.rl import apply_run_networks, check_checkpoint_task, find_checkpoint, load_runner
from lap_warp.math_utils import quat_to_rpy
from lap_warp.output.rollout import run_rollout, summarize
from lap_warp.paths import resolve_path
from lap_warp.registry import get_task
from lap_warp.sim.core import motor_torque_limits
from robots import h1

TASK = "h1_expert"


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", required=True, help="h1_expert checkpoint file, run folder or 'latest'")
    parser.add_argument("--log_root", default="logs")
    parser.add_argument("--out", required=True, help="demonstration .npz to write")
    parser.add_argument("--device", default="cuda:0")
    parser.add_argument("--worlds", type=int, default=64)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--settle", type=int, default=500, help="control steps before the recorded cycle")
    parser.add_argument("--speed_tolerance", type=float, default=0.1, help="m/s around the target speed")
    return parser.parse_args(argv)


def phase_index(obs_phase: np.ndarray, cycle: int) -> np.ndarray:
    """The clock's step index from the (sin, cos) phase observation."""
    angle = np.arctan2(obs_phase[..., 0], obs_phase[..., 1]) % (2 * math.pi)
    return np.rint(angle / (2 * math.pi) * cycle).astype(int) % cycle


def walk_check(record: dict, settle: int, target: float, tolerance: float) -> tuple[np.ndarray, dict]:
    """Per-world speed over the steps after ``settle``, and what must hold for a demo."""
    ended = summarize(record)
    speed = record["forward_speed"][settle:].mean(0)
    stats = {"worlds": int(speed.size), **{k: ended[k] for k in ("falls", "diverged", "capacity_resets")},
             "speed_mean_mps": float(speed.mean()), "speed_min_mps": float(speed.min()),
             "speed_max_mps": float(speed.max())}
    if stats["falls"] or stats["diverged"] or stats["capacity_resets"]:
        raise LapWarpError(f"the expert does not walk: {stats['falls']} falls, {stats['diverged']} diverged and "
                           f"{stats['capacity_resets']} capacity-reset worlds in {record['done'].shape[0]} steps; "
                           "train it longer")
    if abs(stats["speed_mean_mps"] - target) > tolerance:
        raise LapWarpError(f"the expert walks at {stats['speed_mean_mps']:.3f} m/s, not {target} ± {tolerance}")
    return speed, stats


def cut_cycle(record: dict, world: int, start: int, cycle: int, phase_slice: slice) -> slice:
    """The first ``cycle`` steps from ``start`` on that begin at phase 0 in ``world``."""
    phase = phase_index(record["obs"][:, world, phase_slice], cycle)
    for t in range(start, record["done"].shape[0] - cycle + 1):
        if phase[t] == 0 and not record["done"][t : t + cycle, world].any():
            return slice(t, t + cycle)
    raise LapWarpError(f"no whole gait cycle after step {start}: record more --steps")


def main(argv=None) -> None:
    args = parse_args(argv)
    for name in ("worlds", "steps"):
        if getattr(args, name) < 1:
            raise LapWarpError(f"--{name} must be >= 1")
    out = Path(args.out)
    if out.suffix != ".npz":
        raise LapWarpError(f"--out must be a .npz file, got {out}")
    entry = get_task(TASK)
    cfg = entry.make_cfg()
    cfg.env.num_envs, cfg.eval.num_envs = args.worlds, 0
    checkpoint = find_checkpoint(args.checkpoint, Path(args.log_root), TASK)
    check_checkpoint_task(checkpoint, TASK)
    apply_run_networks(cfg, checkpoint, [])
    cycle = cfg.env.phase_cycle
    if args.settle + cycle > args.steps:
        raise LapWarpError(f"--steps {args.steps} leave no whole cycle of {cycle} steps after --settle {args.settle}")
    task, runner = load_runner(entry.task_class, cfg, args.device, checkpoint, TASK)
    policy = runner.get_inference_policy(args.device)
    record = run_rollout(task, policy, args.steps).arrays({"task": TASK, "checkpoint": str(checkpoint)})

    speed, stats = walk_check(record, args.settle, cfg.commands.speed, args.speed_tolerance)
    world = int(np.argmin(np.abs(speed - cfg.commands.speed)))
    steps = cut_cycle(record, world, args.settle, cycle, task.obs_policy.slices()["phase"])

    robot = task.robot
    limits = np.asarray(motor_torque_limits(task.sim.mjm, robot.actuator_ids.tolist()))
    qpos, qvel = record["qpos"][steps, world], record["qvel"][steps, world]
    q_ids, d_ids = robot.joint_qpos_ids.cpu().numpy(), robot.joint_dof_ids.cpu().numpy()
    torque = record["torque"][steps, world][:, robot.actuator_ids.cpu().numpy()]
    rpy = quat_to_rpy(torch.as_tensor(qpos[:, 3:7])).numpy()
    demo = Demonstration(
        rate_hz=1.0 / task.control_dt,
        joint_names=tuple(h1.JOINT_NAMES),
        qpos=qpos, qvel=qvel,
        joint_pos=qpos[:, q_ids], joint_vel=qvel[:, d_ids],
        trunk_height=qpos[:, 2], trunk_rpy=rpy, base_lin_vel=qvel[:, :3],
        actions=np.clip(torque / limits, -1.0, 1.0),
        metadata={
            "robot": "h1",
            "kind": "one gait cycle of the h1_expert policy (joint targets through PD), torques normalised",
            "speed_mps": float(record["forward_speed"][steps, world].mean()),
            "command": " ".join(shlex.quote(a) for a in [sys.executable, "-m", "robots.h1.expert", *(argv or sys.argv[1:])]),
            "checkpoint": str(checkpoint),
            "world": world, "first_step": steps.start, "gait_cycle_steps": cycle,
            "rollout": stats,
            "model_sha256": model_checksum(resolve_path(robot.cfg.model)),
            "date": datetime.datetime.now().isoformat(timespec="seconds"),
        },
    )
    save_demo(out, demo)
    print(f"[h1 expert] {stats['worlds']} worlds x {args.steps} steps, no fall; speed {stats['speed_mean_mps']:.3f} m/s "
          f"(worlds {stats['speed_min_mps']:.3f} to {stats['speed_max_mps']:.3f}); demo of world {world}, "
          f"steps {steps.start} to {steps.stop - 1}, {demo.metadata['speed_mps']:.3f} m/s: {out}")


if __name__ == "__main__":
    run_main(main)
