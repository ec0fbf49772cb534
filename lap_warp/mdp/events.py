"""Event terms: what happens to the worlds besides the policy's actions.

An event term is a class ``cls(cfg, task, **params)`` (its parameters are
checked against that signature at start-up) that is called as
``event(mask)`` for the worlds of ``mask``: at each of their resets (mode
``"reset"``: the start state first, ``lap_warp.mdp.start_state``, then the
others in the config's order, all before the commands are drawn), or after
a time drawn uniformly from ``interval_s`` (mode ``"interval"``), per world;
or once, for every world, when the task is made (mode ``"startup"``). A term
with ``actuate(command)`` also acts on the command on its way to the
actuators, at every step (``lap_warp.mdp.randomization``: latency, motor strength).
"""

from __future__ import annotations

import torch

from lap_warp.errors import LapWarpError
from lap_warp.mdp.commands import Countdown
from lap_warp.mdp.registry import TermTable
from lap_warp.mdp.start_state import start_state

EVENTS = TermTable("event")
term = EVENTS.term
term(start_state)
MODES = ("startup", "reset", "interval")


@term
class foot_friction:  # noqa: N801  (a term: named like the functions)
    """The feet's sliding friction scaled, per world, by a factor drawn uniformly from ``scale_range``."""

    def __init__(self, cfg, task, scale_range: tuple[float, float]):
        low, high = scale_range
        if not 0 < low <= high < float("inf"):
            raise LapWarpError(f"events: foot_friction's scale_range must be [low, high] with 0 < low <= high, "
                               f"got {list(scale_range)}")
        self.task, self.low, self.high = task, float(low), float(high)
        self.scale = torch.ones(task.num_envs, device=task.device)
        self.feet = task._foot_geom_index  # on the device: a list index would wait for the physics
        self.base = task._base_friction[self.feet]

    def __call__(self, mask: torch.Tensor) -> None:
        t = self.task
        drawn = self.low + (self.high - self.low) * torch.rand(t.num_envs, generator=t.generator, device=t.device)
        self.scale = torch.where(mask, drawn, self.scale)
        t.sim.set_geom_friction(self.feet, self.base * self.scale[:, None])

    def draws(self) -> torch.Tensor:
        return self.scale[:, None]


@term
class push_base:  # noqa: N801
    """A planar kick of every free base: its velocity changed by up to +- ``velocity`` (m/s)
    along x and y, uniformly."""

    def __init__(self, cfg, task, velocity: float):
        if not velocity >= 0:
            raise LapWarpError(f"events: push_base's velocity must be >= 0 m/s, got {velocity}")
        self.task, self.velocity = task, float(velocity)

    def __call__(self, mask: torch.Tensor) -> None:
        t = self.task
        qvel = t.sim.qvel.clone()
        for base in t.start_bases:
            d = base.dof_adr
            kick = t._uniform((t.num_envs, 2), self.velocity)
            qvel[:, d : d + 2] += torch.where(mask[:, None], kick, 0.0)
        t.sim.qvel.copy_(qvel)


class EventManager:
    """The task's event terms by name (``terms``); at a reset, those that write the start state
    (``restarts_worlds``) first, then the others in the order of the config."""

    def __init__(self, task, terms: dict):
        self.terms, self.reset_events, self.interval_events = {}, [], []
        startup = []
        for name, cfg in terms.items():
            where = f"events.{name}"
            if cfg.mode not in MODES:
                raise LapWarpError(f"{where}.mode must be one of {list(MODES)}, got '{cfg.mode}'")
            event = self.terms[name] = EVENTS.make(cfg, task, where)
            if cfg.mode == "startup":
                startup.append(event)
                continue
            if cfg.mode == "reset":
                self.reset_events.append(event)
                continue
            if cfg.interval_s is None or not 0 < cfg.interval_s[0] <= cfg.interval_s[1]:
                raise LapWarpError(f"{where}: an interval event needs interval_s [low, high] with 0 < low <= high, "
                                   f"got {cfg.interval_s}")
            self.interval_events.append((event, Countdown(task, *cfg.interval_s)))
        self.reset_events.sort(key=lambda e: not getattr(e, "restarts_worlds", False))  # stable: config order
        self.restarts_worlds = any(getattr(e, "restarts_worlds", False) for e in self.reset_events)
        self.actuators = [event for event in self.terms.values() if hasattr(event, "actuate")]
        for event in startup:  # once every term is made and checked
            event(torch.ones(task.num_envs, dtype=torch.bool, device=task.device))

    def reset(self, mask: torch.Tensor) -> None:
        for event in self.reset_events:
            event(mask)
        for _, timer in self.interval_events:
            timer.draw(mask)

    def actuate(self, command: torch.Tensor) -> torch.Tensor:
        """The command [N, nu] as the actuators get it, through the terms that act on it."""
        for event in self.actuators:
            command = event.actuate(command)
        return command

    def step(self) -> None:
        """After a control step: the interval events whose time is up."""
        for event, timer in self.interval_events:
            due = timer.tick()
            event(due)
            timer.draw(due)


def randomizes(cfg, where: str = "events") -> bool:
    """Whether the event term of ``cfg`` randomises the worlds (the default for a term), rather than
    start them (``restarts_worlds``) or place them (``places_worlds``): an evaluation without
    randomisation keeps only the latter."""
    cls = EVENTS.lookup(cfg.func, where)
    return not (getattr(cls, "restarts_worlds", False) or getattr(cls, "places_worlds", False))


def nominal_events(terms: dict, where: str = "events") -> dict:
    """The event terms that start or place the worlds, without those that randomise them."""
    return {name: cfg for name, cfg in terms.items() if not randomizes(cfg, f"{where}.{name}")}


def uses_friction(terms: dict) -> bool:
    """Whether the events change the friction per world (the simulation is built for it)."""
    return any(cfg.func == "foot_friction" for cfg in terms.values())
