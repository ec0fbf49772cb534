"""Velocity commands from the command line or a schedule file, for play.py and the export.

A policy reads its velocity command through one of two observation terms:

- ``command_velocity``: a planar velocity in the world frame (``vx_w``, ``vy_w``, m/s),
  the paper's tasks' fixed command; no yaw rate;
- ``velocity_command``: a ``body_velocity`` command term's body-frame command (``vx_b``,
  ``vy_b`` m/s, ``wz`` rad/s, the yaw rate), the velocity tasks'; a command given here
  is held through the term's ``hold``, so that it draws no command of its own.

``play.py --command VX VY [YAW]`` holds one command; ``--command_schedule FILE``
changes it over time. The file holds one command a line, ``time_s vx vy [yaw]``,
times ascending from 0, ``#`` starting a comment; the command at control step t
is that of the last line whose time is at most t x control_dt. A yaw rate is
accepted only by a task that has one (VX VY alone: a yaw rate of 0). The same
file drives ``lap_warp/tools/deploy_mujoco``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch

from lap_warp.errors import LapWarpError

VELOCITY_TERM = "command_velocity"  # the observation function that reads the world-frame command
VELOCITY_NAMES = ("vx_w", "vy_w")  # m/s, world frame
BODY_VELOCITY_TERM = "velocity_command"  # the observation function that reads a body_velocity term
BODY_VELOCITY_NAMES = ("vx_b", "vy_b", "wz")  # m/s, m/s, rad/s: body frame


def body_command_term(task):
    """The ``body_velocity`` command term the policy's ``velocity_command`` observation
    reads, or None where it reads none."""
    for _, _, _, cfg in task.obs_policy.terms:
        if cfg.func.split(":")[-1] == BODY_VELOCITY_TERM:
            term = task.commands.terms.get(cfg.params.get("command", "velocity"))
            if term is not None and hasattr(term, "hold"):
                return term
    return None


def command_spec(task) -> tuple[list[str], list[list[float]]]:
    """The task's command: (names, [low, high] of each), as the metadata gives them;
    ([], []) where the policy observes none. A body-frame command's ranges are its
    term's full ones (a curriculum's narrower start not counted)."""
    body = body_command_term(task)
    if body is not None:
        return list(BODY_VELOCITY_NAMES), [[float(lo), float(hi)] for lo, hi in zip(body.low.tolist(),
                                                                                 body.high.tolist())]
    if not task.obs_policy.uses(VELOCITY_TERM):
        return [], []
    c = task.commands.velocity
    if c is None:
        return [], []
    if c.any_direction:  # a speed in a direction drawn from the whole circle
        return list(VELOCITY_NAMES), [[-c.speed, c.speed], [-c.speed, c.speed]]
    vx, vy = c.speed * math.cos(c.direction), c.speed * math.sin(c.direction)
    return list(VELOCITY_NAMES), [[vx, vx], [vy, vy]]


def parse_schedule(text: str, source: str = "the schedule") -> np.ndarray:
    """[K, 1 + C] rows of (time_s, command...) from the text of a schedule file."""
    rows = []
    for number, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        try:
            rows.append([float(v) for v in line.replace(",", " ").split()])
        except ValueError:
            raise LapWarpError(f"{source} line {number}: expected numbers 'time vx vy [yaw]', got '{line}'") from None
    if not rows:
        raise LapWarpError(f"{source} holds no command (lines 'time vx vy [yaw]')")
    widths = {len(r) for r in rows}
    if len(widths) != 1 or widths.pop() not in (3, 4):
        raise LapWarpError(f"{source}: every line needs 'time vx vy' or 'time vx vy yaw', all alike")
    table = np.array(rows, dtype=np.float64)
    if table[0, 0] != 0.0 or np.any(np.diff(table[:, 0]) <= 0) or not np.isfinite(table).all():
        raise LapWarpError(f"{source}: times must start at 0 and rise, every value finite")
    return table


def check_command(values, names: list[str], task_name: str) -> list[float]:
    """The command as the task's names order it; one-line errors for a task without a
    velocity command, or a yaw rate where the task has none."""
    values = [float(v) for v in values]
    if not names:
        raise LapWarpError(f"task {task_name} takes no velocity command (its policy observes none): "
                           "drop --command / --command_schedule")
    if len(values) not in (2, 3) or not all(math.isfinite(v) for v in values):
        raise LapWarpError(f"a velocity command is VX VY [YAW], finite, got {values}")
    if len(values) > len(names):
        if values[len(names):] != [0.0] * (len(values) - len(names)):
            raise LapWarpError(f"task {task_name} takes no yaw-rate command (its command: {' '.join(names)}, "
                               "m/s in the world frame): give VX VY, or a yaw of 0")
        values = values[: len(names)]
    return values + [0.0] * (len(names) - len(values))  # VX VY to a task with a yaw rate: none


class CommandSchedule:
    """The command of each control step from a schedule table ([K, 1 + C]) or one command."""

    def __init__(self, table: np.ndarray, control_dt: float):
        self.times, self.values = table[:, 0], table[:, 1:]
        self.control_dt = control_dt

    @classmethod
    def from_args(cls, args, task, task_name: str) -> CommandSchedule | None:
        """play.py's ``--command`` / ``--command_schedule`` for ``task``, checked; None where neither is given."""
        if args.command is None and args.command_schedule is None:
            return None
        if args.command is not None and args.command_schedule is not None:
            raise LapWarpError("give --command or --command_schedule, not both")
        names, _ = command_spec(task)
        if args.command is not None:
            table = np.array([[0.0, *check_command(args.command, names, task_name)]])
        else:
            path = Path(args.command_schedule)
            if not path.is_file():
                raise LapWarpError(f"--command_schedule {path} is not a file")
            table = parse_schedule(path.read_text(), str(path))
            rows = [check_command(row[1:], names, task_name) for row in table]
            table = np.column_stack((table[:, 0], np.array(rows)))
        return cls(table, task.control_dt)

    def at(self, step: int) -> np.ndarray:
        # A small tolerance so that a line at exactly t x control_dt counts from step t.
        k = int(np.searchsorted(self.times, step * self.control_dt + 1e-9, side="right")) - 1
        return self.values[max(k, 0)]

    def apply(self, task, step: int) -> None:
        """Give every world of ``task`` the command of control step ``step``: the
        commanded velocity the policy and the rewards read (a body-frame command
        held in its term), and its direction."""
        body = body_command_term(task)
        if body is not None:
            body.hold([float(v) for v in self.at(step)])
            return
        vx, vy = (float(v) for v in self.at(step))
        task.command_vel_w = torch.tensor([vx, vy], dtype=torch.float32, device=task.device).expand(
            task.num_envs, 2).clone()
        if vx or vy:  # a standing command keeps the task's heading
            task.command_dir = torch.full((task.num_envs,), math.atan2(vy, vx), device=task.device)
