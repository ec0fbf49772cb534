"""Command terms: what the task asks of the robot, drawn per world.

A command term is a class ``cls(cfg, task, **params)`` (its parameters are
checked against that signature at start-up) with ``resample(mask)``, which
draws new commands for the worlds of ``mask``. The manager resamples every
term at each reset and, where a term's ``resampling_s`` is (low, high),
again after a time drawn uniformly from it, per world.
"""

from __future__ import annotations

import math

import torch

from lap_warp.errors import LapWarpError
from lap_warp.mdp.registry import TermTable

COMMANDS = TermTable("command")
term = COMMANDS.term


@term
class planar_velocity:  # noqa: N801  (a term: named like the functions)
    """A planar velocity of the base, world frame: ``speed`` (m/s) along ``direction``
    (rad), or along a direction drawn from the whole circle (``any_direction``)."""

    def __init__(self, cfg, task, speed: float = 0.0, direction: float = 0.0, any_direction: bool = False):
        self.task, self.speed, self.direction, self.any_direction = task, float(speed), float(direction), any_direction
        self.dir = torch.full((task.num_envs,), self.direction, device=task.device)  # [N] rad
        self.vel_w = torch.zeros(task.num_envs, 2, device=task.device)  # [N, 2] m/s
        self.scale = None  # a curriculum's fraction of the speed (a device scalar), or None: all of it

    def resample(self, mask: torch.Tensor) -> None:
        if self.any_direction:
            drawn = self.task._uniform(self.task.num_envs, math.pi)
            self.dir = torch.where(mask, drawn, self.dir)
        speed = self.speed if self.scale is None else self.speed * self.scale
        self.vel_w = speed * torch.stack((torch.cos(self.dir), torch.sin(self.dir)), -1)


class Countdown:
    """A time per world, drawn uniformly from [low, high] s where asked, counted down by the
    task's control step; ``tick`` says where it has run out."""

    def __init__(self, task, low: float, high: float):
        self.task, self.low, self.high = task, float(low), float(high)
        self.left = torch.zeros(task.num_envs, device=task.device)

    def draw(self, mask: torch.Tensor) -> None:
        t = self.task
        drawn = self.low + (self.high - self.low) * torch.rand(t.num_envs, generator=t.generator, device=t.device)
        self.left = torch.where(mask, drawn, self.left)

    def tick(self) -> torch.Tensor:
        self.left = self.left - self.task.control_dt
        return self.left <= 0.0


class CommandManager:
    """The task's command terms by name; ``velocity`` is the planar-velocity term, if any."""

    def __init__(self, task, terms: dict):
        self.task = task
        self.terms, self._timers = {}, {}
        for name, cfg in terms.items():
            where = f"commands.{name}"
            self.terms[name] = COMMANDS.make(cfg, task, where)
            if cfg.resampling_s is not None:
                low, high = cfg.resampling_s
                if not 0 < low <= high:
                    raise LapWarpError(f"{where}.resampling_s must be [low, high] with 0 < low <= high, got "
                                       f"{list(cfg.resampling_s)}")
                self._timers[name] = Countdown(task, low, high)
        self.velocity = next((t for t in self.terms.values() if isinstance(t, planar_velocity)), None)

    def reset(self, mask: torch.Tensor) -> None:
        for name, command in self.terms.items():
            command.resample(mask)
            if name in self._timers:
                self._timers[name].draw(mask)

    def step(self) -> None:
        """After a control step: the terms whose time is up draw new commands."""
        for name, timer in self._timers.items():
            due = timer.tick()
            self.terms[name].resample(due)
            timer.draw(due)


@term
class phase_clock:  # noqa: N801
    """A gait clock of the task's own where no demonstration sets the phase (an expert's):
    ``cycle`` control steps a cycle, its phase (``task.phase``) drawn uniformly at each reset
    and advanced by one every step. A task with ``style.demo`` takes the demonstration's
    cycle instead, and refuses this term."""

    def __init__(self, cfg, task, cycle: int):
        if isinstance(cycle, bool) or not isinstance(cycle, int) or cycle < 2:
            raise LapWarpError(f"commands: phase_clock's cycle must be an integer >= 2 (control steps), got {cycle!r}")
        if task.demo is not None:
            raise LapWarpError("commands: a phase_clock with style.demo: the demonstration's cycle drives the phase")
        self.task, self.cycle = task, cycle

    def resample(self, mask: torch.Tensor) -> None:
        t = self.task
        drawn = torch.randint(0, self.cycle, (t.num_envs,), generator=t.generator, device=t.device)
        t.phase = torch.where(mask, drawn, t.phase)
