"""Demonstrations from experts trained here (the H1 walker, the Gymnasium humanoid).

Where no expert can be downloaded and an open-loop gait does not keep the
robot up, the expert is a policy of this project's own trainer on a task
with a gait clock of its own (the ``phase_clock`` command, ``commands.phase``). ``main`` plays the
policy's mean action in ``--worlds`` worlds for ``--steps`` control steps from
their resets. The expert must move: no world may fall (or at most a share
``--max_fall_share`` of them), none may diverge, and the mean forward speed of
the worlds that do not fall, over the steps after ``--settle``, must be within
``--speed_tolerance`` of the task's commanded speed (or, for a task with none,
at least the expert's ``min_speed``). Then, in the world that does not fall
whose speed is closest to the target (the fastest, with none), the first
whole gait cycle after ``--settle`` steps that starts at phase 0 of the
expert's clock becomes the demo: per control step, the state the step
started from and the torques applied during it, averaged over the sub-steps
and normalised by the motor limits (torque / gear, in [-1, 1], as the torque
tasks' actions). The expert's task return of that first 1000-step episode,
over the worlds, is recorded with it, the falls' short episodes included.
Nothing is written unless every check passes. An expert's falls rise and
fall over its training, so ``--candidates K`` tries K of the run's
checkpoints in turn, and the first that passes makes the demo: those its
training evaluated first, fewest falls (then highest task return) first,
then the others, newest first (each evaluation has its checkpoint).
"""

from __future__ import annotations

import dataclasses
import datetime
import math
from pathlib import Path

import numpy as np
import torch

from lap_warp.cli_args import check_at_least
from lap_warp.errors import LapWarpError
from lap_warp.learn.evaluation import read_evals, record_falls
from lap_warp.learn.rl import (
    apply_run_networks,
    check_checkpoint_task,
    checkpoint_iteration,
    find_checkpoint,
    load_runner,
    run_checkpoints,
)
from lap_warp.math_utils import quat_to_rpy
from lap_warp.output.rollout import run_rollout, summarize
from lap_warp.paths import resolve_path
from lap_warp.prior.demos import Demonstration, model_checksum, save_demo
from lap_warp.registry import get_task
from lap_warp.sim.core import motor_torque_limits
from robots.expert_cli import expert_main


@dataclasses.dataclass(frozen=True)
class ExpertSpec:
    task: str  # the expert's registered task
    robot: str  # the demo's robot name
    module: str  # the command that records it, for the demo's metadata
    kind: str  # what the demo is, in words
    min_speed: float | None = None  # m/s, for a task with no commanded speed


def add_flags(parser, spec: ExpertSpec) -> None:
    parser.add_argument("--checkpoint", required=True, help=f"{spec.task} checkpoint file, run folder or 'latest'")
    parser.add_argument("--log_root", default="logs")
    parser.add_argument("--device", default="cuda:0")
    parser.add_argument("--worlds", type=int, default=64)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--settle", type=int, default=500, help="control steps before the recorded cycle")
    parser.add_argument("--speed_tolerance", type=float, default=0.1, help="m/s around the target speed")
    parser.add_argument("--candidates", type=int, default=1, metavar="K",
                        help="with a run folder or 'latest': try K of the run's checkpoints and keep the first "
                             "that passes (an expert's falls rise and fall over training): the evaluated ones "
                             "first, fewest falls first, then the others, newest first")
    parser.add_argument("--max_fall_share", type=float, default=0.0, metavar="F",
                        help="share of the worlds that may fall (default 0: none); the demo comes from one that "
                             "does not, and the expert's return counts the falls")


def phase_index(obs_phase: np.ndarray, cycle: int) -> np.ndarray:
    """The clock's step index from the (sin, cos) phase observation."""
    angle = np.arctan2(obs_phase[..., 0], obs_phase[..., 1]) % (2 * math.pi)
    return np.rint(angle / (2 * math.pi) * cycle).astype(int) % cycle


def walk_check(record: dict, settle: int, target: float | None, tolerance: float,
               min_speed: float | None = None, max_fall_share: float = 0.0) -> tuple[np.ndarray, dict]:
    """Per-world speed over the steps after ``settle`` (NaN for a world that fell), and what must
    hold for a demo: at most ``max_fall_share`` of the worlds fall, none diverges, and the mean
    speed of the others is ``target`` +- ``tolerance`` (with no target, at least ``min_speed``)."""
    ended = summarize(record)
    fell = record_falls(record).any(0)
    speed = record["forward_speed"][settle:].mean(0)
    stats = {"worlds": int(speed.size), "fell_worlds": int(fell.sum()),
             **{k: ended[k] for k in ("falls", "diverged", "capacity_resets")},
             "task_return": ended["first_episodes"].get("task_return")}
    if fell.mean() > max_fall_share or fell.all() or stats["diverged"] or stats["capacity_resets"]:
        raise LapWarpError(f"the expert does not walk: {stats['fell_worlds']} of {stats['worlds']} worlds fell "
                           f"(at most {max_fall_share:.0%} may), {stats['diverged']} diverged and "
                           f"{stats['capacity_resets']} capacity-reset worlds in {record['terminated'].shape[0]} steps; "
                           "train it longer")
    speed = np.where(fell, np.nan, speed)
    stats |= {"speed_mean_mps": float(np.nanmean(speed)), "speed_min_mps": float(np.nanmin(speed)),
              "speed_max_mps": float(np.nanmax(speed))}
    if target is not None and abs(stats["speed_mean_mps"] - target) > tolerance:
        raise LapWarpError(f"the expert walks at {stats['speed_mean_mps']:.3f} m/s, not {target} ± {tolerance}")
    if target is None and min_speed is not None and stats["speed_mean_mps"] < min_speed:
        raise LapWarpError(f"the expert moves at {stats['speed_mean_mps']:.3f} m/s, under {min_speed} m/s; "
                           "train it longer")
    return speed, stats


def cut_cycle(record: dict, world: int, start: int, cycle: int, phase_slice: slice) -> slice:
    """The first ``cycle`` steps from ``start`` on that begin at phase 0 in ``world``."""
    phase = phase_index(record["obs"][:, world, phase_slice], cycle)
    for t in range(start, record["done"].shape[0] - cycle + 1):
        if phase[t] == 0 and not record["done"][t : t + cycle, world].any():
            return slice(t, t + cycle)
    raise LapWarpError(f"no whole gait cycle after step {start}: record more --steps")


def candidate_checkpoints(spec: str, log_root: Path, task_name: str, count: int) -> list[Path]:
    """The checkpoint ``spec`` names or, with ``count`` > 1, ``count`` of its run folder's, in the
    order to try them: those with an evaluation in ``eval.jsonl`` by its fall share (then by its
    task return, highest first), then the rest, newest first. A checkpoint file names one: it
    takes ``count`` 1."""
    newest = find_checkpoint(spec, log_root, task_name, finished_only=True)  # an expert is a run that finished
    if count == 1:
        return [newest]
    if spec != "latest" and not Path(spec).is_dir():
        raise LapWarpError("--candidates above 1 needs --checkpoint to be a run folder or 'latest', not a file")
    evals = {e["iteration"]: e for e in read_evals(newest.parent) if "fall_share" in e}

    def order(path: Path) -> tuple:
        it = checkpoint_iteration(path)
        e = evals.get(it)
        return (0, e["fall_share"], -(e.get("task_return") or 0.0), -it) if e else (1, 0.0, 0.0, -it)

    return sorted(run_checkpoints(newest.parent), key=order)[:count]


def main(argv, description: str, spec: ExpertSpec) -> None:
    """The command line of an expert trained here (``python -m <spec.module> --checkpoint ... --out DEMO``)."""
    expert_main(argv, spec.module, description, lambda args, command: record_demo(args, command, spec),
                lambda parser: add_flags(parser, spec))


def task_cycle(cfg, task_name: str) -> int:
    """The control steps of one cycle of the task's own gait clock (its ``phase_clock`` command)."""
    clock = next((c for c in cfg.commands.values() if c.func == "phase_clock"), None)
    if clock is None:
        raise LapWarpError(f"task '{task_name}' has no gait clock of its own (a phase_clock command): "
                           "no cycle to cut a demonstration from")
    return int(clock.params["cycle"])


def record_demo(args, command: str, spec: ExpertSpec) -> None:
    """Play the expert, check that it walks, and write one gait cycle of it to ``args.out``."""
    check_at_least(worlds=(args.worlds, 1), steps=(args.steps, 1), settle=(args.settle, 0),
                   candidates=(args.candidates, 1))
    if not args.speed_tolerance > 0:
        raise LapWarpError(f"--speed_tolerance must be > 0 m/s, got {args.speed_tolerance}")
    if not 0.0 <= args.max_fall_share < 1.0:
        raise LapWarpError(f"--max_fall_share must be in [0, 1), got {args.max_fall_share}")
    entry = get_task(spec.task)
    cfg = entry.make_cfg()
    cfg.env.num_envs, cfg.eval.num_envs = args.worlds, 0
    candidates = candidate_checkpoints(args.checkpoint, Path(args.log_root), spec.task, args.candidates)
    for checkpoint in candidates:
        check_checkpoint_task(checkpoint, spec.task)
    if len(candidates) > 1:
        print(f"[{spec.robot} expert] {len(candidates)} candidates, in this order: "
              f"{', '.join(c.name for c in candidates)}", flush=True)
    apply_run_networks(cfg, candidates[0], [])
    cycle = task_cycle(cfg, spec.task)
    if args.settle + cycle > args.steps:
        raise LapWarpError(f"--steps {args.steps} leave no whole cycle of {cycle} steps after --settle {args.settle}")
    target = cfg.commands["velocity"].params["speed"] if spec.min_speed is None else None
    task = runner = None
    for i, checkpoint in enumerate(candidates):
        if task is None:
            task, runner = load_runner(entry.task_class, cfg, args.device, checkpoint, spec.task)
        else:  # the same run's networks: only the weights change, and every world starts afresh
            runner.load_checkpoint(checkpoint)
            task.reset_all()
        policy = runner.get_inference_policy(args.device)
        record = run_rollout(task, policy, args.steps).arrays({"task": spec.task, "checkpoint": str(checkpoint)})
        try:
            speed, stats = walk_check(record, args.settle, target, args.speed_tolerance, spec.min_speed,
                                      args.max_fall_share)
            break
        except LapWarpError as refused:
            if i + 1 == len(candidates):
                if len(candidates) == 1:
                    raise
                raise LapWarpError(f"none of the {len(candidates)} candidate checkpoints passes; the last, "
                                   f"{checkpoint.name}: {refused}") from None
            print(f"[{spec.robot} expert] {checkpoint.name}: {refused}; trying the next", flush=True)
    world = int(np.nanargmin(np.abs(speed - target))) if target is not None else int(np.nanargmax(speed))
    steps = cut_cycle(record, world, args.settle, cycle, task.obs_policy.slices()["phase"])

    robot = task.robot
    limits = np.asarray(motor_torque_limits(task.sim.mjm, robot.actuator_ids.tolist()))
    qpos, qvel = record["qpos"][steps, world], record["qvel"][steps, world]
    q_ids, d_ids = robot.joint_qpos_ids.cpu().numpy(), robot.joint_dof_ids.cpu().numpy()
    torque = record["torque"][steps, world][:, robot.actuator_ids.cpu().numpy()]
    rpy = quat_to_rpy(torch.as_tensor(qpos[:, 3:7])).numpy()
    demo = Demonstration(
        rate_hz=1.0 / task.control_dt,
        joint_names=tuple(robot.cfg.joint_names),
        qpos=qpos, qvel=qvel,
        joint_pos=qpos[:, q_ids], joint_vel=qvel[:, d_ids],
        trunk_height=qpos[:, 2], trunk_rpy=rpy, base_lin_vel=qvel[:, :3],
        actions=np.clip(torque / limits, -1.0, 1.0),
        metadata={
            "robot": spec.robot,
            "kind": spec.kind,
            "speed_mps": float(record["forward_speed"][steps, world].mean()),
            "command": command,
            "checkpoint": str(checkpoint),
            "world": world, "first_step": steps.start, "gait_cycle_steps": cycle,
            "rollout": stats,
            "expert_return": stats["task_return"],
            "expert_return_episode": f"task return of the first {args.steps}-step episode, mean over the worlds",
            "model_sha256": model_checksum(resolve_path(robot.cfg.model)),
            "date": datetime.datetime.now().isoformat(timespec="seconds"),
        },
    )
    save_demo(args.out, demo)
    print(f"[{spec.robot} expert] {stats['worlds']} worlds x {args.steps} steps, {stats['fell_worlds']} fell; speed "
          f"{stats['speed_mean_mps']:.3f} m/s (worlds {stats['speed_min_mps']:.3f} to {stats['speed_max_mps']:.3f}); "
          f"task return {stats['task_return'] or 0.0:.1f}; demo of world {world}, steps {steps.start} to "
          f"{steps.stop - 1}, {demo.metadata['speed_mps']:.3f} m/s: {args.out}")
