"""The runner: MuJoCo worlds stepped by the exported network, one control step at a time.

Each step: the "policy" observation term by term (``observation_terms``), the network's
command (and raw action, which the ``last_action`` term reads the next step), the command
to ``ctrl`` ``latency`` steps later, then ``control_dt / physics_dt`` sub-steps. The
latency is the trainer's (``lap_warp.mdp.randomization.action_latency``): a world holds
its first command for its first ``latency`` steps.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from .reader import command_table, read_export
from .state import F32, Body, DeployError, Robot, State, quat_rotate_inverse, yaw_of
from .terms import NEEDS_ROOT, TERMS

# Command names of a body-frame command: the world-frame velocity recorded is it turned by the base's yaw.
BODY_FRAME = ("vx_b", "vy_b")


class Deployment:
    def __init__(self, args):
        folder = Path(args.export)
        self.session, self.meta, self.model = read_export(Path(args.policy or folder / "policy.onnx"),
                                                          Path(args.scene or folder / "scene.xml"))
        meta, m = self.meta, self.model
        if args.iterations is not None or args.ls_iterations is not None:
            if min(v for v in (args.iterations, args.ls_iterations) if v is not None) < 1:
                raise DeployError("--iterations and --ls_iterations must be >= 1")
        default = mujoco.MjOption()  # a converged solver, as play.py --engine mujoco
        m.opt.iterations = default.iterations if args.iterations is None else args.iterations
        m.opt.ls_iterations = default.ls_iterations if args.ls_iterations is None else args.ls_iterations
        m.opt.tolerance = default.tolerance
        self.decimation = round(meta["control_dt"] / meta["physics_dt"])
        if abs(m.opt.timestep - meta["physics_dt"]) > 1e-12 or self.decimation < 1:
            raise DeployError(f"scene.xml's timestep {m.opt.timestep} is not the metadata's physics_dt")
        joints = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(j)) for j in m.actuator_trnid[:, 0]]
        if joints != meta["joint_names"]:
            raise DeployError(f"scene.xml's actuators drive {joints}, the metadata's joint_names are "
                              f"{meta['joint_names']}")
        self.robots = {name: Robot(m, entry) for name, entry in meta["robots"].items()}
        self.terms = []
        for t in meta["observation_terms"]:
            if t["robot"] not in self.robots:
                raise DeployError(f"observation term {t['name']} reads robot '{t['robot']}', which the metadata lacks")
            self.terms.append((TERMS[t["function"]], self.robots[t["robot"]], t))
        functions = {t["function"] for t in meta["observation_terms"]}
        self.root = Body(m, meta["joined_root"]) if meta["joined_root"] else None
        if functions & set(NEEDS_ROOT) and self.root is None:
            raise DeployError(f"terms {sorted(functions & set(NEEDS_ROOT))} need the metadata's joined_root")
        self.cycle = max(1, int(meta["phase_cycle_steps"]))
        table = meta.get("phase_features")
        self.phase_table = None if table is None else np.array(table, dtype=F32)
        self.commands = command_table(args, meta)
        lo, hi = meta["latency_steps"]
        self.latency = lo if args.latency is None else args.latency
        if self.latency < 0:
            raise DeployError(f"--latency must be >= 0, got {self.latency}")
        if not lo <= self.latency <= hi:
            print(f"[deploy] note: latency {self.latency} steps lies outside the trained range [{lo}, {hi}]")
        self.datas, self.phases, self.targets = self._start(args, functions)
        self.outputs = [o.name for o in self.session.get_outputs()]
        self.body_frame = meta["command_names"][:2] == list(BODY_FRAME)
        self.heading_base = next(iter(self.robots.values())).base  # the body_velocity term's yaw: the first robot's
        widths = [t["slice"][1] - t["slice"][0] for t in meta["observation_terms"] if t["function"] == "last_action"]
        self.action_width = widths[0] if widths else 0

    def _start(self, args, functions):
        m = self.model
        if args.start:
            path = Path(args.start)
            if not path.is_file():
                raise DeployError(f"--start {path} not found")
            rec = np.load(path)
            qpos, qvel = rec["qpos"][0], rec["qvel"][0]
            if qpos.shape[1] != m.nq or qvel.shape[1] != m.nv:
                raise DeployError(f"{path} holds states of nq={qpos.shape[1]}, scene.xml has nq={m.nq}")
            phases = rec["phase"][0].tolist() if "phase" in rec else [0] * len(qpos)
            targets = rec["target_xy"][0] if "target_xy" in rec else [None] * len(qpos)
        else:
            d = mujoco.MjData(m)
            if m.nkey:
                mujoco.mj_resetDataKeyframe(m, d, 0)
            for robot in self.robots.values():
                d.qpos[robot.joint_qpos] = robot.standing
            qpos, qvel, phases, targets = d.qpos[None].copy(), np.zeros((1, m.nv)), [0], [None]
        if args.target is not None:
            targets = [np.array(args.target, dtype=F32)] * len(qpos)
        if "target_in_rod_frame" in functions and any(t is None for t in targets):
            raise DeployError("the policy observes a target: give --target X Y (m, world frame) or --start")
        datas = []
        for k in range(len(qpos)):
            d = mujoco.MjData(m)
            d.qpos[:], d.qvel[:] = qpos[k], qvel[k]
            mujoco.mj_forward(m, d)
            datas.append(d)
        return datas, [int(p) for p in phases], [None if t is None else np.asarray(t, F32) for t in targets]

    def command_w(self, command: np.ndarray, s: State) -> tuple[np.ndarray, float]:
        """The commanded planar velocity in the world frame and its direction, as the trainer records
        them: a body-frame command turned by the base's yaw (its direction that yaw), else as given."""
        if self.body_frame:
            yaw = yaw_of(self.heading_base.quat_w(s))
            cos, sin = F32(math.cos(yaw)), F32(math.sin(yaw))
            v = command[:2].astype(F32)
            return np.array((cos * v[0] - sin * v[1], sin * v[0] + cos * v[1]), dtype=F32), float(yaw)
        vel = np.zeros(2) if command.size < 2 else command[:2]
        return vel, (math.atan2(vel[1], vel[0]) if vel.any() else 0.0)

    def command_at(self, step: int) -> np.ndarray:
        k = int(np.searchsorted(self.commands[:, 0], step * self.meta["control_dt"] + 1e-9, side="right")) - 1
        return self.commands[max(k, 0), 1:]

    def observe(self, k: int, command: np.ndarray, last_action: np.ndarray | None) -> np.ndarray:
        s = State(self.datas[k], self.phases[k], command.astype(F32), self.targets[k],
                  None if last_action is None else last_action[k])
        parts = []
        for fn, robot, t in self.terms:
            extra = {"layout": t["layout"]} if "layout" in t else {}
            value = np.asarray(fn(self, robot, s, **t["params"], **extra), dtype=F32)
            if t["scale"] != 1.0:
                value = value * F32(t["scale"])
            if t["clip"] is not None:
                value = np.clip(value, F32(-t["clip"]), F32(t["clip"]))
            parts.append(value)
        return np.concatenate(parts)

    def run(self, steps: int) -> dict:
        m, n = self.model, len(self.datas)
        gear = m.actuator_gear[:, 0]
        pending = []  # commands on their way to the motors, oldest first
        last_action = None  # the raw action of the last step, where the network gives one
        rec = {k: [] for k in ("time", "qpos", "qvel", "xpos_w", "obs", "raw_action", "command", "torque", "phase",
                               "command_vel_w", "command_dir", "forward_speed", "foot_force", "target_xy",
                               "base_vel_w", "base_vel_b", "power")}
        joint_dofs = m.jnt_dofadr[m.actuator_trnid[:, 0]]  # the dof each actuator drives
        warnings = np.zeros(mujoco.mjtWarning.mjNWARNING.value, dtype=np.int64)
        for step in range(steps):
            command = self.command_at(step)
            states = [State(d, 0, command, None) for d in self.datas]
            vel, direction = zip(*(self.command_w(command, s) for s in states))
            if step == 0 and self.action_width:  # the trainer's last_action is zero at an episode's start
                last_action = np.zeros((n, self.action_width), dtype=F32)
            obs = np.stack([self.observe(k, command, last_action) for k in range(n)])
            rec["time"].append([d.time for d in self.datas])
            rec["qpos"].append([d.qpos.copy() for d in self.datas])
            rec["qvel"].append([d.qvel.copy() for d in self.datas])
            rec["xpos_w"].append([d.xpos.copy() for d in self.datas])
            rec["obs"].append(obs)
            rec["phase"].append(list(self.phases))
            rec["command_vel_w"].append(vel)
            rec["command_dir"].append(direction)
            rec["forward_speed"].append([np.mean([r.base.lin_vel_w(s)[:2] @ _heading(a) for r in self.robots.values()])
                                         for s, a in zip(states, direction)])
            rec["foot_force"].append([np.concatenate([s.sensordata[r.touch] for r in self.robots.values()])
                                      for s in states])
            if self.targets[0] is not None:
                rec["target_xy"].append(self.targets)
            outs = dict(zip(self.outputs, self.session.run(None, {self.session.get_inputs()[0].name: obs})))
            out = outs[self.outputs[0]]
            if "action" in outs:
                last_action = outs["action"]
                rec["raw_action"].append(last_action)
            if step == 0:  # the trainer's latency: a world holds its first command until its delay has passed
                pending = [out] * self.latency
            pending.append(out)
            ctrl = pending.pop(0)
            force = np.zeros((n, m.nu))
            for k, d in enumerate(self.datas):
                d.ctrl[:] = ctrl[k]
                for _ in range(self.decimation):
                    mujoco.mj_step(m, d)
                    force[k] += d.actuator_force
                mujoco.mj_forward(m, d)  # the derived quantities of the state now, which the terms read
            rec["command"].append(ctrl)
            torque = force / self.decimation * gear
            rec["torque"].append(torque)
            # The velocity reached and the power spent in the step (the robots' mean, and their sum).
            after = [State(d, 0, command, None) for d in self.datas]
            bases = [r.base for r in self.robots.values()]
            rec["base_vel_w"].append([np.mean([b.lin_vel_w(s)[:2] for b in bases], 0) for s in after])
            rec["base_vel_b"].append([np.mean([np.concatenate((quat_rotate_inverse(b.quat_w(s), b.lin_vel_w(s))[:2],
                                                               b.ang_vel_b(s)[2:3])) for b in bases], 0)
                                      for s in after])
            rec["power"].append([float(np.abs(torque[k] * d.qvel[joint_dofs]).sum()) for k, d in enumerate(self.datas)])
            self.phases = [(p + 1) % self.cycle for p in self.phases]
        for d in self.datas:
            warnings += [d.warning[i].number for i in range(len(warnings))]
        out = {k: np.asarray(v, dtype=np.float32) for k, v in rec.items() if v}
        out["phase"] = out["phase"].astype(np.int64)
        out["warnings"] = {mujoco.mjtWarning(i).name.removeprefix("mjWARN_"): int(c) for i, c in enumerate(warnings) if c}
        return out


def _heading(direction: float) -> np.ndarray:
    return np.array((math.cos(direction), math.sin(direction)), dtype=F32)
