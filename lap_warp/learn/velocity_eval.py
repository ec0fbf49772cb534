"""What a roboticist asks of a velocity-command policy, in whole evaluation episodes.

For a task whose command manager has a term with ``hold(command)`` and
``release()`` (``command``: [N, 3] vx, vy, wz in the base frame), the
evaluation also runs, with the policy's mean action and the start states of
the evaluation's seed, three sets of whole episodes on a fixed command grid
(``COMMAND_GRID``, the worlds spread evenly over its 36 commands, each held
for the whole episode):

  nominal     the evaluation worlds without their event terms (no randomisation)
  randomised  the evaluation worlds as configured, event terms kept (absent
              where the task has none: it would repeat the nominal run)
  push        the event terms kept, the task's own ``push_base`` terms replaced
              by a push every ``eval.push_interval_s`` s of ``eval.push_velocity``

Per set: the share of episodes that fell and the share that reached the
time-out (``survival``: no fall, no divergence), each with its 95 % Wilson
interval; the RMS of the forward, lateral and yaw-rate error of the base's body-frame
velocity against the held command (per command, then the root of the mean
over the commands, so that each command weighs the same however many worlds
it has); the mean mechanical power sum_j |tau_j qdot_j| (W); and the cost of
transport E / (m g d) of the worlds with a moving command. A world's steps
count from ``eval.velocity_skip_s`` after its start to the end of its first
episode (the step that ends it excluded: its state is the next episode's
start), so the start transient is not counted.
"""

from __future__ import annotations

import copy
import itertools
import math

import torch

from lap_warp.math_utils import quat_rotate_inverse
from lap_warp.mdp.events import nominal_events
from lap_warp.task_cfg import EventTermCfg

GRID_VX = (-0.5, 0.0, 0.5, 1.0)  # m/s, forward
GRID_VY = (-0.3, 0.0, 0.3)  # m/s, lateral
GRID_WZ = (-0.5, 0.0, 0.5)  # rad/s, yaw rate
COMMAND_GRID = tuple(itertools.product(GRID_VX, GRID_VY, GRID_WZ))  # 36 x (vx, vy, wz)
AXES = ("vx", "vy", "wz")
MODES = ("final", "all", "off")  # eval.velocity: at the last evaluation point, at every one, never
WILSON_Z = 1.959963984540054  # the normal quantile of a two-sided 95 % interval
PUSH_TERM = "push_base"
GRAVITY = 9.81  # m/s^2, of the cost of transport's weight where the model's is not read


# The bar of a velocity policy meant to leave simulation: tracking on the grid (randomisation off) within
# these RMS errors, no fall with randomisation off or on, and this share of episodes surviving the pushes.
READY_TRACK_RMS = {"vx": 0.15, "wz": 0.3}  # m/s forward, rad/s yaw rate
READY_PUSH_SURVIVAL = 0.95


def shortfalls(v: dict) -> list[str]:
    """What keeps the velocity result ``v`` (an evaluation's ``velocity``) from the bar above, in
    words; empty where it meets it."""
    out = []
    rms = (v.get("nominal") or {}).get("track_rms") or {}
    for axis, bar in READY_TRACK_RMS.items():
        if (value := rms.get(axis)) is None or value > bar:
            out.append(f"rms {axis} {'-' if value is None else f'{value:.3f}'} > {bar:g}")
    for name in ("nominal", "randomised"):
        s = v.get(name)
        if s and s.get("episodes") and s.get("fall_share"):
            out.append(f"{round(s['fall_share'] * s['episodes'])} of {s['episodes']} fell ({name})")
    push = v.get("push") or {}
    if (survival := push.get("survival")) is None or survival < READY_PUSH_SURVIVAL:
        out.append(f"push survival {'-' if survival is None else f'{100 * survival:.1f}'} % < "
                   f"{100 * READY_PUSH_SURVIVAL:g} %")
    return out


def held_command_term(task):
    """The first command term of ``task`` that can hold a command (``hold``), or None."""
    return next((t for t in task.commands.terms.values() if callable(getattr(t, "hold", None))), None)


def grid_assignment(num_worlds: int, grid_size: int = len(COMMAND_GRID)) -> torch.Tensor:
    """[N] the grid command of each world: spread evenly, each command on floor or ceil
    (N / size) worlds; fewer worlds than commands take commands spread over the grid."""
    return torch.arange(num_worlds) * grid_size // num_worlds


def grid_commands(num_worlds: int, device) -> tuple[torch.Tensor, torch.Tensor]:
    """([N, 3] the command each world holds, [N] its index in ``COMMAND_GRID``)."""
    index = grid_assignment(num_worlds)
    grid = torch.tensor(COMMAND_GRID, dtype=torch.float32)
    return grid[index].to(device), index.to(device)


def wilson_interval(successes: int, n: int, z: float = WILSON_Z) -> tuple[float, float]:
    """The Wilson score interval of a share ``successes / n`` (95 % by default): it stays in
    [0, 1] and is not empty at 0 or n of n (0 falls of 256: [0, 0.0148])."""
    if n <= 0:
        return float("nan"), float("nan")
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # At 0 or n of n the bound is exact; the formula's rounding would leave it a hair inside.
    return (0.0 if successes == 0 else max(0.0, centre - half)), (1.0 if successes == n else min(1.0, centre + half))


def push_event_cfg(eval_cfg) -> EventTermCfg:
    """The push test's event: every world's base kicked every ``push_interval_s`` s, each
    planar component by up to +- ``push_velocity`` m/s (``push_base``)."""
    every = float(eval_cfg.push_interval_s)
    return EventTermCfg(PUSH_TERM, "interval", (every, every), {"velocity": float(eval_cfg.push_velocity)})


def velocity_cfgs(eval_cfg) -> dict:
    """The task configs of the velocity sets, by name, from the evaluation worlds' config
    (``None``: the set runs on the evaluation worlds themselves; absent: not run)."""
    events = eval_cfg.events
    nominal = copy.deepcopy(eval_cfg)
    nominal.events = nominal_events(events)  # the start state stays
    push = copy.deepcopy(eval_cfg)
    push.events = {k: v for k, v in events.items() if v.func != PUSH_TERM} | {"eval_push": push_event_cfg(eval_cfg.eval)}
    if nominal.events.keys() == events.keys():
        return {"nominal": None, "push": push}
    return {"nominal": nominal, "randomised": None, "push": push}


class VelocityScores:
    """Tracking error, power and distance of each world's first episode, accumulated on the device."""

    def __init__(self, command: torch.Tensor, index: torch.Tensor, skip_steps: int, dt: float,
                 grid_size: int = len(COMMAND_GRID)):
        n, dev = command.shape[0], command.device
        self.command, self.index, self.skip_steps, self.dt, self.grid_size = command, index, skip_steps, dt, grid_size
        self.sq_error = torch.zeros(n, 3, dtype=torch.float64, device=dev)  # sums over the counted steps
        self.steps = torch.zeros(n, dtype=torch.float64, device=dev)
        self.energy = torch.zeros(n, dtype=torch.float64, device=dev)  # sum of |tau qdot| x dt, J
        self.distance = torch.zeros(n, dtype=torch.float64, device=dev)  # sum of |v_xy| x dt, m

    def add(self, step: int, counted: torch.Tensor, vel_b: torch.Tensor, power: torch.Tensor,
            speed: torch.Tensor) -> None:
        """Step ``step`` (from 0) of every world: ``vel_b`` [N, 3] (vx, vy, wz of the base, body
        frame), ``power`` [N] W, ``speed`` [N] planar m/s; only where ``counted`` [N] is true,
        and only once ``skip_steps`` steps have passed."""
        if step + 1 <= self.skip_steps:
            return
        w = counted.double()
        self.sq_error += w[:, None] * (vel_b.double() - self.command.double()) ** 2
        self.steps += w
        self.energy += w * power.double() * self.dt
        self.distance += w * speed.double() * self.dt

    def result(self, weight: float | torch.Tensor) -> dict:
        """RMS per axis (each grid command weighs the same), mean power, cost of transport (over
        the worlds with a moving command; ``weight`` m g in N, one for all or [N] per world), the
        per-command table; one host read."""
        dev, grid = self.steps.device, self.grid_size
        sq = torch.zeros(grid, 3, dtype=torch.float64, device=dev).index_add_(0, self.index, self.sq_error).cpu()
        steps = torch.zeros(grid, dtype=torch.float64, device=dev).index_add_(0, self.index, self.steps).cpu()
        seen = steps > 0
        counted = float(self.steps.sum())
        out = {"counted_steps": int(counted), "commands_seen": int(seen.sum())}
        if not counted:
            return out | {"track_rms": None, "power_w": None, "cost_of_transport": None, "by_command": []}
        mse = sq[seen] / steps[seen, None]
        moving = (self.command[:, :2].abs().sum(1) > 0).double()
        weight = torch.as_tensor(weight, dtype=torch.float64, device=dev)
        energy, work = float((self.energy * moving).sum()), float((weight * self.distance * moving).sum())
        return out | {
            "track_rms": {a: float(v) for a, v in zip(AXES, mse.mean(0).sqrt().tolist())},
            "power_w": float(self.energy.sum()) / (counted * self.dt),
            "cost_of_transport": energy / work if work > 0 else None,
            "by_command": [{"command": list(COMMAND_GRID[c]) if grid == len(COMMAND_GRID) else c,
                            "rms": [round(v, 5) for v in row.sqrt().tolist()]}
                           for c, row in zip(torch.nonzero(seen).flatten().tolist(), mse)],
        }


def joint_power(task) -> torch.Tensor:
    """[N] sum over the robot's joints of |torque x joint velocity| (W) at the end of the step:
    the actuator force averaged over the step's sub-steps where it changes within one (a PD law
    in MuJoCo), else that of the last sub-step, times the gear."""
    sim, robot = task.sim, task.robot
    force = sim.force_mean if sim.track_force else sim.actuator_force
    torque = force[:, robot.actuator_ids] * _gear(task)
    return (torque * robot.joint_vel).abs().sum(-1)


def _gear(task) -> torch.Tensor:
    """[J] the robot's actuators' gears, made once per task (a list index would wait for the physics)."""
    gear = getattr(task, "_eval_gear", None)
    if gear is None:
        ids = task.robot.actuator_ids.tolist()
        gear = torch.tensor(task.sim.mjm.actuator_gear[ids, 0], dtype=torch.float32, device=task.sim.torch_device)
        task._eval_gear = gear
    return gear


def body_velocity(robot) -> torch.Tensor:
    """[N, 3] the base's forward and lateral velocity in its own frame (m/s) and its yaw rate (rad/s)."""
    base = robot.base
    return torch.cat((quat_rotate_inverse(base.quat_w, base.lin_vel_w)[:, :2], base.ang_vel_b[:, 2:3]), -1)


class GridRun:
    """One whole episode per world of ``task``, each world holding its grid command: ``start``,
    then ``lap_warp.learn.evaluation.evaluate`` with ``prepare`` and ``track``, then ``finish``."""

    def __init__(self, task, skip_s: float):
        self.task, self.term = task, held_command_term(task)
        self.command, index = grid_commands(task.num_envs, task.device)
        self.scores = VelocityScores(self.command, index, round(skip_s / task.control_dt), task.control_dt)

    def start(self) -> None:
        self.term.hold(self.command)  # before the reset too, so that no draw replaces the held command

    def prepare(self):
        """After the reset: the command held again (its draws done), and the observation of it."""
        self.term.hold(self.command)
        return self.task.get_observations()

    def track(self, step: int, live: torch.Tensor, done: torch.Tensor) -> None:
        """After step ``step``: a world counts while its first episode runs; the step that ends
        it does not (the state is the next episode's start)."""
        robot = self.task.robot
        self.scores.add(step, live & ~done, body_velocity(robot), joint_power(self.task),
                        robot.base.lin_vel_w[:, :2].norm(dim=-1))

    def release(self) -> None:
        self.term.release()

    def finish(self, base: dict) -> dict:
        """The set's figures from ``evaluate``'s scores ``base`` and the tracked steps."""
        robot = self.task.robot
        weight = robot.world_weights() if robot.weight > 0 else GRAVITY * float(self.task.sim.mjm.body_mass.sum())
        n = base["episodes"]
        fell, survived = (round(base.get(k, 0.0) * n) for k in ("fall_share", "time_out_share"))
        fall_ci, survival_ci = wilson_interval(fell, n), wilson_interval(survived, n)
        return {"episodes": n, "fall_share": base.get("fall_share"), "fall_ci_low": fall_ci[0],
                "fall_ci_high": fall_ci[1], "survival": base.get("time_out_share"), "survival_ci_low": survival_ci[0],
                "survival_ci_high": survival_ci[1], "task_return": base.get("task_return"),
                "time_s": base.get("time_s")} | self.scores.result(weight)


def velocity_line(v: dict) -> str:
    """`` | velocity: rms vx 0.081 vy 0.052 m/s wz 0.120 rad/s | falls 0.0 % [0.0, 1.5] off, 0.4 % [0.1, 2.2] on |
    push 97.3 % [94.5, 98.7] no fall | 41.2 W, CoT 0.52``"""
    def pct(s, key="fall_share", low="fall_ci_low", high="fall_ci_high"):
        return f"{100 * s[key]:.1f} % [{100 * s[low]:.1f}, {100 * s[high]:.1f}]"

    nominal, rand, push = v.get("nominal"), v.get("randomised"), v.get("push")
    parts = []
    if nominal and nominal.get("track_rms"):
        r = nominal["track_rms"]
        parts.append(f"velocity: rms vx {r['vx']:.3f} vy {r['vy']:.3f} m/s wz {r['wz']:.3f} rad/s")
    falls = [f"{pct(s)} {label}" for s, label in ((nominal, "off"), (rand, "on")) if s and s.get("episodes")]
    if falls:
        parts.append("falls " + ", ".join(falls))
    if push and push.get("episodes"):
        parts.append(f"push {pct(push, 'survival', 'survival_ci_low', 'survival_ci_high')} no fall")
    if nominal and nominal.get("power_w") is not None:
        cot = nominal.get("cost_of_transport")
        parts.append(f"{nominal['power_w']:.1f} W" + ("" if cot is None else f", CoT {cot:.2f}"))
    return "".join(f" | {p}" for p in parts)


def scalars(v: dict, prefix: str = "velocity"):
    """(TensorBoard tag, value) of every number of a velocity result (lists left out)."""
    for key, value in v.items():
        tag = f"{prefix}/{key}"
        if isinstance(value, dict):
            yield from scalars(value, tag)
        elif isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
            yield tag, float(value)
