"""Reward terms of a task, and the manager that sums them.

A reward term returns a tensor [num_envs] from the task's current state. It
is either a method of the task marked with ``@reward_term`` (its name is the
method's), or a generic function of ``lap_warp.mdp.rewards`` (tracking,
alive, penalties, style): on a one-robot task, evaluated on its robot; with
several robots, ``name`` is the mean over them and ``<robot>/name`` is one
robot's. The task's config
maps names to weights (``rewards.task=0.67``): the weighted sum is the reward
of one control step (weights are per step, not per second). A method comes
before a function of the same name; zero weights are skipped, an unknown
name is an error that lists the terms the task has, and a subclass adds a
term by defining a new marked method or replaces one by overriding it.
"""

from __future__ import annotations

from typing import Callable

import torch

from lap_warp.config import did_you_mean
from lap_warp.errors import LapWarpError
from lap_warp.mdp.rewards import REWARDS

_MARK = "_lap_reward_term"


def reward_term(fn: Callable) -> Callable:
    """Mark a task method ``fn(self) -> Tensor[num_envs]`` as a reward term."""
    setattr(fn, _MARK, True)
    return fn


def available_terms(task_class: type) -> dict[str, Callable]:
    """Every reward term of ``task_class`` (inherited ones included), by name."""
    terms: dict[str, Callable] = {}
    for klass in reversed(task_class.__mro__):
        for name, attr in vars(klass).items():
            if callable(attr) and (getattr(attr, _MARK, False) or name in terms):
                terms[name] = attr  # a new term, or an override of an inherited one
            elif name in terms and attr is None:
                del terms[name]  # a subclass removed the term
    return terms


def generic_terms(robots: dict) -> dict[str, Callable]:
    """The generic terms as task methods ``fn(task)``: each robot's under
    ``<robot>/<term>``, and under ``<term>`` the only robot's, or the mean over
    the robots."""
    terms: dict[str, Callable] = {}
    for name, fn in REWARDS.functions.items():
        for robot_name, robot in robots.items():
            terms[f"{robot_name}/{name}"] = lambda task, fn=fn, robot=robot: fn(task, robot)
        if len(robots) == 1:
            terms[name] = terms[f"{robot_name}/{name}"]
        else:
            terms[name] = lambda task, fn=fn: torch.stack([fn(task, r) for r in robots.values()]).mean(0)
    return terms


class RewardManager:
    """Evaluates the weighted terms and keeps their per-episode sums (``reset``
    clears those of the worlds that start again)."""

    def __init__(self, task, weights: dict[str, float], monitor=()):
        terms = generic_terms(getattr(task, "robots", {}))
        terms |= available_terms(type(task))
        unknown = sorted((set(weights) | set(monitor)) - set(terms))
        if unknown:
            raise LapWarpError(
                f"unknown reward term(s) {unknown}{did_you_mean(unknown[0], terms)} for task {type(task).__name__}; "
                f"available: {sorted(terms)}"
            )
        self.task = task
        self.weights = {name: float(w) for name, w in weights.items() if w is not None and float(w) != 0.0}
        # Monitored terms are evaluated and logged with weight 0 (e.g. the style
        # reward of a policy not trained on it).
        evaluated = list(self.weights) + [m for m in monitor if m not in self.weights]
        self.terms = {name: terms[name].__get__(task) for name in evaluated}  # bound to the task
        n, dev = task.num_envs, task.device
        # Unweighted sums over the running episode, and the last step's values.
        self.episode_sums = {name: torch.zeros(n, device=dev) for name in evaluated}
        self.last_values = {name: torch.zeros(n, device=dev) for name in evaluated}
        # Sums of each term's mean over the worlds, step after step: the current
        # policy's reward, not only that of the episodes that ended.
        self.rollout_sums = {name: torch.zeros((), device=dev) for name in evaluated}
        self.rollout_steps = 0

    def compute(self, valid: torch.Tensor) -> torch.Tensor:
        """The step's reward [num_envs]; worlds where ``valid`` is false (a
        diverged state) get 0 and add nothing to their sums."""
        total = torch.zeros(self.task.num_envs, device=self.task.device)
        for name, fn in self.terms.items():
            value = torch.where(valid, fn(), 0.0)
            self.last_values[name] = value
            self.episode_sums[name] += value
            self.rollout_sums[name] += value.mean()
            weight = self.weights.get(name, 0.0)
            if weight:
                total += weight * value
        self.rollout_steps += 1
        return total

    def reset(self, mask: torch.Tensor) -> None:
        """Start the episode sums afresh in the worlds of ``mask``."""
        for sums in self.episode_sums.values():
            sums.masked_fill_(mask, 0.0)

    def pop_rollout_means(self) -> dict[str, torch.Tensor]:
        """Each term's mean over every world and step since the last call
        (device tensors; empty if no step was taken), then start afresh."""
        if not self.rollout_steps:
            return {}
        means = {name: total / self.rollout_steps for name, total in self.rollout_sums.items()}
        for total in self.rollout_sums.values():
            total.zero_()
        self.rollout_steps = 0
        return means

    def table(self) -> str:
        """The active terms and their weights, for the start-up printout."""
        rows = [f"  {name:<28} {w:+.4f}" for name, w in self.weights.items()]
        rows += [f"  {name:<28} (logged, not rewarded)" for name in self.terms if name not in self.weights]
        return "reward terms (weight per step):\n" + "\n".join(rows or ["  (none)"])
