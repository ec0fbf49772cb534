"""The task registry loads lazily: the built-in tasks register by reference
through the package's entry point, and a task's class and config are
imported only when it is built, so listing and refusing cost no torch."""

import subprocess
import sys
from pathlib import Path

import pytest

from lap_warp.errors import LapWarpError
from lap_warp.registry import get_task, register_task

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("torch", "warp", "mujoco", "mujoco_warp", "tensordict", "tasks.a1_flat")


def run_probe(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)


@pytest.mark.parametrize("argv, code", [(["--list"], 0), (["--task", "a1_moon"], 2), ([], 2)])
def test_list_and_a_bad_task_answer_before_torch_or_warp_is_imported(argv, code):
    probe = ("import runpy, sys\n"
             f"sys.argv = ['train.py', *{argv!r}]\n"
             "try:\n"
             "    from lap_warp.cli_args import run_main\n"
             "    run_main(lambda: runpy.run_path('train.py', run_name='not_main')['main']())\n"
             "finally:\n"
             f"    print('heavy:', sorted(m for m in {HEAVY!r} if m in sys.modules))\n")
    r = run_probe(probe)
    assert r.returncode == code, r.stderr[-2000:]
    assert r.stdout.strip().endswith("heavy: []"), r.stdout[-2000:]
    if code == 0:
        assert "a1_flat " in r.stdout and "humanoid_expert" in r.stdout
    else:
        assert r.stderr.startswith("error: ") and "--list shows the" in r.stderr, r.stderr


def test_a_task_is_imported_only_when_it_is_built():
    r = run_probe("import sys\n"
                  "from lap_warp.registry import get_task, task_names\n"
                  "entry = get_task('h1_walk_latent')\n"
                  "assert len(task_names()) > 40 and 'tasks.h1_walk' not in sys.modules and 'torch' not in sys.modules\n"
                  "assert entry.description == 'H1 at 1.25 m/s, latent prior'\n"
                  "cfg = entry.make_cfg()\n"
                  "assert 'tasks.h1_walk' in sys.modules and 'tasks.gym' not in sys.modules\n"
                  "assert entry.task_class.__name__ == 'H1Walk' and cfg.actions.type == 'latent'\n"
                  "print('ok')\n")
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-2000:]


def test_a_name_is_registered_once():
    from tasks.a1_flat import A1Flat, a1_flat_cfg

    before = get_task("a1_flat")
    register_task("a1_flat", A1Flat, a1_flat_cfg, "the same task, given as objects")  # a module imported twice
    assert get_task("a1_flat") is before
    with pytest.raises(LapWarpError, match="already registered with tasks.a1_flat:A1Flat"):
        register_task("a1_flat", A1Flat, lambda: a1_flat_cfg(speed=1.0), "another config")
    with pytest.raises(LapWarpError, match="give it a description"):
        register_task("a1_nameless", "tasks.a1_flat:A1Flat", "tasks.a1_flat:a1_flat_cfg")
    with pytest.raises(LapWarpError, match="unknown task 'a1_nameless'"):
        get_task("a1_nameless")


@pytest.fixture()
def registry_restored():
    """A test's registrations leave the registry as it was (other tests list its tasks)."""
    from lap_warp import registry

    before = dict(registry._TASKS)
    yield
    registry._TASKS.clear()
    registry._TASKS.update(before)


def test_a_user_task_registered_with_objects_builds_its_own_config(registry_restored):
    from tasks.a1_flat import A1Flat, a1_flat_cfg

    register_task("a1_fast_test", A1Flat, lambda: a1_flat_cfg(speed=0.5))
    entry = get_task("a1_fast_test")
    assert entry.task_class is A1Flat and entry.description == A1Flat.__doc__.strip().splitlines()[0]  # its docstring
    first, second = entry.make_cfg(), entry.make_cfg()
    assert first.commands["velocity"].params["speed"] == 0.5 and first is not second
