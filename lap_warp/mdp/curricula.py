"""Curriculum terms: settings of the task that follow how well it is done.

A curriculum term is a class ``cls(cfg, task, **params)`` (its parameters
are checked against that signature at start-up) called as ``curriculum(mask)``
at every reset, for the worlds of ``mask``, before their new start states and
commands are drawn and while their ended episodes' reward sums are still
there. It works on the device: it reads no value to the host. A term's
``log()``, where it has one, joins the task's logged statistics. A term with a
state (``state_dict()`` and ``load_state_dict(state)``) has it saved in the
run's checkpoints, so that a resumed run goes on where the curriculum was,
not from its start. The terrain curriculum lives in
``lap_warp.mdp.terrain_curriculum``.
"""

from __future__ import annotations

import torch

from lap_warp.errors import LapWarpError
from lap_warp.mdp.registry import TermTable

CURRICULA = TermTable("curriculum")
term = CURRICULA.term


@term
class command_range:  # noqa: N801  (a term: named like the functions)
    """The velocity command's range, as a fraction of the configured one: it starts at
    ``start`` and grows by ``step`` (up to 1) at each reset where the episodes that end
    tracked it well, their mean per-step ``reward`` term above ``threshold``."""

    def __init__(self, cfg, task, command: str = "velocity", reward: str = "task", start: float = 1 / 3,
                 step: float = 0.1, threshold: float = 0.8):
        if command not in task.commands.terms or not hasattr(task.commands.terms[command], "scale"):
            raise LapWarpError(f"curriculum.command_range: the task has no command '{command}' with a range")
        if reward not in task.rewards.episode_sums:
            raise LapWarpError(f"curriculum.command_range: the task has no reward term '{reward}'")
        if not 0 < start <= 1 or not 0 < step <= 1:
            raise LapWarpError(f"curriculum.command_range: start and step must be in (0, 1], got {start}, {step}")
        self.task, self.reward, self.step, self.threshold = task, reward, float(step), float(threshold)
        self.command = task.commands.terms[command]
        self.command.scale = torch.tensor(float(start), device=task.device)

    def __call__(self, mask: torch.Tensor) -> None:
        t = self.task
        ended = mask & (t.episode_steps > 0)
        count = ended.float().sum()
        steps = torch.where(ended, t.episode_steps.float(), 0.0).sum().clamp(min=1.0)
        per_step = torch.where(ended, t.rewards.episode_sums[self.reward], 0.0).sum() / steps
        good = (count > 0) & (per_step > self.threshold)
        self.command.scale = torch.where(good, (self.command.scale + self.step).clamp(max=1.0), self.command.scale)

    def log(self) -> dict[str, torch.Tensor]:
        return {"Curriculum/command_range": self.command.scale}

    def state_dict(self) -> dict:
        return {"scale": float(self.command.scale)}

    def load_state_dict(self, state: dict) -> None:
        self.command.scale = torch.tensor(float(state["scale"]), device=self.task.device)


class CurriculumManager:
    def __init__(self, task, terms: dict):
        self.names, self.terms = list(terms), []
        for name, cfg in terms.items():
            self.terms.append(CURRICULA.make(cfg, task, f"curriculum.{name}"))

    def update(self, mask: torch.Tensor) -> None:
        for curriculum in self.terms:
            curriculum(mask)

    def log(self) -> dict[str, torch.Tensor]:
        """The states the terms report (``log()``, e.g. ``Curriculum/terrain_level``), on the device."""
        out = {}
        for curriculum in self.terms:
            out |= curriculum.log() if hasattr(curriculum, "log") else {}
        return out

    def state_dict(self) -> dict[str, dict]:
        """The states of the terms that have one, by name (on the host: a checkpoint's)."""
        return {name: c.state_dict() for name, c in zip(self.names, self.terms) if hasattr(c, "state_dict")}

    def load_state_dict(self, states: dict[str, dict]) -> list[str]:
        """Set the terms of ``states`` that this task has, and that have a state; returns the
        names of this task's stateful terms that ``states`` lacks (they start afresh)."""
        missing = []
        for name, c in zip(self.names, self.terms):
            if not hasattr(c, "load_state_dict"):
                continue
            if name in states:
                c.load_state_dict(states[name])
            else:
                missing.append(name)
        return missing
