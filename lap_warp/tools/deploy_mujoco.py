"""Run an exported policy in classic MuJoCo from its files alone: policy.onnx and scene.xml.

    python deploy_mujoco.py EXPORT_DIR --steps 1000 --command 0.3 0 --out run/
    python deploy_mujoco.py EXPORT_DIR --command_schedule commands.txt --latency 1
    python deploy_mujoco.py EXPORT_DIR --start EXPORT_DIR/rollout_mujoco.npz --steps 50

This one file imports only numpy, mujoco and onnxruntime (and Python's own
modules): copy it beside an export of ``play.py`` and it runs there. What it
knows of the task comes from the ONNX file's metadata (``metadata_props``,
JSON values, written by lap-warp's export):

  1. scene.xml is loaded and checked against the metadata's ``model_sha256``;
  2. every world starts at the model's default state with the actuated joints at
     ``default_joint_pos`` (or at step 0 of a rollout of the same scene, ``--start``:
     its qpos, qvel, phase and target of each world);
  3. each control step: the "policy" observation is built term by term from MuJoCo's
     state and sensors as ``observation_terms`` says (slices, scales, clips), the
     network maps it to the command, which goes to ``ctrl`` ``latency`` steps later
     (zero before), then ``physics_dt`` sub-steps up to ``control_dt``.
A term it does not know is refused in one line. The velocity command
(``command_names``) is ``--command VX VY [YAW]``, a schedule file (lines
``time_s vx vy [yaw]``, times from 0, ``#`` comments), or the fixed command the
task was trained with. There are no rewards, terminations or resets: one
episode per world. Written into ``--out`` (default EXPORT_DIR/deploy):
``rollout.npz`` and ``summary.json`` in play.py's form (the state, observation,
command, torque, speed and foot force of every step and world). Where the policy
takes a velocity command, the summary's ``velocity`` adds, over the steps from
``--skip_s`` (1 s) on: the RMS error of each commanded component against the
base's velocity after the step, in the frame its name says (``*_w`` world,
``*_b`` body, ``wz`` the yaw rate), the mean mechanical power sum_j |tau_j qdot_j|
(W) and the cost of transport E / (m g d) over the steps with a moving command.
With no terminations here, it has no fall figures.

The solver is MuJoCo's converged default (100 iterations, 50 line-search ones)
unless ``--iterations`` / ``--ls_iterations`` say otherwise, as for
``play.py --engine mujoco``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import tempfile
from pathlib import Path

import mujoco
import numpy as np
import onnxruntime

F32 = np.float32
REQUIRED_KEYS = ("joint_names", "default_joint_pos", "action_type", "control_dt", "physics_dt", "observation_terms",
                 "command_names", "command_ranges", "latency_steps", "model_sha256", "robots", "joined_root",
                 "phase_cycle_steps")


class DeployError(Exception):
    """A mistake in the inputs: printed as one line."""


# ------------------------------------------------------------------ rotations (float32, as lap_warp.math_utils)
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of float32 vectors [3] as torch's CPU kernel rounds it: each component
    fma(a_i, b_j, -(a_j b_i)), the first product exact (in float64), so that the
    observations equal the trainer's to the last bit."""
    a64, b64 = a.astype(np.float64), b.astype(np.float64)
    i, j = [1, 2, 0], [2, 0, 1]
    return (a64[i] * b64[j] - (a[j] * b[i]).astype(np.float64)).astype(F32)


def quat_rotate_inverse(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors v [3] given in the world frame, expressed in the frame of q (w, x, y, z)."""
    w, u = q[:1], q[1:]
    t = F32(2.0) * cross(u, v)
    return v - w * t + cross(u, t)


# A command component by name: (frame, axis) of the base velocity it commands; axis 2 is the yaw rate.
TRACKED = {"vx_w": ("w", 0), "vy_w": ("w", 1), "vx_b": ("b", 0), "vy_b": ("b", 1), "vx": ("b", 0), "vy": ("b", 1),
           "wz": ("b", 2), "wz_b": ("b", 2), "yaw": ("b", 2), "yaw_rate": ("b", 2)}


def yaw_of(q: np.ndarray) -> F32:
    w, x, y, z = q
    return F32(math.atan2(F32(2.0) * (w * z + x * y), F32(1.0) - F32(2.0) * (y * y + z * z)))


# ------------------------------------------------------------------ the state a term reads
class Body:
    """One body's pose and velocity, as lap-warp's BodyView reads them: a free body from its
    joint's qpos / qvel; a body hanging from a moving one from MuJoCo's kinematics."""

    def __init__(self, m: mujoco.MjModel, name: str):
        self.id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        if self.id < 0:
            raise DeployError(f"scene.xml has no body '{name}' that the metadata names")
        joints = range(int(m.body_jntadr[self.id]), int(m.body_jntadr[self.id] + m.body_jntnum[self.id]))
        types = [int(m.jnt_type[j]) for j in joints]
        widths = {int(mujoco.mjtJoint.mjJNT_FREE): (7, 6), int(mujoco.mjtJoint.mjJNT_BALL): (4, 3)}
        self.dof_ids = [int(m.jnt_dofadr[j]) + k for j in joints for k in range(widths.get(int(m.jnt_type[j]), (1, 1))[1])]
        if types == [int(mujoco.mjtJoint.mjJNT_FREE)]:
            self.kind, self.qadr, self.dadr = "free", int(m.jnt_qposadr[joints[0]]), int(m.jnt_dofadr[joints[0]])
        elif types and set(types) == {int(mujoco.mjtJoint.mjJNT_HINGE)} and m.body_parentid[self.id] != 0:
            self.kind, self.root = "hinged", int(m.body_rootid[self.id])
        else:
            raise DeployError(f"body '{name}': neither a free body nor one hinged to a moving body; "
                              "this runner reads no other")

    def pos_w(self, s) -> np.ndarray:
        return s.qpos[self.qadr:self.qadr + 3] if self.kind == "free" else s.xpos[self.id]

    def quat_w(self, s) -> np.ndarray:
        return s.qpos[self.qadr + 3:self.qadr + 7] if self.kind == "free" else s.xquat[self.id]

    def lin_vel_w(self, s) -> np.ndarray:
        if self.kind == "free":
            return s.qvel[self.dadr:self.dadr + 3]
        ang, lin = s.cvel[self.id, :3], s.cvel[self.id, 3:]  # about the root's subtree centre of mass
        return lin + cross(ang, s.xpos[self.id] - s.subtree_com[self.root])

    def ang_vel_b(self, s) -> np.ndarray:
        if self.kind == "free":
            return s.qvel[self.dadr + 3:self.dadr + 6]
        return quat_rotate_inverse(self.quat_w(s), s.cvel[self.id, :3])


class Robot:
    def __init__(self, m: mujoco.MjModel, entry: dict):
        self.base = Body(m, entry["base_body"])
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in entry["joint_names"]]
        if min(ids, default=0) < 0:
            raise DeployError(f"scene.xml lacks joints of {entry['joint_names']}")
        self.joint_qpos = [int(m.jnt_qposadr[j]) for j in ids]
        self.joint_dofs = [int(m.jnt_dofadr[j]) for j in ids]
        self.dof_ids = self.base.dof_ids + self.joint_dofs
        self.standing = np.array(entry["default_joint_pos"], dtype=F32)
        sensors = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, n) for n in entry["foot_sensors"]]
        self.touch = [int(m.sensor_adr[i]) for i in sensors if i >= 0]


class State:
    """One world's state in float32, as the trainer's views hold it."""

    def __init__(self, d: mujoco.MjData, phase: int, command: np.ndarray, target):
        self.qpos, self.qvel = d.qpos.astype(F32), d.qvel.astype(F32)
        self.xpos, self.xquat = d.xpos.astype(F32), d.xquat.astype(F32)
        self.cvel, self.subtree_com = d.cvel.astype(F32), d.subtree_com.astype(F32)
        self.sensordata = d.sensordata.astype(F32)
        self.phase, self.command, self.target = phase, command, target


# ------------------------------------------------------------------ observation terms (lap_warp.mdp.observations)
def base_height(run, robot, s, **_):
    return robot.base.pos_w(s)[2:3]


def base_quat(run, robot, s, **_):
    return robot.base.quat_w(s)


def joint_pos_rel(run, robot, s, **_):
    return s.qpos[robot.joint_qpos] - robot.standing


def dof_vel(run, robot, s, model_order: bool = False, **_):
    return s.qvel[sorted(robot.dof_ids) if model_order else robot.dof_ids]


def joint_vel(run, robot, s, **_):
    return s.qvel[robot.joint_dofs]


def base_lin_vel(run, robot, s, **_):
    return robot.base.lin_vel_w(s)


def base_ang_vel(run, robot, s, **_):
    return robot.base.ang_vel_b(s)


def command_velocity(run, robot, s, **_):
    return s.command[:2]


def phase(run, robot, s, **_):
    if run.phase_table is not None:  # the trainer's own float32 values
        return run.phase_table[s.phase]
    angle = F32(2.0 * math.pi / run.cycle) * F32(s.phase)
    return np.array((math.sin(angle), math.cos(angle)), dtype=F32)


def rod_state(run, robot, s, **_):  # tasks/a1x2_rod.py: the joined root's height, pose and velocities
    root = run.root
    return np.concatenate((root.pos_w(s)[2:3], root.quat_w(s), root.lin_vel_w(s), root.ang_vel_b(s)))


def target_in_rod_frame(run, robot, s, **_):  # tasks/a1x2_rod.py: the target in the root's heading frame
    yaw = yaw_of(run.root.quat_w(s))
    heading = np.array((math.cos(yaw / F32(2)), 0.0, 0.0, math.sin(yaw / F32(2))), dtype=F32)
    delta = np.concatenate((s.target - run.root.pos_w(s)[:2], np.zeros(1, F32)))
    return quat_rotate_inverse(heading, delta)[:2]


TERMS = {f.__name__: f for f in (base_height, base_quat, joint_pos_rel, dof_vel, joint_vel, base_lin_vel,
                                 base_ang_vel, command_velocity, phase, rod_state, target_in_rod_frame)}
# A task's own terms may be named by "module:attr" (the rod's, tasks/a1x2_rod.py).
TERMS |= {f"tasks.a1x2_rod:{f.__name__}": f for f in (rod_state, target_in_rod_frame)}
NEEDS_ROOT = ("rod_state", "target_in_rod_frame", "tasks.a1x2_rod:rod_state", "tasks.a1x2_rod:target_in_rod_frame")


# ------------------------------------------------------------------ the export
def read_export(policy: Path, scene: Path):
    for path in (policy, scene):
        if not path.is_file():
            raise DeployError(f"{path} not found")
    session = onnxruntime.InferenceSession(str(policy), providers=["CPUExecutionProvider"])
    raw = session.get_modelmeta().custom_metadata_map
    missing = [k for k in REQUIRED_KEYS if k not in raw]
    if missing:
        raise DeployError(f"{policy} carries no deployment metadata {missing} (export it with lap-warp's play.py)")
    meta = {k: json.loads(v) for k, v in raw.items()}
    digest = hashlib.sha256(scene.read_bytes()).hexdigest()
    if digest != meta["model_sha256"]:
        raise DeployError(f"{scene} is not the scene {policy} was exported with (sha256 {digest[:12]}..., "
                          f"the metadata's {meta['model_sha256'][:12]}...)")
    unknown = sorted({t["function"] for t in meta["observation_terms"]} - set(TERMS))
    if unknown:
        raise DeployError(f"observation terms {unknown} are unknown to this runner; it reads {sorted(TERMS)}")
    try:
        model = mujoco.MjModel.from_xml_path(str(scene))
    except ValueError as e:
        raise DeployError(f"{scene} does not load: {e}") from None
    return session, meta, model


def read_schedule(path: Path, names: list[str]) -> np.ndarray:
    """[K, 1 + C] (time, command) rows of a schedule file; a yaw rate only where the task has one."""
    if not path.is_file():
        raise DeployError(f"--command_schedule {path} is not a file")
    rows = []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if line:
            try:
                rows.append([float(v) for v in line.replace(",", " ").split()])
            except ValueError:
                raise DeployError(f"{path} line {number}: expected 'time vx vy [yaw]', got '{line}'") from None
    if not rows or len({len(r) for r in rows}) != 1 or len(rows[0]) not in (3, 4):
        raise DeployError(f"{path}: lines 'time vx vy' or 'time vx vy yaw', all alike, at least one")
    table = np.array(rows)
    if table[0, 0] != 0.0 or np.any(np.diff(table[:, 0]) <= 0) or not np.isfinite(table).all():
        raise DeployError(f"{path}: times must start at 0 and rise, every value finite")
    return np.column_stack((table[:, 0], np.array([check_command(r[1:], names) for r in table])))


def check_command(values, names: list[str]) -> list[float]:
    values = [float(v) for v in values]
    if not names:
        raise DeployError("this policy takes no velocity command: drop --command / --command_schedule")
    if len(values) not in (2, 3) or not all(map(math.isfinite, values)):
        raise DeployError(f"a velocity command is VX VY [YAW], finite, got {values}")
    if any(values[len(names):]):
        raise DeployError(f"this policy takes no yaw-rate command (its command: {' '.join(names)}): give VX VY")
    return values[:len(names)]


def command_table(args, meta) -> np.ndarray:
    names, ranges = meta["command_names"], meta["command_ranges"]
    if args.command is not None and args.command_schedule is not None:
        raise DeployError("give --command or --command_schedule, not both")
    if args.command is not None:
        return np.array([[0.0, *check_command(args.command, names)]])
    if args.command_schedule is not None:
        return read_schedule(Path(args.command_schedule), names)
    if not names:
        return np.zeros((1, 1))
    if any(lo != hi for lo, hi in ranges):
        raise DeployError(f"the policy was trained on commands {names} in {ranges}: give --command")
    return np.array([[0.0, *(lo for lo, _ in ranges)]])


# ------------------------------------------------------------------ the runner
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

    def command_at(self, step: int) -> np.ndarray:
        k = int(np.searchsorted(self.commands[:, 0], step * self.meta["control_dt"] + 1e-9, side="right")) - 1
        return self.commands[max(k, 0), 1:]

    def observe(self, k: int, command: np.ndarray) -> np.ndarray:
        s = State(self.datas[k], self.phases[k], command.astype(F32), self.targets[k])
        parts = []
        for fn, robot, t in self.terms:
            value = np.asarray(fn(self, robot, s, **t["params"]), dtype=F32)
            if t["scale"] != 1.0:
                value = value * F32(t["scale"])
            if t["clip"] is not None:
                value = np.clip(value, F32(-t["clip"]), F32(t["clip"]))
            parts.append(value)
        return np.concatenate(parts)

    def run(self, steps: int) -> dict:
        m, n = self.model, len(self.datas)
        gear = m.actuator_gear[:, 0]
        pending = [np.zeros((n, m.nu), dtype=F32)] * self.latency  # commands on their way to the motors
        rec = {k: [] for k in ("time", "qpos", "qvel", "xpos_w", "obs", "command", "torque", "phase", "command_vel_w",
                               "command_dir", "forward_speed", "foot_force", "target_xy", "base_vel_w", "base_vel_b",
                               "power")}
        joint_dofs = m.jnt_dofadr[m.actuator_trnid[:, 0]]  # the dof each actuator drives
        warnings = np.zeros(mujoco.mjtWarning.mjNWARNING.value, dtype=np.int64)
        for step in range(steps):
            command = self.command_at(step)
            vel = np.zeros(2) if command.size < 2 else command[:2]
            direction = math.atan2(vel[1], vel[0]) if vel.any() else 0.0
            obs = np.stack([self.observe(k, command) for k in range(n)])
            heading = np.array((math.cos(direction), math.sin(direction)), dtype=F32)
            states = [State(d, 0, command, None) for d in self.datas]
            rec["time"].append([d.time for d in self.datas])
            rec["qpos"].append([d.qpos.copy() for d in self.datas])
            rec["qvel"].append([d.qvel.copy() for d in self.datas])
            rec["xpos_w"].append([d.xpos.copy() for d in self.datas])
            rec["obs"].append(obs)
            rec["phase"].append(list(self.phases))
            rec["command_vel_w"].append([vel] * n)
            rec["command_dir"].append([direction] * n)
            rec["forward_speed"].append([np.mean([r.base.lin_vel_w(s)[:2] @ heading for r in self.robots.values()])
                                         for s in states])
            rec["foot_force"].append([np.concatenate([s.sensordata[r.touch] for r in self.robots.values()])
                                      for s in states])
            if self.targets[0] is not None:
                rec["target_xy"].append(self.targets)
            out = self.session.run(None, {self.session.get_inputs()[0].name: obs})[0]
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


def write_outputs(dep: Deployment, record: dict, args, out: Path) -> dict:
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


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("export", nargs="?", default=".", help="folder holding policy.onnx and scene.xml (default: .)")
    p.add_argument("--policy", help="the ONNX file (default: EXPORT/policy.onnx)")
    p.add_argument("--scene", help="the model (default: EXPORT/scene.xml)")
    p.add_argument("--steps", type=int, default=1000, help="control steps")
    p.add_argument("--command", type=float, nargs="+", metavar="V", help="velocity command VX VY [YAW]")
    p.add_argument("--command_schedule", metavar="FILE", help="lines 'time_s vx vy [yaw]', times from 0")
    p.add_argument("--start", metavar="ROLLOUT", help="start every world at step 0 of this rollout.npz")
    p.add_argument("--target", type=float, nargs=2, metavar=("X", "Y"), help="a target on the floor (m, world)")
    p.add_argument("--latency", type=int, help="control steps between a command and the motors "
                                               "(default: the low end of the trained range)")
    p.add_argument("--iterations", type=int, help="solver iterations (default: MuJoCo's, 100)")
    p.add_argument("--ls_iterations", type=int, help="line-search iterations (default: MuJoCo's, 50)")
    p.add_argument("--skip_s", type=float, default=1.0, help="s of the start left out of the velocity figures")
    p.add_argument("--out", help="output folder (default: EXPORT/deploy)")
    p.add_argument("--overwrite", action="store_true", help="replace the files of an earlier run in --out")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        if args.steps < 1:
            raise DeployError(f"--steps must be >= 1, got {args.steps}")
        if not args.skip_s >= 0:
            raise DeployError(f"--skip_s must be >= 0, got {args.skip_s}")
        out = Path(args.out or Path(args.export) / "deploy")
        if out.exists() and (not out.is_dir() or (any(out.iterdir()) and not args.overwrite)):
            raise DeployError(f"--out {out} exists and is not an empty folder; pass --overwrite or choose another")
        dep = Deployment(args)
        print(f"[deploy] {dep.meta.get('task')}: {len(dep.datas)} world(s), {args.steps} steps, latency "
              f"{dep.latency}, solver {dep.model.opt.iterations} / {dep.model.opt.ls_iterations}")
        summary = write_outputs(dep, dep.run(args.steps), args, out)
    except DeployError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: nothing written", file=sys.stderr)
        return 130
    v = summary["velocity"]
    figures = ""
    if v and v["power_w"] is not None:
        rms = " ".join(f"{k} {x:.3f}" for k, x in v["track_rms"].items())
        cot = "" if v["cost_of_transport"] is None else f", CoT {v['cost_of_transport']:.2f}"
        figures = f"; tracking rms {rms}; {v['power_w']:.1f} W{cot}"
    print(f"[deploy] forward speed {summary['mujoco']['forward_speed_mean']:.3f} m/s{figures}; wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
