"""Open-loop feedforward experts of the Gymnasium systems, as the paper made them.

Each joint follows a periodic target held by a PD law at the physics rate;
the torque, divided by the gear and clipped to [-1, 1], is what the motors
get. A system's expert (``robots/<system>/expert.py``) says what the targets
are and searches their parameters; this module runs them in classic MuJoCo
(the same model and step as the task's; deterministic), scores them with the
benchmark's reward, and turns one settled cycle into a demonstration: sample
k holds the state at the start of control step k and the mean of that step's
physics-rate commands. ``bench`` is the system's constants module
(``robots.halfcheetah``, ``robots.ant``).
"""

from __future__ import annotations

import dataclasses
import datetime
import math
from typing import Callable

import mujoco
import numpy as np

from lap_warp.math_utils import quat_to_rpy
from lap_warp.paths import resolve_path
from lap_warp.prior.demos import Demonstration, model_checksum, save_demo
from robots import expert_cli

Targets = Callable[[float], np.ndarray]  # time (s) -> joint targets (rad), in bench.JOINT_NAMES order


def load_model(bench) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(resolve_path(bench.MODEL_XML)))


def healthy(bench, data) -> bool:
    """The benchmark's health: a finite state, and where it has one, the torso height in its range."""
    if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
        return False
    if bench.HEALTHY_Z is None:
        return True
    z = float(data.xpos[data.model.body(bench.TRUNK_BODY).id][2])
    return bench.HEALTHY_Z[0] <= z <= bench.HEALTHY_Z[1]


def rollout(mjm, bench, targets: Targets, kp: np.ndarray, kd: np.ndarray, steps: int,
            record_from: int | None = None) -> dict:
    """Run ``targets`` for up to ``steps`` control steps from the model's pose: the benchmark
    return (an unhealthy state ends the episode), the steps taken, and from ``record_from`` on
    each step's start state and mean command."""
    data = mujoco.MjData(mjm)
    mujoco.mj_forward(mjm, data)
    gear = mjm.actuator_gear[:, 0]
    qadr = [int(mjm.jnt_qposadr[mjm.joint(n).id]) for n in bench.JOINT_NAMES]
    dadr = [int(mjm.jnt_dofadr[mjm.joint(n).id]) for n in bench.JOINT_NAMES]
    dt = bench.TIMESTEP * bench.FRAME_SKIP
    total, record, taken = 0.0, {"qpos": [], "qvel": [], "actions": []}, 0
    for k in range(steps):
        x0 = float(data.qpos[0])
        start = (data.qpos.copy(), data.qvel.copy())
        commands = []
        for _ in range(bench.FRAME_SKIP):
            torque = kp * (targets(data.time) - data.qpos[qadr]) - kd * data.qvel[dadr]
            data.ctrl[:] = np.clip(torque / gear, -1.0, 1.0)
            commands.append(data.ctrl.copy())
            mujoco.mj_step(mjm, data)
        action = np.mean(commands, axis=0)
        taken = k + 1
        alive = healthy(bench, data)
        if not np.isfinite(data.qpos).all():
            return {"return": -math.inf, "steps": taken}
        total += bench.FORWARD_REWARD_WEIGHT * (float(data.qpos[0]) - x0) / dt \
            - bench.CTRL_COST_WEIGHT * float(np.square(action).sum()) + bench.HEALTHY_REWARD * alive
        if record_from is not None and k >= record_from:
            record["qpos"].append(start[0])
            record["qvel"].append(start[1])
            record["actions"].append(action)
        if not alive:
            break
    return {"return": total, "steps": taken, **{k: np.array(v) for k, v in record.items()}}


def pd_gains(mjm, params) -> tuple[np.ndarray, np.ndarray]:
    """(kp, kd) per motor of a gait's ``params``: kp = ``kp_per_gear`` x gear, kd = ``kd_per_kp`` x kp."""
    kp = params.kp_per_gear * mjm.actuator_gear[:, 0]
    return kp, params.kd_per_kp * kp


def episode_return(mjm, bench, targets: Targets, params) -> float:
    """The benchmark return of one episode of the gait from the model's pose (a fall ends it)."""
    return rollout(mjm, bench, targets, *pd_gains(mjm, params), bench.EPISODE_LENGTH)["return"]


def base_state(mjm, bench, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(trunk height [T], trunk roll / pitch / yaw [T, 3], base velocity in the world [T, 3]) of the
    demo's states: a free base's from its joint, the planar cheetah's from rootx / rootz / rooty."""
    if int(mjm.jnt_type[0]) == int(mujoco.mjtJoint.mjJNT_FREE):
        import torch

        rpy = quat_to_rpy(torch.as_tensor(qpos[:, 3:7], dtype=torch.float64)).numpy()
        return qpos[:, 2], rpy, qvel[:, :3]
    zeros = np.zeros(len(qpos))
    height = float(mjm.body(bench.TRUNK_BODY).pos[2]) + qpos[:, 1]  # rootz slides the torso from its model height
    return height, np.stack((zeros, qpos[:, 2], zeros), -1), np.stack((qvel[:, 0], zeros, qvel[:, 1]), -1)


def classic_settings(mjm, bench) -> dict:
    """The physics a demo was recorded with: the model file's options (its checksum is in the
    demo too) at MuJoCo's defaults for the rest, read from the model as it ran."""
    opt = mjm.opt
    return {"engine": "classic MuJoCo", "mujoco": mujoco.__version__, "timestep": float(opt.timestep),
            "frame_skip": bench.FRAME_SKIP, "integrator": mujoco.mjtIntegrator(opt.integrator).name,
            "solver": mujoco.mjtSolver(opt.solver).name, "cone": mujoco.mjtCone(opt.cone).name,
            "iterations": int(opt.iterations), "ls_iterations": int(opt.ls_iterations),
            "tolerance": float(opt.tolerance)}


def make_demo(mjm, bench, targets: Targets, params, cycle: int, settle_cycles: int, expert_return: float,
              metadata: dict) -> Demonstration:
    """One cycle of ``cycle`` control steps of the gait ``params``, recorded after ``settle_cycles``
    cycles, with the expert's own episode return (C7's line)."""
    kp, kd = pd_gains(mjm, params)
    rec = rollout(mjm, bench, targets, kp, kd, (settle_cycles + 1) * cycle, record_from=settle_cycles * cycle)
    if len(rec.get("qpos", [])) != cycle:
        raise ValueError(f"the gait ended (unhealthy) after {rec['steps']} steps, before its recorded cycle")
    qpos, qvel = rec["qpos"], rec["qvel"]
    qadr = [int(mjm.jnt_qposadr[mjm.joint(n).id]) for n in bench.JOINT_NAMES]
    dadr = [int(mjm.jnt_dofadr[mjm.joint(n).id]) for n in bench.JOINT_NAMES]
    height, rpy, lin_vel = base_state(mjm, bench, qpos, qvel)
    return Demonstration(
        rate_hz=1.0 / (bench.TIMESTEP * bench.FRAME_SKIP),
        joint_names=tuple(bench.JOINT_NAMES),
        qpos=qpos, qvel=qvel,
        joint_pos=qpos[:, qadr], joint_vel=qvel[:, dadr],
        trunk_height=height, trunk_rpy=rpy, base_lin_vel=lin_vel,
        actions=np.clip(rec["actions"], -1.0, 1.0),
        metadata=metadata | {
            "robot": bench.MODEL_XML.split("/")[1],
            "params": dataclasses.asdict(params),
            "expert_return": expert_return,
            "expert_return_episode": "benchmark reward summed over a 1000-step episode from the model's pose",
            "kind": "open-loop PD gait, one cycle",
            "speed_mps": float(np.mean(lin_vel[:, 0])),
            "sim": classic_settings(mjm, bench),
            "sampling": "sample k: state at the start of control step k, action = mean of its physics-rate commands",
            "model_sha256": model_checksum(resolve_path(bench.MODEL_XML)),
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        },
    )


def expert_main(argv, module: str, description: str, bench, default_params, episode_return, search,
                make_demo) -> None:
    """The command line of a system's expert (``python -m <module> --out DEMO``): search the
    gait (or take ``default_params`` with ``--no_search``), record its demo with its return."""

    def add_flags(parser) -> None:
        parser.add_argument("--no_search", action="store_true", help="record the default gait, without the search")

    def record(args, command: str) -> None:
        mjm = load_model(bench)
        params, expert_return = ((default_params, episode_return(mjm, default_params)) if args.no_search
                                 else search(mjm, default_params))
        print(f"[expert] gait {dataclasses.asdict(params)}: benchmark return {expert_return:.1f} over "
              f"{bench.EPISODE_LENGTH} steps")
        demo = make_demo(mjm, params, command, expert_return)
        save_demo(args.out, demo)
        print(f"[expert] {demo.num_steps} transitions at {demo.rate_hz:g} Hz, {demo.metadata['speed_mps']:.2f} m/s: "
              f"{args.out}")

    expert_cli.expert_main(argv, module, description, record, add_flags)
