"""Term functions by name, one table per kind of term."""

from __future__ import annotations

import inspect
from typing import Callable

from lap_warp.config import did_you_mean
from lap_warp.errors import LapWarpError


class TermTable:
    """Functions ``fn(task, robot, **params)`` registered by name (``@table.term``)."""

    def __init__(self, kind: str):
        self.kind = kind
        self.functions: dict[str, Callable] = {}

    def term(self, fn: Callable) -> Callable:
        self.functions[fn.__name__] = fn
        return fn

    def resolve(self, name: str, params: dict, where: str) -> Callable:
        """The function ``name`` with ``params`` bound, checked now, not at the first step."""
        if name not in self.functions:
            raise LapWarpError(f"{where}: unknown {self.kind} term '{name}'{did_you_mean(name, self.functions)}; "
                               f"available: {sorted(self.functions)}")
        fn = self.functions[name]
        try:
            inspect.signature(fn).bind(None, None, **params)
        except TypeError as e:
            raise LapWarpError(f"{where}: bad parameters {params} for {self.kind} term '{name}': {e}") from None
        return lambda task, robot: fn(task, robot, **params)
