"""Views of the robots and free bodies inside one batched ``Sim``.

A world may hold several robots (two A1s under a rod, built with MjSpec
attach, their names prefixed) and free scene bodies (the rod). A view
resolves its names to ids once, with its prefix, and reads its state from
the Sim's zero-copy torch views; nothing is copied and nothing waits on the
host. Demonstrations and priors name joints without the prefix.

A body's pose and velocity depend on how it is joined to the world:
  free    it carries a free joint (the A1, the H1, the rod): read from its
          qpos / qvel, exact after a physics step;
  planar  it sits on the world through slide joints, then hinge joints, all
          anchored at its origin (the half-cheetah's x, z and pitch): composed
          from those joints' qpos / qvel, exact after a step;
  hinged  it hangs from another moving body through hinges (an A1 trunk under
          the rod): read from the body kinematics, which hold the state the
          last physics sub-step started from until ``Sim.refresh_bodies``
          recomputes them (``BodyView.needs_refresh``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import torch
import warp as wp

from lap_warp.errors import LapWarpError
from lap_warp.math_utils import quat_mul, quat_rotate, quat_rotate_inverse, rpy_to_quat
from lap_warp.sim.core import motor_torque_limits

_FREE, _SLIDE, _HINGE = mujoco.mjtJoint.mjJNT_FREE, mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE


@dataclass
class RobotCfg:
    """Which model and which of its parts the task uses (names, not indices,
    without the prefix a scene gives them)."""

    name: str = "robot"  # the task's key for it (task.robots[name])
    model: str = ""  # MJCF path, relative to the project root or absolute
    joint_names: tuple[str, ...] = ()  # actuated joints, in actuator order
    trunk_body: str = "trunk"
    foot_touch_sensors: tuple[str, ...] = ()
    foot_geoms: tuple[str, ...] = ()  # the geoms whose friction is randomised
    standing_joint_pos: tuple[float, ...] = ()
    standing_height: float = 0.0  # m, of the base when standing (set by the robot's config)
    spawn_pos: tuple[float, float, float] = (0.0, 0.0, 0.0)  # where a scene of several robots puts this one


class BodyView:
    """Pose and velocity [N, ...] of one body of the Sim (world frame ``_w``, body frame ``_b``)."""

    def __init__(self, sim, body: str):
        mjm = sim.mjm
        self.sim = sim
        self.name = body
        self.body_id = b = sim.body_id(body)
        joints = list(range(int(mjm.body_jntadr[b]), int(mjm.body_jntadr[b]) + int(mjm.body_jntnum[b])))
        types = [int(mjm.jnt_type[j]) for j in joints]
        at_world = int(mjm.body_parentid[b]) == 0
        dev = sim.torch_device
        self.qpos_ids = [int(mjm.jnt_qposadr[j]) + k for j in joints for k in range(_qpos_width(mjm.jnt_type[j]))]
        self.dof_ids = [int(mjm.jnt_dofadr[j]) + k for j in joints for k in range(_dof_width(mjm.jnt_type[j]))]
        # The same ids on the device, for indexing in a step: a Python list index is
        # copied to the GPU at every use, and that copy waits for the queued physics.
        self.qpos_index = _index(self.qpos_ids, dev)
        self.dof_index = _index(self.dof_ids, dev)
        if types == [_FREE]:
            self.kind = "free"
            self.qpos_adr, self.dof_adr = int(mjm.jnt_qposadr[joints[0]]), int(mjm.jnt_dofadr[joints[0]])
        elif at_world and types and set(types) <= {_SLIDE, _HINGE}:
            if types != sorted(types, key=lambda t: t != _SLIDE):
                raise LapWarpError(f"body '{body}': a planar base takes its slide joints before its hinges")
            if any(mjm.jnt_pos[j].any() for j in joints):
                raise LapWarpError(f"body '{body}': a planar base's joints must be anchored at the body's origin")
            self.kind = "planar"
            frame = torch.tensor(mjm.body_quat[b], dtype=torch.float32, device=dev)
            axes = torch.tensor(mjm.jnt_axis[joints], dtype=torch.float32, device=dev)
            slides = [i for i, t in enumerate(types) if t == _SLIDE]
            # Slides move along the body's fixed frame; hinges turn it in order, about their local axes.
            self._slide_q = _index([self.qpos_ids[i] for i in slides], dev)
            self._slide_dofs = _index([self.dof_ids[i] for i in slides], dev)
            self._slide_axes_w = quat_rotate(frame.expand(len(slides), 4), axes[slides]) if slides else axes[:0]
            self._hinge_q = [self.qpos_ids[i] for i in range(len(slides), len(types))]
            self._hinge_axes = axes[len(slides):]
            self._pos0 = torch.tensor(mjm.body_pos[b], dtype=torch.float32, device=dev)
            self._quat0 = frame
        elif not at_world and types and set(types) == {_HINGE}:
            self.kind = "hinged"
            self._root = int(mjm.body_rootid[b])
        else:
            raise LapWarpError(f"body '{body}': no free joint, planar joints or hinges to a moving body "
                               "(a fixed body has no base state)")
        self.needs_refresh = self.kind == "hinged"

    # ------------------------------------------------------------------ pose
    @property
    def pos_w(self) -> torch.Tensor:  # [N, 3]
        s = self.sim
        if self.kind == "free":
            return s.qpos[:, self.qpos_adr : self.qpos_adr + 3]
        if self.kind == "planar":
            return self._pos0 + s.qpos[:, self._slide_q] @ self._slide_axes_w
        return s.xpos_w[:, self.body_id]

    @property
    def quat_w(self) -> torch.Tensor:  # [N, 4] (w, x, y, z)
        s = self.sim
        if self.kind == "free":
            return s.qpos[:, self.qpos_adr + 3 : self.qpos_adr + 7]
        if self.kind == "planar":
            quat = self._quat0.expand(s.num_worlds, 4)
            for adr, axis in zip(self._hinge_q, self._hinge_axes):
                quat = quat_mul(quat, _axis_angle(axis, s.qpos[:, adr]))
            return quat
        return s.xquat_w[:, self.body_id]

    # -------------------------------------------------------------- velocity
    @property
    def lin_vel_w(self) -> torch.Tensor:  # [N, 3] of the body's origin
        s = self.sim
        if self.kind == "free":  # a free joint's linear velocity is in the world frame
            return s.qvel[:, self.dof_adr : self.dof_adr + 3]
        if self.kind == "planar":
            return s.qvel[:, self._slide_dofs] @ self._slide_axes_w
        # cvel is (angular, linear) about the subtree's centre of mass of the body's root.
        ang, lin = s.cvel[:, self.body_id, :3], s.cvel[:, self.body_id, 3:]
        return lin + torch.cross(ang, s.xpos_w[:, self.body_id] - s.subtree_com[:, self._root], dim=-1)

    @property
    def ang_vel_w(self) -> torch.Tensor:  # [N, 3]
        if self.kind == "free":  # a free joint's angular velocity is in the body frame
            return quat_rotate(self.quat_w, self.ang_vel_b)
        if self.kind == "planar":
            s = self.sim
            quat = self._quat0.expand(s.num_worlds, 4)
            omega = torch.zeros(s.num_worlds, 3, device=s.torch_device)
            hinge_dofs = self.dof_ids[len(self._slide_q):]
            for adr, dof, axis in zip(self._hinge_q, hinge_dofs, self._hinge_axes):
                omega = omega + quat_rotate(quat, axis.expand(s.num_worlds, 3)) * s.qvel[:, dof : dof + 1]
                quat = quat_mul(quat, _axis_angle(axis, s.qpos[:, adr]))
            return omega
        return self.sim.cvel[:, self.body_id, :3]

    @property
    def ang_vel_b(self) -> torch.Tensor:  # [N, 3]
        if self.kind == "free":
            return self.sim.qvel[:, self.dof_adr + 3 : self.dof_adr + 6]
        return quat_rotate_inverse(self.quat_w, self.ang_vel_w)

    @property
    def lin_vel_b(self) -> torch.Tensor:  # [N, 3]
        return quat_rotate_inverse(self.quat_w, self.lin_vel_w)


class Robot:
    """One robot of the Sim: its base, joints, actuators, sensors and feet, by
    the names of ``cfg`` with ``prefix`` (as MjSpec attach writes them)."""

    def __init__(self, sim, cfg: RobotCfg, prefix: str = ""):
        mjm = sim.mjm
        self.sim, self.cfg, self.prefix = sim, cfg, prefix
        if not cfg.joint_names:
            raise LapWarpError("robot.joint_names is empty: the task must name its actuated joints")
        self.num_joints = len(cfg.joint_names)
        names = [prefix + n for n in cfg.joint_names]
        dev = sim.torch_device
        self.actuator_ids = torch.tensor(actuator_ids(mjm, names), device=dev)
        self.joint_qpos_ids = torch.tensor(sim.joint_qpos_ids(names), device=dev)
        self.joint_dof_ids = torch.tensor(sim.joint_dof_ids(names), device=dev)
        self.base = BodyView(sim, prefix + cfg.trunk_body)
        self.trunk_id = self.base.body_id
        touch = [sim.sensor_slice(prefix + s).start for s in cfg.foot_touch_sensors]
        self.touch_ids = torch.tensor(touch, dtype=torch.long, device=dev)
        self.foot_geom_ids = [sim._id(mujoco.mjtObj.mjOBJ_GEOM, prefix + g, "geom") for g in cfg.foot_geoms]
        self.foot_body_ids = torch.tensor([int(mjm.geom_bodyid[g]) for g in self.foot_geom_ids], device=dev)
        if len(cfg.standing_joint_pos) != self.num_joints:
            raise LapWarpError(f"robot.standing_joint_pos needs {self.num_joints} values, "
                               f"got {len(cfg.standing_joint_pos)}")
        self.standing_joint_pos = torch.tensor(cfg.standing_joint_pos, device=dev)
        self.torque_limit = torch.tensor(motor_torque_limits(mjm, self.actuator_ids.tolist()), device=dev)
        # The weight under the model's own gravity, the scale of the contact forces.
        self.weight = float(mjm.body_subtreemass[self.trunk_id]) * float(-mjm.opt.gravity[2])
        self.qpos_ids = torch.tensor(self.base.qpos_ids + self.joint_qpos_ids.tolist(), device=dev)
        self.dof_ids = torch.tensor(self.base.dof_ids + self.joint_dof_ids.tolist(), device=dev)

    def world_weights(self) -> torch.Tensor:
        """[N] each world's weight of the robot (N) under randomised masses: the subtree mass the
        model holds per world once its masses are (``Sim.recompute_constants``), else ``weight``."""
        subtree = wp.to_torch(self.sim.model.body_subtreemass)[:, self.trunk_id]  # [1] or [N]
        g = float(-self.sim.mjm.opt.gravity[2])
        return (subtree * g).to(torch.float32).expand(self.sim.num_worlds).clone()

    # ------------------------------------------------------------------ state
    @property
    def joint_pos(self) -> torch.Tensor:  # [N, J]
        return self.sim.qpos[:, self.joint_qpos_ids]

    @property
    def joint_vel(self) -> torch.Tensor:  # [N, J]
        return self.sim.qvel[:, self.joint_dof_ids]

    @property
    def foot_forces(self) -> torch.Tensor:  # [N, feet]: normal contact force of each foot (N)
        return self.sim.sensordata[:, self.touch_ids]

    # ----------------------------------------------------------- start states
    def sample_start(self, n: int, uniform, init, default_qpos: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Start coordinates of ``n`` worlds, (qpos [n, len(qpos_ids)], qvel
        [n, len(dof_ids)]): the standing pose plus the noise of ``init``
        (``lap_warp.mdp.start_state``'s parameters, by name), drawn with ``uniform(shape, half_width)``. A free
        base stands at its standing height, its planar position from
        ``default_qpos``; a hinged base's hinges (the body it hangs from is
        placed by ``sample_root_start``) and a planar base's coordinates get
        the ``rpy_noise`` about their defaults, their velocities the
        ``ang_vel_noise``."""
        dev = self.standing_joint_pos.device
        qpos = default_qpos[self.qpos_ids].expand(n, -1).clone()
        qvel = torch.zeros(n, len(self.dof_ids), device=dev)
        b = len(self.base.dof_ids)  # the base's coordinates come first
        if self.base.kind == "free":
            qpos[:, 2] = self.cfg.standing_height + uniform(n, init.height_noise)
            rpy = torch.stack((uniform(n, init.rpy_noise), uniform(n, init.rpy_noise), uniform(n, init.yaw_range)), -1)
            qpos[:, 3:7] = rpy_to_quat(rpy)
        else:
            qpos[:, :b] += uniform((n, b), init.rpy_noise)
        qpos[:, -self.num_joints:] = self.standing_joint_pos + uniform((n, self.num_joints), init.joint_pos_noise)
        if self.base.kind == "free":
            qvel[:, 0:3] = uniform((n, 3), init.lin_vel_noise)
            qvel[:, 3:6] = uniform((n, 3), init.ang_vel_noise)
        else:
            qvel[:, :b] = uniform((n, b), init.ang_vel_noise)
        qvel[:, b:] = uniform((n, self.num_joints), init.joint_vel_noise)
        return qpos, qvel

    # ----------------------------------------------------------------- writes
    def set_ctrl(self, ctrl: torch.Tensor) -> None:
        """This robot's motor commands [N, J], in joint order; the other actuators keep theirs."""
        self.sim.ctrl[:, self.actuator_ids] = ctrl

    def reset(self, mask: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        """Set this robot's coordinates (``qpos_ids`` / ``dof_ids`` order) in the
        worlds of ``mask``, clear its motors there; the rest of each world stays.
        Body poses are recomputed (all worlds, a kinematics pass)."""
        s, m = self.sim, mask[:, None]
        s.qpos[:, self.qpos_ids] = torch.where(m, qpos, s.qpos[:, self.qpos_ids])
        s.qvel[:, self.dof_ids] = torch.where(m, qvel, s.qvel[:, self.dof_ids])
        s.qacc_warmstart[:, self.dof_ids] = torch.where(m, 0.0, s.qacc_warmstart[:, self.dof_ids])
        s.ctrl[:, self.actuator_ids] = torch.where(m, 0.0, s.ctrl[:, self.actuator_ids])
        s.kinematics()


def actuator_ids(mjm: mujoco.MjModel, joint_names) -> list[int]:
    """The actuator of each named joint, in the order of the names."""
    motor_of = {int(mjm.actuator_trnid[a, 0]): a for a in range(mjm.nu)
                if mjm.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT}
    ids = []
    for name in joint_names:
        joint = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_JOINT, name)
        if joint < 0:
            raise LapWarpError(f"model has no joint named '{name}'")
        if joint not in motor_of:
            raise LapWarpError(f"joint '{name}' has no actuator")
        ids.append(motor_of[joint])
    return ids


def joined_root(sim, robots) -> BodyView | None:
    """The free body that hinged robots hang from (the rod), or None where every base is free."""
    roots = {r.base._root for r in robots if r.base.kind == "hinged"}
    if not roots:
        return None
    if len(roots) > 1:
        raise LapWarpError("hinged robots hang from different bodies: a task joins them to one free body")
    view = BodyView(sim, mujoco.mj_id2name(sim.mjm, mujoco.mjtObj.mjOBJ_BODY, roots.pop()))
    if view.kind != "free":
        raise LapWarpError(f"body '{view.name}', which the hinged robots hang from, has no free joint")
    return view


def root_standing_height(sim, root: BodyView, robot: Robot) -> float:
    """The height of ``root`` that puts ``robot``'s trunk at its standing height,
    with every joint at its default (the model's qpos0, hinges level)."""
    data = mujoco.MjData(sim.mjm)
    mujoco.mj_kinematics(sim.mjm, data)
    drop = float(data.xpos[root.body_id, 2] - data.xpos[robot.trunk_id, 2])
    return robot.cfg.standing_height + drop


def sample_root_start(root: BodyView, n: int, uniform, init, height: float,
                      default_qpos: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Start coordinates (qpos [n, 7], qvel [n, 6]) of the free body robots hang
    from: ``height`` with the height noise, the roll / pitch noise and the yaw
    range of ``init`` applied to its model orientation, the velocity noise."""
    qpos = default_qpos[root.qpos_index].expand(n, -1).clone()
    qpos[:, 2] = height + uniform(n, init.height_noise)
    rpy = torch.stack((uniform(n, init.rpy_noise), uniform(n, init.rpy_noise), uniform(n, init.yaw_range)), -1)
    qpos[:, 3:7] = quat_mul(rpy_to_quat(rpy), qpos[:, 3:7])
    qvel = torch.cat((uniform((n, 3), init.lin_vel_noise), uniform((n, 3), init.ang_vel_noise)), -1)
    return qpos, qvel


def _qpos_width(jnt_type) -> int:
    return {_FREE: 7, mujoco.mjtJoint.mjJNT_BALL: 4}.get(int(jnt_type), 1)


def _dof_width(jnt_type) -> int:
    return {_FREE: 6, mujoco.mjtJoint.mjJNT_BALL: 3}.get(int(jnt_type), 1)


def _index(ids: list[int], device) -> torch.Tensor:
    return torch.tensor(ids, dtype=torch.long, device=device)


def _axis_angle(axis: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Unit quaternions [N, 4] of rotations by ``angle`` [N] about the unit ``axis`` [3]."""
    half = 0.5 * angle[:, None]
    return torch.cat((torch.cos(half), torch.sin(half) * axis), dim=-1)
