"""What a deployment stack needs to know beside the exported network: its metadata.

Written into ``policy.onnx`` (``metadata_props``) and ``policy.pt`` (extra
files), one entry per key, each value JSON. The keys of the table:

  joint_names          the actuated joints in the order of the command (MuJoCo's actuators),
                       each with its robot's prefix where a scene holds several
  default_joint_pos    the standing pose of those joints (rad)
  action_type          "torque", "latent" (torque through the latent prior) or "position"
  action_scale,        per joint: what the command means, ``offset + scale * command``: the
  action_offset        joint torque in N m (scale: the gear), or the joint target in rad
                       (position; the standing pose and the scale are inside the network)
  torque_limits        per joint, N m (null: unlimited)
  kp, kd               per joint, where MuJoCo holds the command with a PD law (position); else null
  control_dt,          s: one command per control_dt, physics_dt sub-steps
  physics_dt
  observation_terms    per term of the "policy" observation, in order: name, function, slice
                       [start, stop), scale, clip (the term's and the group's, whichever is
                       tighter), noise (uniform, +-; added in training), the robot it reads
                       and the function's parameters; a height scan also its ``layout`` (the
                       points in the base's yaw frame, their order, what a value means)
  command_names,       the velocity command the policy reads, and the range of each (a fixed
  command_ranges       command: low == high); empty where it reads none
  latency_steps        [low, high] control steps of action latency trained with (``action_latency``)
  policy_outputs       the network's outputs in order: the command, then the raw ``action`` (the
                       ``last_action`` term's value); an export without it outputs the command alone
  task, model_sha256,  the task's name, the sha256 of ``scene.xml``, the library's version
  lap_warp_version

and what a runner needs besides to read the terms from MuJoCo's state:

  robots               per robot (the terms' ``robot``): prefix, base body, joint names, standing
                       pose, foot touch sensors
  joined_root          the free body the robots hang from (the rod), or null
  phase_cycle_steps    control steps of one gait cycle (the ``phase`` term)
  phase_features       the ``phase`` term's value [cycle, 2] at each step of the cycle, as the
                       task computes it (float32 sin and cos); null where the policy reads no phase

The observation normaliser, the latent decoder, the residual and the clips
stay inside the network.
"""

from __future__ import annotations

import json
import math

import mujoco
import torch

from lap_warp import __version__
from lap_warp.mdp.height_scan import scan_layout
from lap_warp.mdp.randomization import action_latency
from lap_warp.output.commands import command_spec
from lap_warp.output.export import POLICY_OUTPUTS
from lap_warp.sim.core import motor_torque_limits

TABLE_KEYS = ("joint_names", "default_joint_pos", "action_type", "action_scale", "action_offset", "torque_limits",
              "kp", "kd", "control_dt", "physics_dt", "observation_terms", "command_names", "command_ranges",
              "latency_steps", "policy_outputs", "task", "model_sha256", "lap_warp_version")
CONTEXT_KEYS = ("robots", "joined_root", "phase_cycle_steps", "phase_features")


def _finite_or_none(values) -> list:
    return [float(v) if math.isfinite(v) else None for v in values]


def _per_joint(value, n: int) -> list[float]:
    return [float(v) for v in value] if isinstance(value, (list, tuple)) else [float(value)] * n


def observation_terms(task) -> list[dict]:
    """The "policy" group's terms in order, with where each sits in the vector."""
    group_clip = float(task.cfg.observations.clip)
    slices = task.obs_policy.slices()
    terms = []
    for name, _, robot, cfg in task.obs_policy.terms:
        at = slices[name]
        clip = group_clip if cfg.clip is None else min(float(cfg.clip), group_clip)
        robot_name = next(n for n, r in task.robots.items() if r is robot)
        terms.append({"name": name, "function": cfg.func, "slice": [at.start, at.stop], "scale": float(cfg.scale),
                      "clip": clip, "noise": float(cfg.noise), "robot": robot_name, "params": dict(cfg.params)})
        if cfg.func.split(":")[-1] == "height_scan":
            terms[-1]["layout"] = scan_layout(**cfg.params)
    return terms


def action_metadata(task) -> dict:
    """The command's joints, their standing pose, what the command means and the motors' limits."""
    mjm = task.sim.mjm
    joints = [mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_JOINT, int(j)) for j in mjm.actuator_trnid[:, 0]]
    standing = [0.0] * mjm.nu
    for robot in task.robots.values():
        for a, q in zip(robot.actuator_ids.tolist(), robot.standing_joint_pos.tolist()):
            standing[a] = float(q)
    kind = task.cfg.actions.type
    position = kind == "position"
    out = {"joint_names": joints, "default_joint_pos": standing,
           "action_type": "position" if position else "latent" if kind == "latent" else "torque",
           "action_scale": [1.0] * mjm.nu if position else [float(g) for g in mjm.actuator_gear[:, 0]],
           "action_offset": [0.0] * mjm.nu,
           "torque_limits": _finite_or_none(motor_torque_limits(mjm, list(range(mjm.nu)))),
           "kp": None, "kd": None}
    if position:  # one gain for every joint, or one per joint in each robot's joint order
        gains = {"kp": [0.0] * mjm.nu, "kd": [0.0] * mjm.nu}
        for robot in task.robots.values():
            for name in gains:
                for a, g in zip(robot.actuator_ids.tolist(), _per_joint(getattr(task.cfg.actions, name),
                                                                       robot.num_joints)):
                    gains[name][a] = g
        out |= gains
    return out


def robots_metadata(task) -> dict:
    return {name: {"prefix": r.prefix, "base_body": r.base.name,
                   "joint_names": [r.prefix + j for j in r.cfg.joint_names],
                   "default_joint_pos": [float(q) for q in r.standing_joint_pos.tolist()],
                   "foot_sensors": [r.prefix + s for s in r.cfg.foot_touch_sensors]}
            for name, r in task.robots.items()}


def phase_features(task) -> list | None:
    """The task's own phase features at every step of its cycle, [cycle, 2]: a runner
    looks them up instead of computing a float32 sine its own way."""
    if not task.obs_policy.uses("phase"):
        return None
    saved = task.phase
    try:
        task.phase = torch.arange(task.cycle_length, device=task.device)
        return task.phase_features().cpu().tolist()
    finally:
        task.phase = saved


def latency_steps(task) -> list[int]:
    """[low, high] of the task's ``action_latency`` event; [0, 0] without one (the command acts at once)."""
    for event in task.events.terms.values():
        if isinstance(event, action_latency):
            return [event.low, event.high]
    return [0, 0]


def deploy_metadata(task, task_name: str, model_sha256: str) -> dict:
    """Every key of the table and of the runner's context, as Python values."""
    names, ranges = command_spec(task)
    meta = action_metadata(task) | {
        "control_dt": float(task.control_dt),
        "physics_dt": float(task.sim.mjm.opt.timestep),
        "observation_terms": observation_terms(task),
        "command_names": names,
        "command_ranges": ranges,
        "latency_steps": latency_steps(task),
        "policy_outputs": list(POLICY_OUTPUTS),
        "task": task_name,
        "model_sha256": model_sha256,
        "lap_warp_version": __version__,
        "robots": robots_metadata(task),
        "joined_root": task.joined_root.name if task.joined_root is not None else None,
        "phase_cycle_steps": int(task.cycle_length),
        "phase_features": phase_features(task),
    }
    return {key: meta[key] for key in TABLE_KEYS + CONTEXT_KEYS}


def encode(meta: dict) -> dict[str, str]:
    """Each value as JSON text (ONNX metadata_props and TorchScript extra files hold strings)."""
    return {key: json.dumps(value, sort_keys=True, allow_nan=False) for key, value in meta.items()}
