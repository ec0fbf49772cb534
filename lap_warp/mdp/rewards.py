"""Reward terms: each returns [N] for one robot of the task. A config's
``rewards`` names them (a task's own ``@reward_term`` method of the same name
comes first), with weights per step."""

from __future__ import annotations

import re

import torch

from lap_warp.errors import LapWarpError
from lap_warp.math_utils import quat_to_rpy, wrap_to_pi
from lap_warp.mdp.observations import command_term, projected_gravity
from lap_warp.mdp.registry import TermTable

REWARDS = TermTable("reward")
term = REWARDS.term


@term
def planar_velocity_tracking(task, robot, sharpness: float = 5.0) -> torch.Tensor:
    """exp(-sharpness * || v_xy - v_des ||): 1 for the commanded planar velocity exactly."""
    error = torch.linalg.norm(robot.base.lin_vel_w[:, :2] - task.command_vel_w, dim=-1)
    return torch.exp(-sharpness * error)


@term
def alive(task, robot) -> torch.Tensor:
    """1 for every step not ending in a fall."""
    return (~task.terminated).float()


@term
def fell(task, robot) -> torch.Tensor:
    """1 at the step that ends in a fall (a termination term, not the time-out): with a negative weight
    and ``after_clip``, legged_gym's termination penalty."""
    return task.terminated.float()


@term
def torque_l2(task, robot) -> torch.Tensor:
    """Squared norm of the robot's motor commands (use a negative weight)."""
    return task.sim.ctrl[:, robot.actuator_ids].square().sum(-1)


@term
def joint_vel_l2(task, robot) -> torch.Tensor:
    """Squared norm of the joint velocities (use a negative weight)."""
    return robot.joint_vel.square().sum(-1)


def stance_schedule(task, stance_share: float, offsets: tuple[float, ...]) -> torch.Tensor:
    """[N, feet] whether each foot should be on the ground at the task's phase: foot i is
    in stance for the first ``stance_share`` of its cycle, shifted by ``offsets[i]`` cycles."""
    phase = task.phase.float() / task.cycle_length
    legs = torch.stack([(phase + offset) % 1.0 for offset in offsets], -1)
    return legs < stance_share


def foot_contact(robot, force_share: float) -> torch.Tensor:
    """[N, feet] whether each foot bears more than ``force_share`` of the robot's weight."""
    return robot.foot_forces > force_share * robot.weight


def gait_contact(task, robot, stance_share: float, offsets: tuple[float, ...], force_share: float) -> torch.Tensor:
    """[N] share of the feet whose contact is the schedule's (``stance_schedule``; 1: all)."""
    expected = stance_schedule(task, stance_share, offsets)
    return (foot_contact(robot, force_share) == expected).float().mean(-1)


@term
def style(task, robot, scale: float = 1.0) -> torch.Tensor:
    """DeepMimic-style pose imitation: exp(-scale * || q - q_ref[phase] ||) over
    base height, roll / pitch / yaw and the joint angles. The reference
    heading is turned to the commanded direction, so a task with any
    direction imitates the gait, not the demo's heading."""
    ref = task.demo.target_pose(task.phase)
    pose = torch.cat((robot.base.pos_w[:, 2:3], quat_to_rpy(robot.base.quat_w), robot.joint_pos), dim=-1)
    diff = pose - ref
    yaw_error = wrap_to_pi(diff[:, 3] - task.command_dir)
    diff = torch.cat((diff[:, :3], yaw_error[:, None], diff[:, 4:]), dim=-1)
    return torch.exp(-scale * torch.linalg.norm(diff, dim=-1))


def forward_speed(task, robot) -> torch.Tensor:
    """[N] the base's planar velocity along the commanded direction (m/s)."""
    heading = torch.stack((torch.cos(task.command_dir), torch.sin(task.command_dir)), -1)
    return (robot.base.lin_vel_w[:, :2] * heading).sum(-1)


@term
def forward_speed_tracking(task, robot, sharpness: float = 1.0) -> torch.Tensor:
    """exp(-sharpness * (v_forward - v_des)^2), v_forward along the commanded direction."""
    return torch.exp(-sharpness * (forward_speed(task, robot) - task.commands.velocity.speed).square())


@term
def gait_contact_schedule(task, robot, stance_share: float, offsets: tuple[float, ...],
                          force_share: float) -> torch.Tensor:
    """Share of the feet whose contact is the schedule's (``gait_contact``; 1: all)."""
    return gait_contact(task, robot, stance_share, offsets, force_share)


@term
def swing_height_l2(task, robot, height: float, sole_below_body: float, stance_share: float,
                    offsets: tuple[float, ...]) -> torch.Tensor:
    """Squared miss of the swinging soles' ``height`` (m^2; a negative weight): each foot's
    sole ``sole_below_body`` under its body's origin, swinging where the schedule says."""
    swing = ~stance_schedule(task, stance_share, offsets)
    sole = task.sim.xpos_w[:, robot.foot_body_ids, 2] - sole_below_body
    return (swing * (sole - height).square()).sum(-1)


@term
def base_level_exp(task, robot, sharpness: float = 10.0) -> torch.Tensor:
    """exp(-sharpness (roll^2 + pitch^2)) of the base: 1 when level."""
    rpy = quat_to_rpy(robot.base.quat_w)
    return torch.exp(-sharpness * rpy[:, :2].square().sum(-1))


@term
def lateral_motion_l2(task, robot) -> torch.Tensor:
    """Speed across the commanded direction squared plus yaw rate squared (a negative weight)."""
    side = torch.stack((-torch.sin(task.command_dir), torch.cos(task.command_dir)), -1)
    lateral = (robot.base.lin_vel_w[:, :2] * side).sum(-1)
    return lateral.square() + robot.base.ang_vel_b[:, 2].square()


@term
def base_height_l2(task, robot, target: float) -> torch.Tensor:
    """Squared distance of the base from the height ``target`` (m^2; a negative weight)."""
    return (robot.base.pos_w[:, 2] - target).square()


@term
class joint_deviation_l2:  # noqa: N801  (a term: named like the functions)
    """Squared distance of the named joints from the standing pose (a negative weight)."""

    def __init__(self, cfg, task):
        self.ids = None

    def __call__(self, task, robot, joints: tuple[str, ...]) -> torch.Tensor:
        if self.ids is None:  # once: a list index would be copied to the device at every step
            self.ids = torch.tensor([robot.cfg.joint_names.index(j) for j in joints], device=task.device)
        return (robot.joint_pos[:, self.ids] - robot.standing_joint_pos[self.ids]).square().sum(-1)


@term
class action_rate_l2:  # noqa: N801
    """Squared change of the raw action since the last step (a negative weight); 0 at an episode's start."""

    def __init__(self, cfg, task):
        self.last = torch.zeros(task.num_envs, task.num_actions, device=task.device)
        self.task = task

    def __call__(self, task, robot) -> torch.Tensor:
        value = (task.raw_action - self.last).square().sum(-1)
        self.last = task.raw_action.clone()  # cloned: the runner may write its next action into the same buffer
        return value

    def reset(self, mask: torch.Tensor) -> None:
        self.last = self.last.masked_fill(mask[:, None], 0.0)


@term
def healthy(task, robot, healthy_z: tuple[float, float] | None = None) -> torch.Tensor:
    """1 while the base's height is within ``healthy_z`` (m), a benchmark's healthy state; 1 always where it is None."""
    if healthy_z is None:
        return torch.ones(task.num_envs, device=task.device)
    z = robot.base.pos_w[:, 2]
    return ((z >= healthy_z[0]) & (z <= healthy_z[1])).float()


@term
class gym_benchmark:  # noqa: N801
    """A Gymnasium benchmark's reward: forward_weight * forward velocity + healthy_reward
    * (the torso's height within ``healthy_z``, or always where it is None) - ctrl_cost_weight
    * sum(ctrl^2); the velocity is the displacement over the step of the torso, or of the
    whole body's centre of mass (``com``)."""

    def __init__(self, cfg, task):
        self.task = task
        self.x_before = self.velocity = None
        self.com = bool(cfg.params.get("com", False))
        if self.com:  # the centre of mass is read from body kinematics, refreshed after every step and reset
            task.use_body_kinematics()

    def position(self, robot) -> torch.Tensor:
        if self.com:
            return self.task.sim.subtree_com[:, robot.base.body_id, 0]
        return robot.base.pos_w[:, 0]

    def before_step(self) -> None:
        self.x_before = self.position(self.task.robot).clone()

    def __call__(self, task, robot, forward_weight: float, healthy_reward: float, ctrl_cost_weight: float,
                 healthy_z: tuple[float, float] | None = None, com: bool = False) -> torch.Tensor:
        self.velocity = (self.position(robot) - self.x_before) / task.control_dt  # m/s, kept for a reader
        ctrl = task.applied_action.clamp(-1.0, 1.0).square().sum(-1)
        return forward_weight * self.velocity + healthy_reward * healthy(task, robot, healthy_z) - ctrl_cost_weight * ctrl


# ---------------------------------------------------------------- velocity-command terms
def _command(task, name: str) -> torch.Tensor:
    """[N, 3] the body-frame velocity command (vx, vy, wz) of the command term ``name``."""
    return command_term(task, name).command


@term
def track_lin_vel_xy_exp(task, robot, std: float = 0.5, command: str = "velocity") -> torch.Tensor:
    """exp(-|| v_xy,cmd - v_xy,b ||^2 / std^2), body frame: 1 for the commanded planar velocity."""
    error = (_command(task, command)[:, :2] - robot.base.lin_vel_b[:, :2]).square().sum(-1)
    return torch.exp(-error / std**2)


@term
def track_ang_vel_z_exp(task, robot, std: float = 0.5, command: str = "velocity") -> torch.Tensor:
    """exp(-(wz_cmd - wz)^2 / std^2): 1 for the commanded yaw rate."""
    error = (_command(task, command)[:, 2] - robot.base.ang_vel_b[:, 2]).square()
    return torch.exp(-error / std**2)


@term
def lin_vel_z_l2(task, robot) -> torch.Tensor:
    """Squared vertical velocity of the base, body frame ((m/s)^2; a negative weight)."""
    return robot.base.lin_vel_b[:, 2].square()


@term
def ang_vel_xy_l2(task, robot) -> torch.Tensor:
    """Squared roll and pitch rates of the base ((rad/s)^2; a negative weight)."""
    return robot.base.ang_vel_b[:, :2].square().sum(-1)


@term
def flat_orientation_l2(task, robot) -> torch.Tensor:
    """Squared planar part of gravity in the base's frame (a negative weight): 0 when level."""
    return projected_gravity(task, robot)[:, :2].square().sum(-1)


@term
def joint_torques_l2(task, robot) -> torch.Tensor:
    """Squared joint torques of the robot's actuators at the last physics sub-step ((N m)^2; a
    negative weight), whatever the action term (a torque, or a PD law's)."""
    return task.sim.qfrc_actuator[:, robot.joint_dof_ids].square().sum(-1)


@term
class joint_acc_l2:  # noqa: N801  (a term: named like the functions)
    """Squared joint accelerations over the control step, (qd - qd_before) / dt ((rad/s^2)^2;
    a negative weight); 0 at the very first step, before the term has met its robot."""

    def __init__(self, cfg, task):
        self.robot = self.before = None

    def before_step(self) -> None:
        if self.robot is not None:
            self.before = self.robot.joint_vel.clone()  # cloned: the view changes in the step

    def __call__(self, task, robot) -> torch.Tensor:
        self.robot = robot
        if self.before is None:
            return torch.zeros(task.num_envs, device=task.device)
        return ((robot.joint_vel - self.before) / task.control_dt).square().sum(-1)


@term
class feet_air_time:  # noqa: N801
    """legged_gym's air-time reward: at each foot's touch-down, its time in the air minus
    ``threshold`` (s), summed over the feet; only while the planar command exceeds
    ``min_command`` (m/s). A foot touches where its touch sensor reads more than ``force`` (N);
    a contact of the last step counts too (legged_gym's filter of missed contacts)."""

    def __init__(self, cfg, task):
        self.air_time = self.last_contact = None

    def __call__(self, task, robot, threshold: float = 0.5, force: float = 1.0, command: str = "velocity",
                 min_command: float = 0.1) -> torch.Tensor:
        contact = robot.foot_forces > force
        if self.air_time is None:
            self.air_time = torch.zeros_like(contact, dtype=torch.float32)
            self.last_contact = torch.zeros_like(contact)
        touching = contact | self.last_contact
        self.last_contact = contact
        first_contact = (self.air_time > 0.0) & touching
        self.air_time = self.air_time + task.control_dt
        value = ((self.air_time - threshold) * first_contact).sum(-1)
        self.air_time = self.air_time * ~touching
        moving = torch.linalg.norm(_command(task, command)[:, :2], dim=-1) > min_command
        return value * moving

    def reset(self, mask: torch.Tensor) -> None:
        if self.air_time is not None:
            self.air_time = self.air_time.masked_fill(mask[:, None], 0.0)
            self.last_contact = self.last_contact.masked_fill(mask[:, None], False)


@term
class undesired_contacts:  # noqa: N801
    """How many of the robot's named bodies (``bodies``: regular expressions, without the
    robot's prefix) touch the ground, their feet's geoms left out (a negative weight). Read on
    the device from MuJoCo Warp's contact pool of the last physics sub-step: a contact of one
    of their geoms with a geom of the world body (the floor), no host sync. Classic MuJoCo
    in place of the Warp step (``play.py --engine mujoco``) writes its contacts into that pool."""

    def __init__(self, cfg, task):
        self.slots = None

    def _setup(self, task, robot, bodies) -> None:
        import mujoco
        import warp as wp

        mjm, dev = task.sim.mjm, task.device
        patterns = [re.compile(robot.prefix + b) for b in bodies]
        names = [mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_BODY, b) or "" for b in range(mjm.nbody)]
        chosen = [b for b in range(1, mjm.nbody) if any(p.fullmatch(names[b]) for p in patterns)]
        if not chosen:
            raise LapWarpError(f"rewards: undesired_contacts names no body of the model: {list(bodies)}")
        feet = set(robot.foot_geom_ids)
        slot = [chosen.index(int(mjm.geom_bodyid[g])) if int(mjm.geom_bodyid[g]) in chosen and g not in feet
                else -1 for g in range(mjm.ngeom)]
        self.num_slots = len(chosen)
        self.slots = torch.tensor(slot, dtype=torch.long, device=dev)  # [ngeom] body slot of a geom, or -1
        self.ground = torch.tensor(mjm.geom_bodyid == 0, device=dev)  # [ngeom] a geom of the world body
        contact = task.sim.data.contact  # zero-copy views of the pool, allocated once
        self.geom = wp.to_torch(contact.geom)  # [naconmax, 2] int32
        self.worldid = wp.to_torch(contact.worldid)  # [naconmax] int32
        self.index = torch.arange(self.geom.shape[0], device=dev)

    def __call__(self, task, robot, bodies: tuple[str, ...]) -> torch.Tensor:
        if self.slots is None:
            self._setup(task, robot, bodies)
        n = task.num_envs
        active = self.index < task.sim.nacon[0]  # entries past the pool's count are stale
        geom = self.geom.long().clamp(min=0)  # -1 marks a flex, which no robot body is
        slot1, slot2 = self.slots[geom[:, 0]], self.slots[geom[:, 1]]
        slot = torch.where(self.ground[geom[:, 1]], slot1, torch.where(self.ground[geom[:, 0]], slot2, -1))
        hit = active & (slot >= 0)
        at = torch.where(hit, self.worldid.long() * self.num_slots + slot, n * self.num_slots)  # misses: a spare bin
        touched = torch.zeros(n * self.num_slots + 1, device=task.device).index_fill_(0, at, 1.0)
        return touched[:-1].view(n, self.num_slots).sum(-1)
