"""Where a process's start-up goes: timed phases, and every Warp module load
with whether Warp compiled the module or found it in its kernel cache. The
measurements behind ``python -m lap_warp.tools.coldstart`` and the work of
``python -m lap_warp.tools.warm``.

Warp loads a module the first time one of its kernels is launched, so its
compilations fall inside whatever phase launches first (mostly the first
env step). Each phase's row therefore splits its wall time into module
compilation, loads from the cache, and the rest.
"""

from __future__ import annotations

import contextlib
import threading
import time


def _warp_module_class():
    try:
        import warp._src.context as warp_context
    except ImportError:  # older Warp kept it public
        import warp.context as warp_context
    return warp_context.Module


class StartupLog:
    """Exclusive phases (a nested phase pauses the one around it, so the rows
    add up to the whole) and the Warp module loads in each. A module load
    that reuses a binary already in memory is not one: only loads that had
    to compile or read the kernel cache are recorded."""

    def __init__(self, sync=None):
        self.sync = sync or (lambda: None)  # waits for queued device work, so that it counts where it was queued
        self.phases: list[dict] = []
        self.modules: list[dict] = []
        self._stack: list[dict] = []
        self._mark = time.perf_counter()
        self._local = threading.local()
        self._lock = threading.Lock()

    # ------------------------------------------------------------ phases
    def _charge(self) -> None:
        now = time.perf_counter()
        if self._stack:
            self._stack[-1]["wall_s"] += now - self._mark
        self._mark = now

    @contextlib.contextmanager
    def phase(self, name: str):
        row = next((p for p in self.phases if p["phase"] == name), None)
        if row is None:
            row = {"phase": name, "wall_s": 0.0}
            self.phases.append(row)
        self._charge()
        self._stack.append(row)
        try:
            yield row
        finally:
            self.sync()
            self._charge()
            self._stack.pop()

    def reserve(self, *names: str) -> None:
        """Rows for phases to come, in this order (nested ones before the phase around them)."""
        self.phases += [{"phase": n, "wall_s": 0.0} for n in names if all(p["phase"] != n for p in self.phases)]

    def add_phase(self, name: str, seconds: float) -> None:
        """A phase timed elsewhere (the interpreter's start, timed by the parent process)."""
        self.phases.append({"phase": name, "wall_s": seconds})

    def current(self) -> str:
        return self._stack[-1]["phase"] if self._stack else "(outside the phases)"

    def timed(self, owner, attr: str, name: str):
        """``owner.attr`` (a function or method) runs as the nested phase ``name``
        while the returned context is open."""
        original = getattr(owner, attr)
        log = self

        def wrapper(*args, **kwargs):
            with log.phase(name):
                return original(*args, **kwargs)

        return _patched(owner, attr, wrapper)

    # ----------------------------------------------------- module loads
    @contextlib.contextmanager
    def recording(self):
        """Record Warp's module loads (a wrapper around ``Module.load`` and
        ``Module._compile``, whose result says compiled or found in the cache)."""
        module_class = _warp_module_class()
        load, compile_ = module_class.load, module_class._compile
        log, local = self, self._local

        def timed_compile(module, *args, **kwargs):
            t = time.perf_counter()
            compiled = compile_(module, *args, **kwargs)
            local.compile = (bool(compiled), time.perf_counter() - t)
            return compiled

        def timed_load(module, device, *args, **kwargs):
            local.compile = None
            phase, t = log.current(), time.perf_counter()
            result = load(module, device, *args, **kwargs)
            if local.compile is not None:  # the binary was built or read: not one already loaded
                compiled, compile_s = local.compile
                with log._lock:
                    log.modules.append({"module": module.name, "device": str(device), "phase": phase,
                                        "compiled": compiled, "seconds": time.perf_counter() - t,
                                        "compile_s": compile_s if compiled else 0.0})
            return result

        with _patched(module_class, "load", timed_load), _patched(module_class, "_compile", timed_compile):
            yield self

    # ----------------------------------------------------------- results
    def rows(self) -> list[dict]:
        """Each phase with its module loads: compiled (count, s), from the cache (count, s), the rest."""
        out = []
        for p in self.phases:
            mine = [m for m in self.modules if m["phase"] == p["phase"]]
            compiled = [m["seconds"] for m in mine if m["compiled"]]
            cached = [m["seconds"] for m in mine if not m["compiled"]]
            loads_s = sum(compiled) + sum(cached)
            # Loads on several threads overlap: their seconds add up to more than the wall time.
            overlap = loads_s > p["wall_s"]
            out.append(p | {"compiled": len(compiled), "compiled_s": sum(compiled), "cached": len(cached),
                            "cached_s": sum(cached), "rest_s": None if overlap else p["wall_s"] - loads_s,
                            "loads_overlap": overlap})
        return out

    def summary(self) -> dict:
        compiled = [m for m in self.modules if m["compiled"]]
        return {"total_s": sum(p["wall_s"] for p in self.phases),
                "modules_compiled": len(compiled), "compile_s": sum(m["seconds"] for m in compiled),
                "modules_cached": len(self.modules) - len(compiled),
                "cached_s": sum(m["seconds"] for m in self.modules if not m["compiled"])}


@contextlib.contextmanager
def _patched(owner, attr: str, value):
    """``owner.attr = value`` while open; an attribute ``owner`` only inherited is removed again."""
    own = attr in vars(owner)
    saved = vars(owner).get(attr)
    setattr(owner, attr, value)
    try:
        yield
    finally:
        if own:
            setattr(owner, attr, saved)
        else:
            delattr(owner, attr)


def preload_modules(device: str, workers: int) -> int:
    """Compile or load every Warp module imported so far on ``device``, on
    ``workers`` threads (Warp's ``force_load(max_workers=...)``). It loads
    modules the task may never launch (MuJoCo Warp's collision kernels for
    pairs the model lacks, its renderer); kernels made on first use (most of
    MuJoCo Warp's solver) are not imported yet and still load one by one.
    Returns the number of modules it was given."""
    import warp as wp

    try:
        import warp._src.context as warp_context
    except ImportError:
        import warp.context as warp_context
    modules = list(warp_context.user_modules.values())
    wp.force_load(device=device, modules=modules, max_workers=workers)
    return len(modules)


def random_actions(task):
    import torch

    return torch.randn(task.num_envs, task.num_actions, device=task.device)


def first_iterations(task, cfg, device: str, log: StartupLog, iterations: int = 2):
    """The learner built on ``task`` and its first ``iterations`` PPO iterations
    (collection, then the update as a phase of its own), as training runs them
    from a fresh start; no run folder. On a GPU the graphed update captures
    its CUDA graph in the second. Returns the runner."""
    import torch

    from lap_warp.config import to_dict
    from lap_warp.learn.rl import RslRlVecEnv, Runner, runner_dict

    names = ["first", "second", "third"]
    with log.phase("learner set-up (networks, rsl-rl runner)"):
        torch.manual_seed(cfg.env.seed)
        env = RslRlVecEnv(task, to_dict(cfg))
        runner = Runner(env, runner_dict(cfg.runner), log_dir=None, device=device)
    update = runner.alg.update
    for i in range(iterations):
        ordinal = names[i] if i < len(names) else f"iteration {i + 1}:"
        with log.phase(f"{ordinal} PPO iteration: collection"):
            with _patched(runner.alg, "update", _as_phase(log, f"{ordinal} PPO iteration: update", update)):
                runner.learn(1)
    return runner


def _as_phase(log: StartupLog, name: str, fn):
    def wrapper(*args, **kwargs):
        with log.phase(name):
            return fn(*args, **kwargs)

    return wrapper
