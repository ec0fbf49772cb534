"""Term functions by name, one table per kind of term.

A term config's ``func`` is a name registered in the kind's table
(``@table.term``) or a ``"module:attr"`` reference, so every config
round-trips through YAML and a task's own terms need no global table. A term
is either a function ``fn(task, robot, **params)``, or a class whose
``__init__(self, cfg, task)`` makes its state and whose
``__call__(self, task, robot, **params)`` evaluates it; a class term may
have ``reset(mask)`` (called for the worlds that start again) and
``before_step()`` (called before the physics of every step).
"""

from __future__ import annotations

import inspect
from typing import Callable

from lap_warp.config import did_you_mean, import_reference
from lap_warp.errors import LapWarpError


class TermTable:
    """Terms registered by name (``@table.term``); see the module's docstring."""

    def __init__(self, kind: str):
        self.kind = kind
        self.functions: dict[str, Callable] = {}

    def term(self, fn: Callable) -> Callable:
        self.functions[fn.__name__] = fn
        return fn

    def lookup(self, name: str, where: str) -> Callable | type:
        """The function or class ``name`` names: a registered name or ``module:attr``."""
        if ":" in name:
            fn = import_reference(name, where)
            if not callable(fn):
                raise LapWarpError(f"{where}: '{name}' is not a function or a class")
            return fn
        if name not in self.functions:
            raise LapWarpError(f"{where}: unknown {self.kind} term '{name}'{did_you_mean(name, self.functions)}; "
                               f"available: {sorted(self.functions)}")
        return self.functions[name]

    def check_params(self, fn: Callable | type, name: str, params: dict, where: str) -> None:
        """``params`` fit the term's signature (after ``task, robot``), checked now, not at the first step."""
        target = fn.__call__ if inspect.isclass(fn) else fn
        leading = (None, None, None) if inspect.isclass(fn) else (None, None)
        try:
            inspect.signature(target).bind(*leading, **params)
        except TypeError as e:
            raise LapWarpError(f"{where}: bad parameters {params} for {self.kind} term '{name}': {e}") from None

    def make(self, cfg, task, where: str):
        """The class term ``cfg.func`` made as ``cls(cfg, task, **cfg.params)`` (commands, events,
        curricula: their parameters are their constructor's), checked against that signature first."""
        cls = self.lookup(cfg.func, where)
        try:
            inspect.signature(cls).bind(cfg, task, **cfg.params)
        except TypeError as e:
            raise LapWarpError(f"{where}: bad parameters {cfg.params} for {self.kind} term '{cfg.func}': {e}") from None
        return cls(cfg, task, **cfg.params)

    def resolve(self, name: str, params: dict, where: str, cfg=None, task=None) -> Callable:
        """``fn(task, robot)``: the term ``name`` with ``params`` bound (a class term is
        made now, with ``cfg`` and ``task``); checked now, not at the first step."""
        fn = self.lookup(name, where)
        self.check_params(fn, name, params, where)
        return self.bind(fn, params, cfg, task)

    @staticmethod
    def bind(fn: Callable | type, params: dict, cfg=None, task=None) -> Callable:
        """``fn(task, robot)``: a term already looked up and checked, with ``params`` bound (a class
        term is made now, with ``cfg`` and ``task``)."""
        if inspect.isclass(fn):
            fn = fn(cfg, task)
        return _Bound(fn, params)


class _Bound:
    """A term with its parameters bound; a class term's ``reset`` and ``before_step`` pass through."""

    def __init__(self, fn: Callable, params: dict):
        self.fn, self.params = fn, params
        self.reset = getattr(fn, "reset", None)
        self.before_step = getattr(fn, "before_step", None)

    def __call__(self, task, robot):
        return self.fn(task, robot, **self.params)
