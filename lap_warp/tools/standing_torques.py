"""The torques that hold a robot's standing pose, measured in simulation.

    python -m lap_warp.tools.standing_torques --task a1_flat --kp 40 --kd 1 --out robots/a1/standing_torques.json --overwrite

Builds the task with its motors as PD servos toward the standing pose (the
physics-rate PD term), starts one world at the pose without noise, holds it
for ``--seconds`` and averages the applied torque over the second half. The
file holds that torque as a command (torque / the motor's limit, in [-1, 1])
per joint, by name: the bias of the reference-torque baseline
(``actions.type=reference_torque``, ``actions.reference_torques``).
Nothing is written if the robot falls.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shlex
import sys
from pathlib import Path

from lap_warp.cli_args import run_main
from lap_warp.errors import LapWarpError
from lap_warp.files import atomic_path, check_output_file


def measure(task_name: str, kp: float, kd: float, seconds: float, device: str = "cpu") -> dict:
    # Imported here, so that --help and a malformed argument answer at once.
    import torch

    from lap_warp.registry import get_task
    from lap_warp.sim.core import motor_torque_limits
    from lap_warp.task_cfg import start_state_event

    entry = get_task(task_name)
    cfg = entry.make_cfg()
    cfg.env.num_envs, cfg.eval.num_envs = 1, 0
    cfg.style.demo, cfg.monitor = None, ()
    cfg.rewards = {"alive": 1.0}
    cfg.observations.policy = {k: v for k, v in cfg.observations.policy.items() if v.func != "phase"}
    cfg.actions = dataclasses.replace(cfg.actions, type="position", kp=kp, kd=kd, position_scale=1.0)
    # The standing pose without noise, and no randomisation.
    cfg.events = start_state_event(joint_pos_noise=0.0, joint_vel_noise=0.0, height_noise=0.0, rpy_noise=0.0,
                                   yaw_range=0.0, lin_vel_noise=0.0, ang_vel_noise=0.0)
    task = entry.task_class(cfg, device)
    if len(task.robots) != 1:
        raise LapWarpError(f"task {task_name} has {len(task.robots)} robots: measure a one-robot task")
    task.reset_all()
    steps = max(2, round(seconds / task.control_dt))
    hold = torch.zeros(1, task.num_actions, device=task.device)  # targets: the standing pose
    forces = []
    for t in range(steps):
        _, _, done, _ = task.step(hold)
        if bool(done.any()):
            raise LapWarpError(f"the robot falls under the PD hold (kp {kp}, kd {kd}) at step {t}: raise the gains")
        if t >= steps // 2:
            forces.append(task.sim.force_mean[0, task.robot.actuator_ids].clone())
    robot = task.robot
    limits = torch.tensor(motor_torque_limits(task.sim.mjm, robot.actuator_ids.tolist()), device=task.device)
    torque = torch.stack(forces).mean(0)
    return {"task": task_name, "joint_names": list(robot.cfg.joint_names),
            "command": (torque / limits).clamp(-1, 1).tolist(), "torque_nm": torque.tolist(),
            "kp": kp, "kd": kd, "seconds": seconds,
            "base_height_m": float(robot.base.pos_w[0, 2])}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", required=True)
    parser.add_argument("--kp", type=float, required=True)
    parser.add_argument("--kd", type=float, required=True)
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--out", required=True, help="JSON file to write")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    args = parser.parse_args(argv)
    if args.seconds <= 0:
        raise LapWarpError(f"--seconds must be > 0, got {args.seconds}")
    check_output_file(args.out, "--out", args.overwrite)
    result = measure(args.task, args.kp, args.kd, args.seconds, args.device)
    result["command_line"] = " ".join(shlex.quote(a) for a in [sys.executable, "-m", "lap_warp.tools.standing_torques",
                                                                  *(argv if argv is not None else sys.argv[1:])])
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        tmp.write_text(json.dumps(result, indent=2) + "\n")
    print(f"[standing torques] {args.task}: {', '.join(f'{c:+.3f}' for c in result['command'])} "
          f"(torque / limit), base at {result['base_height_m']:.3f} m: {out}")


if __name__ == "__main__":
    run_main(main)
