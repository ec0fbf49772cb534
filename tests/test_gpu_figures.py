"""scripts/gpu_figures.py's running of stages: order, '+' groups and the time limit."""

import importlib.util
import time
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def figures():
    spec = importlib.util.spec_from_file_location("gpu_figures", ROOT / "scripts" / "gpu_figures.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def sleeper(seconds: float, record: list | None = None):
    """A job module (for run_here) whose main sleeps."""
    def main(argv):
        if record is not None:
            record.append(argv)
        time.sleep(seconds)
    return types.SimpleNamespace(__name__="sleeper", main=main)


SLEEP_PROCESS = types.SimpleNamespace(__name__="timeit")  # `python -m timeit` runs a statement in a process


def test_an_in_process_job_is_stopped_at_the_time_limit_and_later_ones_skipped(figures):
    later = []
    started = time.time()
    assert not figures.run_here("long", sleeper(30), [], deadline=time.time() + 1.5)
    assert time.time() - started < 5
    assert not figures.run_here("next", sleeper(0, later), ["x"], deadline=time.time() - 1)
    assert later == []  # past the limit, never started
    assert figures.run_here("free", sleeper(0, later), ["y"], deadline=None)
    assert later == [["y"]]


def test_parallel_jobs_still_running_at_the_limit_are_stopped(figures, tmp_path):
    quick = ("quick", SLEEP_PROCESS, ["-n", "1", "-r", "1", "pass"])
    slow = ("slow", SLEEP_PROCESS, ["-n", "1", "-r", "1", "import time; time.sleep(60)"])
    started = time.time()
    failed = figures.run_parallel([slow, quick], tmp_path, deadline=time.time() + 4)
    assert failed == 1  # the slow one, stopped; the quick one ended well
    assert time.time() - started < 20
    assert (tmp_path / "quick.log").read_text().strip()  # its output was kept
    assert figures.run_parallel([quick], tmp_path, deadline=time.time() - 1) == 1  # skipped


def test_stage_groups_are_checked(figures, tmp_path, capsys):
    with pytest.raises(SystemExit):
        figures.main(["--out", str(tmp_path), "--stages", "2m+nope"])
    assert "nope" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        figures.main(["--out", str(tmp_path), "--stages", "spread+2m", "--parallel"])
    assert "run alone" in capsys.readouterr().err
