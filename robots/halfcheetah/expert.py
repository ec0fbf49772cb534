"""The half-cheetah's expert, as the paper made it: an open-loop feedforward controller.

Each joint follows ``amplitude * sin(2 pi f t + phase)`` (rad, about the
model's pose), held by a PD law at the physics rate (100 Hz) whose torque,
divided by the gear and clipped to [-1, 1], is what the motors get. A
deterministic search over the amplitudes, the phases of the shins and feet
and the back / front offset keeps the gait with the highest benchmark return
over a 1000-step episode from the model's pose (no start noise). One cycle
of f = 4 Hz is 5 control steps at 20 Hz, the paper's 5 transitions.

Recorded after the gait has settled: sample k holds the state at the start
of control step k and the mean of the 5 physics-rate commands of that step.
The expert's own benchmark return (1000 steps) is stored with the demo: C7
is measured against it. Classic MuJoCo on the CPU runs the search (the same
model and step as the task's; deterministic).

    python -m robots.halfcheetah.expert --out robots/halfcheetah/run_demo.npz
"""

from __future__ import annotations

import argparse
import datetime
import math
import shlex
import sys
from dataclasses import asdict, dataclass, replace

import mujoco
import numpy as np

from lap_warp.errors import LapWarpError
from lap_warp.learn.demos import Demonstration, model_checksum, save_demo
from lap_warp.paths import resolve_path
from robots import halfcheetah as hc

FREQ_HZ = 4.0  # one cycle: 5 control steps of 0.05 s
SETTLE_CYCLES = 8  # cycles run before the recorded one


@dataclass(frozen=True)
class GaitParams:
    thigh_amp: float = 0.5  # rad
    shin_amp: float = 0.5
    foot_amp: float = 0.3
    shin_phase: float = math.pi / 2  # ahead of the thigh (rad)
    foot_phase: float = math.pi
    front_offset: float = math.pi  # the front leg's phase behind the back leg's
    kp_per_gear: float = 1.0  # kp = this x gear (N m / rad): a 1 rad error saturates the motor
    kd_per_kp: float = 0.05  # s


def targets(p: GaitParams, t: float) -> np.ndarray:
    """Joint targets (bthigh, bshin, bfoot, fthigh, fshin, ffoot) at time ``t`` (s)."""
    w = 2 * math.pi * FREQ_HZ * t
    leg = lambda offset: [p.thigh_amp * math.sin(w + offset), p.shin_amp * math.sin(w + offset + p.shin_phase),  # noqa: E731
                          p.foot_amp * math.sin(w + offset + p.foot_phase)]
    return np.array(leg(0.0) + leg(p.front_offset))


def rollout(mjm, p: GaitParams, steps: int, record_from: int | None = None) -> dict:
    """Run the gait for ``steps`` control steps; the benchmark return, and from
    ``record_from`` on each step's start state and mean command."""
    data = mujoco.MjData(mjm)
    gear = mjm.actuator_gear[:, 0]
    qadr = [int(mjm.jnt_qposadr[mjm.joint(n).id]) for n in hc.JOINT_NAMES]
    dadr = [int(mjm.jnt_dofadr[mjm.joint(n).id]) for n in hc.JOINT_NAMES]
    kp = p.kp_per_gear * gear
    kd = p.kd_per_kp * kp
    total, record = 0.0, {"qpos": [], "qvel": [], "actions": []}
    for k in range(steps):
        x0 = float(data.qpos[0])
        start = (data.qpos.copy(), data.qvel.copy())
        commands = []
        for _ in range(hc.FRAME_SKIP):
            torque = kp * (targets(p, data.time) - data.qpos[qadr]) - kd * data.qvel[dadr]
            data.ctrl[:] = np.clip(torque / gear, -1.0, 1.0)
            commands.append(data.ctrl.copy())
            mujoco.mj_step(mjm, data)
        action = np.mean(commands, axis=0)
        total += (float(data.qpos[0]) - x0) / (hc.TIMESTEP * hc.FRAME_SKIP) * hc.FORWARD_REWARD_WEIGHT \
            - hc.CTRL_COST_WEIGHT * float(np.square(action).sum())
        if record_from is not None and k >= record_from:
            record["qpos"].append(start[0])
            record["qvel"].append(start[1])
            record["actions"].append(action)
        if not np.isfinite(data.qpos).all():
            return {"return": -math.inf}
    return {"return": total, **{k: np.array(v) for k, v in record.items()}}


def search(mjm, base: GaitParams, episode: int = hc.EPISODE_LENGTH) -> tuple[GaitParams, float]:
    """The best gait of a fixed grid around ``base`` by its benchmark return over ``episode`` steps."""
    best, best_return = base, rollout(mjm, base, episode)["return"]
    for amp in (0.3, 0.5, 0.7):
        for shin_phase in (0.0, math.pi / 2, math.pi, 3 * math.pi / 2):
            for front_offset in (math.pi / 2, math.pi, 3 * math.pi / 2):
                for foot_phase in (0.0, math.pi):
                    p = replace(base, thigh_amp=amp, shin_amp=amp, shin_phase=shin_phase,
                                front_offset=front_offset, foot_phase=foot_phase)
                    r = rollout(mjm, p, episode)["return"]
                    if r > best_return:
                        best, best_return = p, r
    return best, best_return


def make_demo(mjm, p: GaitParams, command: str, expert_return: float) -> Demonstration:
    cycle = round(1.0 / (FREQ_HZ * hc.TIMESTEP * hc.FRAME_SKIP))
    settle = SETTLE_CYCLES * cycle
    rec = rollout(mjm, p, settle + cycle, record_from=settle)
    qpos, qvel = rec["qpos"], rec["qvel"]
    qadr = [int(mjm.jnt_qposadr[mjm.joint(n).id]) for n in hc.JOINT_NAMES]
    dadr = [int(mjm.jnt_dofadr[mjm.joint(n).id]) for n in hc.JOINT_NAMES]
    torso_z0 = float(mjm.body(hc.TRUNK_BODY).pos[2])
    zeros = np.zeros(len(qpos))
    return Demonstration(
        rate_hz=1.0 / (hc.TIMESTEP * hc.FRAME_SKIP),
        joint_names=hc.JOINT_NAMES,
        qpos=qpos, qvel=qvel,
        joint_pos=qpos[:, qadr], joint_vel=qvel[:, dadr],
        trunk_height=torso_z0 + qpos[:, 1],  # rootz slides the torso from its model height
        trunk_rpy=np.stack((zeros, qpos[:, 2], zeros), -1),  # rooty: the pitch
        base_lin_vel=np.stack((qvel[:, 0], zeros, qvel[:, 1]), -1),
        actions=np.clip(rec["actions"], -1.0, 1.0),
        metadata={
            "robot": "halfcheetah",
            "kind": "open-loop PD gait, one cycle",
            "command": command,
            "params": asdict(p),
            "freq_hz": FREQ_HZ,
            "expert_return": expert_return,
            "expert_return_episode": "benchmark reward summed over 1000 control steps from the model's pose",
            "speed_mps": float(np.mean(qvel[:, 0])),
            "sim": {"engine": "classic MuJoCo", "timestep": hc.TIMESTEP, "frame_skip": hc.FRAME_SKIP},
            "sampling": "sample k: state at the start of control step k, action = mean of its 5 commands",
            "model_sha256": model_checksum(resolve_path(hc.MODEL_XML)),
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        },
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, help="demo .npz to write")
    parser.add_argument("--no_search", action="store_true", help="record the default gait, without the search")
    args = parser.parse_args(argv)
    if not args.out.endswith(".npz"):
        raise LapWarpError(f"--out {args.out}: a .npz file")
    mjm = mujoco.MjModel.from_xml_path(str(resolve_path(hc.MODEL_XML)))
    params = GaitParams()
    if args.no_search:
        expert_return = rollout(mjm, params, hc.EPISODE_LENGTH)["return"]
    else:
        params, expert_return = search(mjm, params)
    print(f"[expert] gait {asdict(params)}: benchmark return {expert_return:.1f} over {hc.EPISODE_LENGTH} steps")
    demo = make_demo(mjm, params, shlex.join([sys.executable, "-m", "robots.halfcheetah.expert", *sys.argv[1:]]),
                     expert_return)
    save_demo(args.out, demo)
    print(f"[expert] {demo.num_steps} transitions at {demo.rate_hz:g} Hz, {demo.metadata['speed_mps']:.2f} m/s: "
          f"{args.out}")
    return 0


if __name__ == "__main__":
    from lap_warp.cli import run_main

    run_main(main)
