"""The library's floors (lap_warp/__init__.py): no module imports a higher floor,
whether at module level or inside a function; no library module imports the
built-in ``tasks`` or ``robots``; robots never import tasks; and no module of
the library imports another in a cycle."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "lap_warp"

# Bottom to top; a module's floor is that of its longest listed prefix.
FLOORS = (
    ("base", ("lap_warp", "lap_warp.errors", "lap_warp.config", "lap_warp.files", "lap_warp.paths",
              "lap_warp.math_utils", "lap_warp.cli_args")),
    ("sim", ("lap_warp.sim",)),
    ("prior", ("lap_warp.prior",)),
    ("mdp", ("lap_warp.mdp",)),
    ("task", ("lap_warp.task", "lap_warp.task_cfg", "lap_warp.registry")),
    ("learn", ("lap_warp.learn",)),
    ("output", ("lap_warp.output",)),
    ("front", ("lap_warp.cli", "lap_warp.tools", "lap_warp.reproduce")),
)


def floor_of(module: str) -> int:
    best, floor = -1, None
    for level, (_, prefixes) in enumerate(FLOORS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best:
                best, floor = len(prefix), level
    if floor is None:
        raise AssertionError(f"{module} is on no floor: add it to FLOORS")
    return floor


def module_name(path: Path, root: Path = ROOT) -> str:
    return ".".join(path.relative_to(root).with_suffix("").parts).removesuffix(".__init__")


def imports_of(path: Path, module_level_only: bool = False, module: str | None = None) -> list[tuple[int, str]]:
    """(line, imported module) of every import in the file of ``module``: at module level,
    in functions and in classes; ``from x import y`` gives x and x.y (y may be a module)."""
    tree = ast.parse(path.read_text())
    nodes = tree.body if module_level_only else ast.walk(tree)
    package = (module or module_name(path)).split(".")
    if path.name != "__init__.py":
        package = package[:-1]
    found = []
    for node in nodes:
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the file's package
                base = ".".join(package[: len(package) - node.level + 1] + ([base] if base else []))
            found += [(node.lineno, base)] + [(node.lineno, f"{base}.{a.name}") for a in node.names]
    return found


def library_files() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def test_every_module_is_on_a_floor_and_the_floors_hold():
    modules = {module_name(p) for p in library_files()}
    upward = []
    for path in library_files():
        me = module_name(path)
        mine = floor_of(me)
        for line, target in imports_of(path):
            if target in modules and floor_of(target) > mine:
                upward.append(f"{path.relative_to(ROOT)}:{line}: {me} ({FLOORS[mine][0]}) imports {target} "
                              f"({FLOORS[floor_of(target)][0]})")
    assert not upward, "imports from a lower floor to a higher one:\n" + "\n".join(upward)


@pytest.mark.parametrize("outside", ["tasks", "robots"])
def test_no_library_module_imports_the_tasks_or_the_robots(outside):
    found = [f"{p.relative_to(ROOT)}:{line}: {target}" for p in library_files() for line, target in imports_of(p)
             if target == outside or target.startswith(outside + ".")]
    assert not found, f"library modules import {outside}:\n" + "\n".join(found)


def test_robots_do_not_import_the_tasks():
    found = [f"{p.relative_to(ROOT)}:{line}: {target}" for p in sorted((ROOT / "robots").rglob("*.py"))
             for line, target in imports_of(p) if target == "tasks" or target.startswith("tasks.")]
    assert not found, "robots import tasks (tasks import robots):\n" + "\n".join(found)


def test_the_check_sees_imports_inside_functions_and_relative_ones(tmp_path):
    path = tmp_path / "mod.py"
    path.write_text("import os\n\ndef f():\n    from lap_warp.learn import rl\n    import tasks\n"
                    "    from ..output import export\n")
    targets = {t for _, t in imports_of(path, module="lap_warp.mdp.mod")}
    assert {"os", "lap_warp.learn", "lap_warp.learn.rl", "tasks", "lap_warp.output.export"} <= targets
    assert not {t for _, t in imports_of(path, module_level_only=True, module="lap_warp.mdp.mod")} - {"os"}
    assert floor_of("lap_warp.learn.rl") > floor_of("lap_warp.mdp.actions") > floor_of("lap_warp.sim.robot")
    assert floor_of("lap_warp.task_cfg") == floor_of("lap_warp.task") < floor_of("lap_warp.cli")
    assert floor_of("lap_warp.cli_args") == 0


def module_imports() -> dict[str, set[str]]:
    """Each lap_warp module -> the lap_warp modules it imports at module level
    (imports inside functions run later and cannot make a cycle at import time)."""
    names = {module_name(p): p for p in library_files()}
    return {name: {t for _, t in imports_of(path, module_level_only=True) if t in names and t != name}
            for name, path in names.items()}


def test_no_import_cycle():
    graph = module_imports()
    assert "lap_warp.sim.robot" in graph and "lap_warp.registry" in graph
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
