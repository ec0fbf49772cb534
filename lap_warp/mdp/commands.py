"""Command terms: what the task asks of the robot, drawn per world.

A command term is a class ``cls(cfg, task, **params)`` (its parameters are
checked against that signature at start-up) with ``resample(mask)``, which
draws new commands for the worlds of ``mask``. The manager resamples every
term at each reset and, where a term's ``resampling_s`` is (low, high),
again after a time drawn uniformly from it, per world.
"""

from __future__ import annotations

import inspect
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


class CommandManager:
    """The task's command terms by name; ``velocity`` is the planar-velocity term, if any."""

    def __init__(self, task, terms: dict):
        self.task = task
        self.terms, self._timers = {}, {}
        for name, cfg in terms.items():
            where = f"commands.{name}"
            cls = COMMANDS.lookup(cfg.func, where)
            try:
                inspect.signature(cls).bind(cfg, task, **cfg.params)
            except TypeError as e:
                raise LapWarpError(f"{where}: bad parameters {cfg.params} for command term '{cfg.func}': {e}") from None
            self.terms[name] = cls(cfg, task, **cfg.params)
            if cfg.resampling_s is not None:
                low, high = cfg.resampling_s
                if not 0 < low <= high:
                    raise LapWarpError(f"{where}.resampling_s must be [low, high] with 0 < low <= high, got "
                                       f"{list(cfg.resampling_s)}")
                self._timers[name] = (low, high, torch.zeros(task.num_envs, device=task.device))
        self.velocity = next((t for t in self.terms.values() if isinstance(t, planar_velocity)), None)

    def reset(self, mask: torch.Tensor) -> None:
        for name, command in self.terms.items():
            command.resample(mask)
            if name in self._timers:
                self._draw_time(name, mask)

    def step(self) -> None:
        """After a control step: the terms whose time is up draw new commands."""
        for name, (_, _, left) in self._timers.items():
            left -= self.task.control_dt
            due = left <= 0.0
            self.terms[name].resample(due)
            self._draw_time(name, due)

    def _draw_time(self, name: str, mask: torch.Tensor) -> None:
        low, high, left = self._timers[name]
        drawn = low + (high - low) * torch.rand(self.task.num_envs, generator=self.task.generator,
                                                device=self.task.device)
        left.copy_(torch.where(mask, drawn, left))
