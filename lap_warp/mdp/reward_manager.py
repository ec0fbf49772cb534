"""Reward terms of a task, and the manager that sums them.

A reward term returns a tensor [num_envs] from the task's current state. The
config's ``rewards`` maps names to term configs (``RewardTermCfg``: a
function of ``lap_warp.mdp.rewards`` or ``module:attr``, its weight, its
parameters, its robot; a bare number is a weight): the weighted sum is the
reward of one control step (weights are per step, not per second). A task
method marked ``@reward_term`` is a term too, by its name, and replaces a
function of the same name (legged_gym's way: a subclass adds a term by
defining a marked method, or replaces one by overriding it). On a task of
several robots, a term with no robot is the mean over them, and the key
``<robot>/<name>`` names one robot's. Zero weights are skipped unless the
term is monitored (evaluated and logged, not rewarded); an unknown name or
parameter is an error that says what is valid. With ``TaskCfg.positive_reward`` the
step's sum is clipped at 0 from below (legged_gym's ``only_positive_rewards``); the terms'
sums are logged unclipped. A term with ``after_clip`` is added after that clip, as legged_gym
adds its termination term: a penalty for falling that the clip would otherwise hide.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Callable

import torch

from lap_warp.config import did_you_mean
from lap_warp.errors import LapWarpError
from lap_warp.mdp.managers import robot_of
from lap_warp.mdp.rewards import REWARDS

_MARK = "_lap_reward_term"


def reward_term(fn: Callable) -> Callable:
    """Mark a task method ``fn(self) -> Tensor[num_envs]`` as a reward term."""
    setattr(fn, _MARK, True)
    return fn


def available_terms(task_class: type) -> dict[str, Callable]:
    """Every reward term method of ``task_class`` (inherited ones included), by name."""
    terms: dict[str, Callable] = {}
    for klass in reversed(task_class.__mro__):
        for name, attr in vars(klass).items():
            if callable(attr) and (getattr(attr, _MARK, False) or name in terms):
                terms[name] = attr  # a new term, or an override of an inherited one
            elif name in terms and attr is None:
                del terms[name]  # a subclass removed the term
    return terms


def _spec(value=0.0) -> SimpleNamespace:
    """A term config (func, weight, params, robot, after_clip) of a ``RewardTermCfg`` or a bare weight."""
    if isinstance(value, (int, float)):
        return SimpleNamespace(func="", weight=float(value), params={}, robot="", after_clip=False)
    return SimpleNamespace(func=value.func, weight=value.weight, params=dict(value.params), robot=value.robot,
                           after_clip=bool(value.after_clip))


class RewardManager:
    """Evaluates the weighted terms and keeps their per-episode sums (``reset``
    clears those of the worlds that start again, and resets stateful terms)."""

    def __init__(self, task, terms: dict, monitor=()):
        self.task = task
        methods = available_terms(type(task))
        specs = {name: _spec(value) for name, value in terms.items() if value is not None}
        for name in monitor:
            specs.setdefault(name, _spec())
        self.weights = {name: float(spec.weight) for name, spec in specs.items() if float(spec.weight) != 0.0}
        self.after_clip = [name for name in self.weights if specs[name].after_clip]
        # Monitored terms are evaluated and logged with weight 0 (e.g. the style
        # reward of a policy not trained on it).
        evaluated = list(self.weights) + [m for m in monitor if m not in self.weights]
        self.terms: dict[str, Callable[[], torch.Tensor]] = {}
        self.sources: dict[str, str] = {}
        self.objects: dict[str, Callable] = {}  # a one-robot term's function or class instance, by name
        self._stateful = []
        for name in evaluated:
            self.terms[name], self.sources[name] = self._make(name, specs[name], methods)
        for name in specs.keys() - set(evaluated):  # skipped (weight 0), but checked like the others
            self._check(name, specs[name], methods)
        n, dev = task.num_envs, task.device
        # Unweighted sums over the running episode [terms, N] (``episode_sums``: a row per term,
        # by name), and the last step's values. One tensor for all terms: a step's bookkeeping
        # is a few launches, not a few per term.
        self.sums = torch.zeros(len(evaluated), n, device=dev)
        self.episode_sums = {name: self.sums[i] for i, name in enumerate(evaluated)}
        self.last_values = {name: torch.zeros(n, device=dev) for name in evaluated}
        self.weight_of_row = torch.tensor([self.weights.get(name, 0.0) for name in evaluated], device=dev)
        # Sums of each term's mean over the worlds, step after step: the current
        # policy's reward, not only that of the episodes that ended.
        self.rollout_sums = torch.zeros(len(evaluated), device=dev)
        self.rollout_steps = 0
        self.positive = bool(getattr(getattr(task, "cfg", None), "positive_reward", False))  # TaskCfg.positive_reward

    def _function(self, name: str, spec, methods: dict) -> tuple[Callable, str, str]:
        """The function (or class) of the term ``name`` that is no method, its name and its
        robot's ("<robot>/<term>" names one robot's term); checked against its parameters."""
        func, robot_name = spec.func, spec.robot
        if not func and "/" in name and not robot_name:
            robot_name, func = name.split("/", 1)
        func = func or name
        where = f"rewards.{name}"
        if ":" not in func and func not in REWARDS.functions:
            options = set(REWARDS.functions) | set(methods)
            raise LapWarpError(f"unknown reward term '{name}'{did_you_mean(func, options)} for task "
                               f"{type(self.task).__name__}; available: {sorted(options)} (or a function by "
                               "module:attr)")
        fn = REWARDS.lookup(func, where)
        REWARDS.check_params(fn, func, spec.params, where)
        if robot_name:
            robot_of(self.task, robot_name, where)
        return fn, func, robot_name

    def _check(self, name: str, spec, methods: dict) -> None:
        if name not in methods:
            self._function(name, spec, methods)

    def _make(self, name: str, spec, methods: dict) -> tuple[Callable[[], torch.Tensor], str]:
        """The term ``name`` as ``fn() -> [N]`` on the task, and where it comes from."""
        func, params = spec.func, spec.params
        task, where = self.task, f"rewards.{name}"
        if name in methods:
            replaced = func or (name if name in REWARDS.functions else "")
            source = f"method {type(task).__name__}.{name}" + (f" (replaces {replaced})" if replaced else "")
            return methods[name].__get__(task), source
        looked_up, func, robot_name = self._function(name, spec, methods)
        robots = getattr(task, "robots", {})
        if robot_name or len(robots) == 1:
            robot = robot_of(task, robot_name, where)
            term = REWARDS.bind(looked_up, params, cfg=spec, task=task)
            fn = lambda: term(task, robot)  # noqa: E731
            self._stateful.append(term)
            self.objects[name] = term.fn
        else:  # each robot's, averaged
            bound = [(REWARDS.bind(looked_up, params, cfg=spec, task=task), r) for r in robots.values()]
            self._stateful += [t for t, _ in bound]
            fn = lambda: torch.stack([t(task, r) for t, r in bound]).mean(0)  # noqa: E731
        shown = f"{func}({', '.join(f'{k}={v}' for k, v in params.items())})"
        return fn, shown + (f" on {robot_name}" if robot_name else "")

    def before_step(self) -> None:
        """Before the physics of a step: the terms that read the state it starts from."""
        for term in self._stateful:
            if term.before_step is not None:
                term.before_step()

    def compute(self, valid: torch.Tensor) -> torch.Tensor:
        """The step's reward [num_envs]; worlds where ``valid`` is false (a
        diverged state) get 0 and add nothing to their sums."""
        total = torch.zeros(self.task.num_envs, device=self.task.device)
        if not self.terms:
            self.rollout_steps += 1
            return total
        values = torch.where(valid, torch.stack([fn() for fn in self.terms.values()]), 0.0)  # [terms, N]
        self.last_values = dict(zip(self.terms, values))
        self.sums += values
        self.rollout_sums += values.mean(1)
        for name, value in self.last_values.items():  # term by term, in order: the sum's rounding as ever
            weight = self.weights.get(name, 0.0)
            if weight and name not in self.after_clip:
                total += weight * value
        self.rollout_steps += 1
        if self.positive:
            total = total.clamp(min=0.0)
        for name in self.after_clip:
            total += self.weights[name] * self.last_values[name]
        return total

    def reset(self, mask: torch.Tensor) -> None:
        """Start the episode sums afresh in the worlds of ``mask``, and the terms' own state."""
        self.sums.masked_fill_(mask, 0.0)
        for term in self._stateful:
            if term.reset is not None:
                term.reset(mask)

    def pop_rollout_means(self) -> dict[str, torch.Tensor]:
        """Each term's mean over every world and step since the last call
        (device tensors; empty if no step was taken), then start afresh."""
        if not self.rollout_steps:
            return {}
        means = dict(zip(self.terms, self.rollout_sums / self.rollout_steps))
        self.rollout_sums.zero_()
        self.rollout_steps = 0
        return means

    def table(self) -> str:
        """The active terms and their weights, for the start-up printout."""
        rows = [f"  {name:<28} {w:+.4f}  {self.sources[name]}" for name, w in self.weights.items()]
        rows += [f"  {name:<28} (logged, not rewarded)  {self.sources[name]}" for name in self.terms
                 if name not in self.weights]
        return "reward terms (weight per step):\n" + "\n".join(rows or ["  (none)"])
