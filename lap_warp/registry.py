"""Task registry: a name -> (task class, config factory).

The registry knows no task of its own: the built-in ones register when the
``tasks`` package is imported, which every entry point does (train.py,
play.py, bench, sweep). A user's own task is one subclass and one call in
their own module::

    # my_tasks.py
    from lap_warp.registry import register_task
    from tasks.a1_flat import A1Flat, a1_flat_cfg

    class A1Hop(A1Flat): ...
    register_task("a1_hop", A1Hop, a1_flat_cfg)

and is trained with ``python train.py --import my_tasks --task a1_hop``
(``--import`` takes a module name on the Python path or a .py file).
"""

from __future__ import annotations

import copy
import importlib
import importlib.util
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from lap_warp.errors import LapWarpError
from lap_warp.task_cfg import TaskCfg


@dataclass(frozen=True)
class TaskEntry:
    name: str
    task_class: type
    make_cfg: Callable[[], TaskCfg]
    description: str


_TASKS: dict[str, TaskEntry] = {}


def register_task(name: str, task_class: type, cfg: TaskCfg | Callable[[], TaskCfg], description: str = "") -> None:
    """Register ``task_class`` under ``name`` with its default config (an
    instance, copied on every use, or a function that builds one)."""
    if name in _TASKS and _TASKS[name].task_class is not task_class:
        raise LapWarpError(f"task '{name}' is already registered with {_TASKS[name].task_class.__name__}")
    make = cfg if callable(cfg) else (lambda c=cfg: copy.deepcopy(c))
    doc = description or (task_class.__doc__ or "").strip().splitlines()[0] if (description or task_class.__doc__) else ""
    _TASKS[name] = TaskEntry(name, task_class, make, doc)


def import_user_module(spec: str) -> None:
    """Import a module that registers tasks: a dotted name or a .py file. A
    syntax error in it is one line (file, line, message); any other error
    raised by the module's own code keeps its traceback, which points into it."""
    try:
        if spec.endswith(".py"):
            path = Path(spec).resolve()
            if not path.is_file():
                raise LapWarpError(f"--import: file not found: {spec}")
            module_spec = importlib.util.spec_from_file_location(path.stem, path)
            module = importlib.util.module_from_spec(module_spec)
            sys.modules[path.stem] = module
            try:
                module_spec.loader.exec_module(module)
            except BaseException:
                del sys.modules[path.stem]
                raise
            return
        importlib.import_module(spec)
    except SyntaxError as e:
        where = f"{e.filename}:{e.lineno}" + (f":{e.offset}" if e.offset else "")
        raise LapWarpError(f"--import {spec}: syntax error at {where}: {e.msg}") from None
    except ModuleNotFoundError as e:
        if spec.endswith(".py"):
            raise
        raise LapWarpError(f"--import: cannot import module '{spec}': {e}") from None


def get_task(name: str) -> TaskEntry:
    if name not in _TASKS:
        raise LapWarpError(f"unknown task '{name}'; registered tasks: {', '.join(sorted(_TASKS))}")
    return _TASKS[name]


def task_names() -> list[str]:
    return sorted(_TASKS)
