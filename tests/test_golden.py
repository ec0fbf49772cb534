"""The tasks (one per task class) step exactly as they did when tests/data/golden_steps.npz was
recorded: observations, reward terms, dones and ctrl, bit for bit on the CPU
(recorded and reproduced in processes of their own: tests/golden_steps.py)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.golden_steps import GOLDEN, TASKS

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def golden():
    return np.load(GOLDEN)


@pytest.fixture(scope="module")
def now(tmp_path_factory):
    path = tmp_path_factory.mktemp("golden") / "now.npz"
    done = subprocess.run([sys.executable, "-m", "tests.golden_steps", "--out", str(path)], cwd=ROOT,
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    return np.load(path)


@pytest.mark.parametrize("name", TASKS)
def test_steps_reproduce_the_golden_file(name, golden, now):
    want = {k: golden[k] for k in golden.files if k.startswith(f"{name}/")}
    assert sorted(k for k in now.files if k.startswith(f"{name}/")) == sorted(want)
    dones = want[f"{name}/done"]
    assert dones.any() and not dones.all()  # the 40 steps include resets
    for key, value in want.items():
        assert now[key].dtype == value.dtype and now[key].shape == value.shape, key
        np.testing.assert_array_equal(now[key], value, err_msg=key)
