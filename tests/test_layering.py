"""The library does not depend on the built-in tasks: only the entry points
(train.py, play.py and the tools bench and sweep) import the ``tasks`` package."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ENTRY_POINTS = {"bench", "sweep"}


def test_no_library_module_imports_the_tasks():
    modules = sorted(p.stem for p in (ROOT / "lap_warp").glob("*.py") if p.stem not in ENTRY_POINTS | {"__init__"})
    code = ("import importlib, sys\n"
            f"for name in {modules!r}:\n"
            "    importlib.import_module('lap_warp.' + name)\n"
            "    assert 'tasks' not in sys.modules, name\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert len(modules) > 20
