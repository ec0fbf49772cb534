"""The A1 tasks step exactly as they did when tests/data/golden_steps.npz was
recorded: observations, reward terms, dones and ctrl, bit for bit on the CPU."""

import numpy as np
import pytest

from tests.golden_steps import GOLDEN, TASKS, record


@pytest.fixture(scope="module")
def golden():
    return np.load(GOLDEN)


@pytest.mark.parametrize("name", TASKS)
def test_steps_reproduce_the_golden_file(name, golden):
    now = record(name)
    want = {k: golden[k] for k in golden.files if k.startswith(f"{name}/")}
    assert sorted(now) == sorted(want)
    dones = want[f"{name}/done"]
    assert dones.any() and not dones.all()  # the 40 steps include resets
    for key, value in want.items():
        assert now[key].dtype == value.dtype and now[key].shape == value.shape, key
        np.testing.assert_array_equal(now[key], value, err_msg=key)
