"""What a run leaves: ``rollout.npz`` and ``summary.json`` in play.py's form, and the velocity
figures (tracking RMS, mechanical power, cost of transport) where the policy takes a command."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import mujoco
import numpy as np

from .terms import TRACKED


def velocity_report(record: dict, names: list[str], commands: np.ndarray, control_dt: float, weight: float,
                    skip_s: float) -> dict | None:
    """The tracking RMS of each command component, the mean power and the cost of transport over
    the steps from ``skip_s`` on (``commands`` [T, C] of each step, ``weight`` m g in N); None where
    the policy takes no velocity command."""
    if not names:
        return None
    first = int(round(skip_s / control_dt))
    vel_b, vel_w, power = (np.asarray(record[k][first:], dtype=np.float64) for k in ("base_vel_b", "base_vel_w", "power"))
    out = {"skip_s": skip_s, "steps_counted": int(power.shape[0]), "track_rms": {}, "power_w": None,
           "cost_of_transport": None}
    if not power.size:
        return out
    cmd = np.asarray(commands[first:], dtype=np.float64)
    for c, name in enumerate(names):
        if name in TRACKED:
            frame, axis = TRACKED[name]
            got = (vel_w if frame == "w" else vel_b)[:, :, axis]
            out["track_rms"][name] = float(np.sqrt(np.mean((got - cmd[:, c, None]) ** 2)))
    out["untracked"] = [n for n in names if n not in TRACKED]
    out["power_w"] = float(power.mean())
    moving = np.zeros(cmd.shape[0], dtype=bool)
    for c, name in enumerate(names):
        if name in TRACKED and TRACKED[name][1] < 2:
            moving |= cmd[:, c] != 0
    distance = float(np.linalg.norm(vel_w[moving], axis=-1).sum()) * control_dt
    if distance > 0:
        out["cost_of_transport"] = float(power[moving].sum()) * control_dt / (weight * distance)
    return out


def write_outputs(dep, record: dict, args, out: Path) -> dict:
    """Both files of a run of ``dep`` (a ``Deployment``) into ``out``, each atomically; returns the summary."""
    m, meta = dep.model, dep.meta
    warnings = record.pop("warnings")
    names = lambda obj, count: np.array([mujoco.mj_id2name(m, obj, i) or "" for i in range(count)])  # noqa: E731
    record |= {"joint_names": np.array(meta["joint_names"]), "body_names": names(mujoco.mjtObj.mjOBJ_BODY, m.nbody),
               "foot_names": np.array([n for r in meta["robots"].values() for n in r["foot_sensors"]]),
               "model_sha256": np.array(meta["model_sha256"]), "control_dt": np.float64(meta["control_dt"]),
               "metadata": np.array(json.dumps({"task": meta.get("task"), "engine": "mujoco",
                                                "runner": "deploy_mujoco", "latency_steps": dep.latency},
                                               sort_keys=True))}
    solver = {"iterations": int(m.opt.iterations), "ls_iterations": int(m.opt.ls_iterations),
              "tolerance": float(m.opt.tolerance), "cone": mujoco.mjtCone(m.opt.cone).name.removeprefix("mjCONE_").lower(),
              "impratio": float(m.opt.impratio)}
    steps, worlds = record["time"].shape
    summary = {"task": meta.get("task"), "num_envs": worlds, "steps": steps, "engine": "mujoco",
               "runner": "deploy_mujoco", "latency_steps": dep.latency,
               "command_schedule": dep.commands.tolist() if meta["command_names"] else None,
               "mujoco": {"steps": steps, "num_envs": worlds,
                          "forward_speed_mean": float(record["forward_speed"].mean()),
                          "solver": solver, "mujoco_warnings": warnings}}
    tops = {r.base.id if r.base.kind == "free" else r.base.root for r in dep.robots.values()}  # robots on one root: once
    mass = sum(float(m.body_subtreemass[b]) for b in tops)
    weight = mass * float(-m.opt.gravity[2])
    commands = np.array([dep.command_at(step) for step in range(steps)])
    summary["velocity"] = velocity_report(record, meta["command_names"], commands, meta["control_dt"], weight,
                                          args.skip_s)
    out.mkdir(parents=True, exist_ok=True)
    for name, write in (("rollout.npz", lambda p: np.savez_compressed(p, **record)),
                        ("summary.json", lambda p: p.write_text(json.dumps(summary, indent=2)))):
        with tempfile.NamedTemporaryFile(dir=out, prefix=f".{name}.", suffix=Path(name).suffix, delete=False) as f:
            tmp = Path(f.name)
        try:
            write(tmp)
            tmp.replace(out / name)
        finally:
            tmp.unlink(missing_ok=True)
    return summary
