"""The library does not depend on the built-in tasks: only the entry points
(train.py, play.py, the tools bench, sweep and standing_torques, and reproduce) import the ``tasks`` package;
and no module of the library imports another in a cycle."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ENTRY_POINTS = {"tools.bench", "tools.sweep", "tools.standing_torques", "reproduce.__main__"}


def test_no_library_module_imports_the_tasks():
    package = ROOT / "lap_warp"
    modules = sorted(".".join(p.relative_to(package).with_suffix("").parts).removesuffix(".__init__")
                     for p in package.rglob("*.py"))
    modules = [m for m in modules if m not in ENTRY_POINTS and m != "__init__"]
    code = ("import importlib, sys\n"
            f"for name in {modules!r}:\n"
            "    importlib.import_module('lap_warp.' + name)\n"
            "    assert 'tasks' not in sys.modules, name\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert len(modules) > 30 and "sim.robot" in modules and "learn" in modules


def module_imports() -> dict[str, set[str]]:
    """Each lap_warp module -> the lap_warp modules it imports at module level
    (imports inside functions are lazy and cannot make a cycle at import time)."""
    import ast

    package = ROOT / "lap_warp"
    names = {".".join(("lap_warp", *p.relative_to(package).with_suffix("").parts)).removesuffix(".__init__"): p
             for p in package.rglob("*.py")}
    graph = {}
    for name, path in names.items():
        deps = set()
        for node in ast.parse(path.read_text()).body:  # module level only
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                targets = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            deps |= {t for t in targets if t in names and t != name}
        graph[name] = deps
    return graph


def test_no_import_cycle():
    graph = module_imports()
    assert "lap_warp.sim.robot" in graph and "lap_warp.task_cfg" in graph["lap_warp.sim.robot"]
    state: dict[str, int] = {}  # 1: on the path, 2: done

    def visit(name: str, path: list[str]) -> None:
        state[name] = 1
        for dep in sorted(graph[name]):
            if state.get(dep) == 1:
                raise AssertionError("import cycle: " + " -> ".join(path[path.index(dep):] + [dep]))
            if dep not in state:
                visit(dep, path + [dep])
        state[name] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])
