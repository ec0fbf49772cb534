"""Evaluating the term lists of a ``TaskCfg``: observation groups and terminations."""

from __future__ import annotations

import torch

from lap_warp.errors import LapWarpError
from lap_warp.mdp.observations import OBSERVATIONS
from lap_warp.mdp.terminations import TERMINATIONS


def robot_of(task, name: str, where: str):
    """The task's robot ``name``; '' names a one-robot task's only robot."""
    if not name:
        if len(task.robots) != 1:
            raise LapWarpError(f"{where}: the task has robots {sorted(task.robots)}: name one (robot=...)")
        return next(iter(task.robots.values()))
    if name not in task.robots:
        raise LapWarpError(f"{where}: unknown robot '{name}'; the task's robots: {sorted(task.robots)}")
    return task.robots[name]


class ObservationGroup:
    """Observation terms side by side, in the order of the config, each scaled,
    noised and clipped as its config says (the whole vector's clip is the task's)."""

    def __init__(self, task, name: str, terms: dict):
        self.task, self.name = task, name
        self.terms = []
        for term_name, cfg in terms.items():
            where = f"observations.{name}.{term_name}"
            fn = OBSERVATIONS.resolve(cfg.func, cfg.params, where)
            self.terms.append((term_name, fn, robot_of(task, cfg.robot, where), cfg))

    def compute(self) -> torch.Tensor:
        """[N, dim]; no term: [N, 0]."""
        if not self.terms:
            return torch.zeros(self.task.num_envs, 0, device=self.task.device)
        parts = []
        for _, fn, robot, cfg in self.terms:
            value = fn(self.task, robot)
            if cfg.scale != 1.0:
                value = value * cfg.scale
            if cfg.noise > 0.0 and cfg.noise_type == "gaussian":
                t = self.task
                value = value + cfg.noise * torch.randn(value.shape, generator=t.generator, device=t.device)
            elif cfg.noise > 0.0:
                value = value + self.task._uniform(value.shape, cfg.noise)
            if cfg.clip is not None:
                value = value.clamp(-cfg.clip, cfg.clip)
            parts.append(value)
        return torch.cat(parts, dim=-1)

    def slices(self) -> dict[str, slice]:
        """Where each term sits in the group's vector, by term name (each term evaluated once)."""
        out, at = {}, 0
        for name, fn, robot, _ in self.terms:
            width = fn(self.task, robot).shape[-1]
            out[name], at = slice(at, at + width), at + width
        return out

    def uses(self, func: str) -> bool:
        return any(cfg.func == func for _, _, _, cfg in self.terms)


class Terminations:
    """The episode ends in a fall where any term is true; a term with ``time_out``
    ends it as a time-out instead (the learner bootstraps its value)."""

    def __init__(self, task, terms: dict):
        self.task = task
        self.names = list(terms)
        self.terms = []
        for term_name, cfg in terms.items():
            where = f"terminations.{term_name}"
            self.terms.append((TERMINATIONS.resolve(cfg.func, cfg.params, where), robot_of(task, cfg.robot, where),
                               bool(getattr(cfg, "time_out", False))))
        # Each term's value at the last step ([num_envs, terms]): which limit a fall crossed.
        self.last_values = torch.zeros(task.num_envs, len(self.terms), dtype=torch.bool, device=task.device)
        # Where a time-out term is true at the last step.
        self.time_out = torch.zeros(task.num_envs, dtype=torch.bool, device=task.device)

    def compute(self) -> torch.Tensor:
        """[N] falls; ``time_out`` holds the time-out terms' verdict."""
        fell = torch.zeros(self.task.num_envs, dtype=torch.bool, device=self.task.device)
        timed_out = torch.zeros_like(fell)
        for k, (fn, robot, is_time_out) in enumerate(self.terms):
            value = fn(self.task, robot)
            self.last_values[:, k] = value
            if is_time_out:
                timed_out = timed_out | value
            else:
                fell = fell | value
        self.time_out = timed_out
        return fell
