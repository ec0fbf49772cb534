"""Task registry: a name -> (task class, config factory), loaded lazily.

A task registers by name with its class and its config: objects, or
``"module:attr"`` references that are imported only when the task is built.
The built-in tasks register by reference (``tasks/__init__.py``), through the
``lap_warp.tasks`` entry point of the installed package, which this module
reads the first time it is asked for a task; so listing the tasks, or
refusing an unknown one, imports neither torch nor Warp. A user's own task
is one subclass and one call in their own module::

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
import importlib.metadata
import importlib.util
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from lap_warp.config import did_you_mean, import_reference
from lap_warp.errors import LapWarpError

if TYPE_CHECKING:
    from lap_warp.task_cfg import TaskCfg

ENTRY_POINT_GROUP = "lap_warp.tasks"


def _ref_name(obj) -> str:
    """What an object or a reference names, for comparing two registrations of one task."""
    if isinstance(obj, str):
        return obj
    return f"{getattr(obj, '__module__', '?')}:{getattr(obj, '__qualname__', repr(obj))}"


@dataclass(frozen=True)
class TaskEntry:
    name: str
    task_ref: str | type
    cfg_ref: str | Callable[..., TaskCfg] | TaskCfg
    description: str
    cfg_kwargs: dict = field(default_factory=dict)

    @property
    def task_class(self) -> type:
        """The task's class (imported now if registered by reference)."""
        return import_reference(self.task_ref, f"task '{self.name}'") if isinstance(self.task_ref, str) else self.task_ref

    def make_cfg(self) -> TaskCfg:
        """A new config of the task's defaults."""
        cfg = import_reference(self.cfg_ref, f"task '{self.name}'") if isinstance(self.cfg_ref, str) else self.cfg_ref
        if callable(cfg):
            return cfg(**self.cfg_kwargs)
        return copy.deepcopy(cfg)  # a config instance: copied on every use

    def same_as(self, other: TaskEntry) -> bool:
        return ((_ref_name(self.task_ref), _ref_name(self.cfg_ref), self.cfg_kwargs)
                == (_ref_name(other.task_ref), _ref_name(other.cfg_ref), other.cfg_kwargs))


_TASKS: dict[str, TaskEntry] = {}
_builtins_loaded = False


def register_task(name: str, task_class: type | str, cfg, description: str = "",
                  cfg_kwargs: dict | None = None) -> None:
    """Register ``task_class`` under ``name`` with its default config: an
    instance (copied on every use), a function that builds one (called with
    ``cfg_kwargs``), or a ``"module:attr"`` reference to either; the class
    may be a reference too. A task registered by reference must say what it
    is in ``description`` (its class is not imported to read its docstring)."""
    if not description and not isinstance(task_class, str):
        description = ((task_class.__doc__ or "").strip().splitlines() or [""])[0]
    if not description and isinstance(task_class, str):
        raise LapWarpError(f"task '{name}' is registered by reference: give it a description")
    entry = TaskEntry(name, task_class, cfg, description, dict(cfg_kwargs or {}))
    if name in _TASKS:
        if not _TASKS[name].same_as(entry):
            raise LapWarpError(f"task '{name}' is already registered with {_ref_name(_TASKS[name].task_ref)}")
        return  # the same task again (a module imported twice): the first registration stands
    _TASKS[name] = entry


# The paper's methods as variants of a base task: name suffix -> (its config's keywords, what it is).
METHOD_VARIANTS = {
    "": ({}, "torque control (PPO)"),
    "_style": ({"style": True}, "torque control, style reward"),
    "_latent": ({"latent": True}, "latent prior"),
    "_latent_style": ({"latent": True, "style": True}, "latent prior + style reward"),
}


def register_variants(name: str, task_class: type | str, cfg, what: str, cfg_kwargs: dict | None = None,
                      latent_kwargs: dict | None = None, suffixes=tuple(METHOD_VARIANTS)) -> None:
    """Register ``name`` and its method variants (``METHOD_VARIANTS``, those of ``suffixes``):
    ``name + suffix``, the config function ``cfg`` called with ``cfg_kwargs``, the variant's
    keywords (``latent``, ``style``) and, for a latent variant, ``latent_kwargs``; described
    as "``what``, <the method>"."""
    for suffix in suffixes:
        keywords, method = METHOD_VARIANTS[suffix]
        kwargs = dict(cfg_kwargs or {}) | keywords | (dict(latent_kwargs or {}) if keywords.get("latent") else {})
        register_task(name + suffix, task_class, cfg, f"{what}, {method}", kwargs)


def load_builtin_tasks() -> None:
    """Register the tasks of every installed package's ``lap_warp.tasks``
    entry point (lap-warp's own: the ``tasks`` package), once."""
    global _builtins_loaded
    if _builtins_loaded:
        return
    _builtins_loaded = True
    for point in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        point.load()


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
    load_builtin_tasks()
    if name not in _TASKS:
        if not _TASKS:
            raise LapWarpError(f"unknown task '{name}': no task is registered (the built-in tasks register through "
                               "the installed package's entry point: pip install -e .)")
        raise LapWarpError(f"unknown task '{name}'{did_you_mean(name, _TASKS)}; "
                           f"--list shows the {len(_TASKS)} registered tasks")
    return _TASKS[name]


def task_names() -> list[str]:
    load_builtin_tasks()
    return sorted(_TASKS)
