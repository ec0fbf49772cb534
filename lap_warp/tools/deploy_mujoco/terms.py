"""The observation terms this runner reads from MuJoCo, as lap_warp.mdp.observations computes
them (float32, in the same order of operations), and what each command component tracks.
A term is called with the runner, its robot, the world's state and the metadata's params
(and, for a height scan, the metadata's ``layout``)."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from .state import F32, DeployError, quat_rotate_inverse, yaw_of

# A command component by name: (frame, axis) of the base velocity it commands; axis 2 is the yaw rate.
TRACKED = {"vx_w": ("w", 0), "vy_w": ("w", 1), "vx_b": ("b", 0), "vy_b": ("b", 1), "vx": ("b", 0), "vy": ("b", 1),
           "wz": ("b", 2), "wz_b": ("b", 2), "yaw": ("b", 2), "yaw_rate": ("b", 2)}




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


def command_velocity(run, robot, s, **_):  # the world-frame command (vx_w, vy_w)
    return s.command[:2]


def velocity_command(run, robot, s, **_):  # a body_velocity term's command (vx_b, vy_b, wz)
    return s.command[:3]


def projected_gravity(run, robot, s, **_):
    """R^T (0, 0, -1): minus the third row of the base's rotation matrix, written out as the trainer does."""
    w, x, y, z = robot.base.quat_w(s)
    two, one = F32(2.0), F32(1.0)
    return -np.array((two * (x * z - w * y), two * (y * z + w * x), one - two * (x * x + y * y)), dtype=F32)


def last_action(run, robot, s, **_):  # the policy's raw action of the last step (the export's "action")
    return s.last_action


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


def height_scan(run, robot, s, layout=None, **_):
    """lap_warp.mdp.height_scan with classic mj_ray: the base's height over the ground at each point
    of the layout's grid (``points_b``, turned by the base's yaw round its position), from rays cast
    straight down from ``start_height`` above the base that see only the terrain's geom group; a
    ray that finds no terrain reads ``miss``."""
    if layout is None:
        raise DeployError("the height_scan term's metadata has no layout (an export of an older lap-warp)")
    pos, yaw = robot.base.pos_w(s).astype(np.float64), float(yaw_of(robot.base.quat_w(s)))
    c, si = math.cos(yaw), math.sin(yaw)
    group = layout.get("geom_group")
    groups = None if group is None else np.array([int(g == group) for g in range(mujoco.mjNGROUP)], dtype=np.uint8)
    start, miss = float(layout["start_height"]), F32(layout["miss"])
    down, hit = np.array((0.0, 0.0, -1.0)), np.zeros(1, dtype=np.int32)
    out = np.empty(len(layout["points_b"]), dtype=F32)
    for k, (px, py) in enumerate(layout["points_b"]):
        point = np.array((pos[0] + c * px - si * py, pos[1] + si * px + c * py, pos[2] + start))
        dist = mujoco.mj_ray(run.model, s.data, point, down, groups, 1, -1, hit)
        out[k] = F32(dist - start) if dist >= 0 else miss
    return out


TERMS = {f.__name__: f for f in (base_height, base_quat, joint_pos_rel, dof_vel, joint_vel, base_lin_vel,
                                 base_ang_vel, command_velocity, velocity_command, projected_gravity, last_action,
                                 phase, rod_state, target_in_rod_frame, height_scan)}
# A task's own terms may be named by "module:attr" (the rod's, tasks/a1x2_rod.py).
TERMS |= {f"tasks.a1x2_rod:{f.__name__}": f for f in (rod_state, target_in_rod_frame)}
NEEDS_ROOT = ("rod_state", "target_in_rod_frame", "tasks.a1x2_rod:rod_state", "tasks.a1x2_rod:target_in_rod_frame")
