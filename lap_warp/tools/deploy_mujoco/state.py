"""The state an observation term reads: one world's MuJoCo state in float32, the bodies and
robots the metadata names, and the rotations as lap_warp.math_utils rounds them."""

from __future__ import annotations

import math

import mujoco
import numpy as np

F32 = np.float32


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


def yaw_of(q: np.ndarray) -> F32:
    w, x, y, z = q
    return F32(math.atan2(F32(2.0) * (w * z + x * y), F32(1.0) - F32(2.0) * (y * y + z * z)))



# ------------------------------------------------------------------ bodies, robots, one world's state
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

    def __init__(self, d: mujoco.MjData, phase: int, command: np.ndarray, target, last_action=None):
        self.qpos, self.qvel = d.qpos.astype(F32), d.qvel.astype(F32)
        self.xpos, self.xquat = d.xpos.astype(F32), d.xquat.astype(F32)
        self.cvel, self.subtree_com = d.cvel.astype(F32), d.subtree_com.astype(F32)
        self.sensordata = d.sensordata.astype(F32)
        self.phase, self.command, self.target = phase, command, target
        self.data = d  # the world's own MjData, for the terms that cast rays (height_scan)
        self.last_action = last_action  # [A] the policy's raw action of the last step (zero at the start)
