"""CPU test fixtures: small worlds, each model built once per session
(MuJoCo Warp compiles its kernels once per model layout)."""

from __future__ import annotations

import pytest
import torch

from lap_warp.registry import get_task

NUM_ENVS = 4


def tensorboard_events(folder, **size_guidance):
    """The TensorBoard events written under ``folder``, read back (``size_guidance``: how many
    of a kind to keep, 0 for all; TensorBoard's defaults otherwise)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    return EventAccumulator(str(folder), size_guidance=size_guidance or None).Reload()


def make_task(name: str = "a1_flat", num_envs: int = NUM_ENVS, **overrides):
    from lap_warp.config import merge

    entry = get_task(name)
    cfg = merge(entry.make_cfg(), overrides) if overrides else entry.make_cfg()
    cfg.env.num_envs = num_envs
    return entry.task_class(cfg, "cpu")


@pytest.fixture(scope="session")
def a1_task():
    return make_task()


@pytest.fixture()
def fresh_a1(a1_task):
    """The session's A1 task, reset to start states."""
    a1_task.reset_all()
    return a1_task


@pytest.fixture()
def zero_action(a1_task):
    return torch.zeros(a1_task.num_envs, a1_task.num_actions)


def actor_network(obs, action_dim: int, hidden=(16,)):
    """A small rsl-rl actor over the "policy" observation, as the runner builds one (eval mode)."""
    from rsl_rl.models import MLPModel

    return MLPModel(obs, {"actor": ["policy"]}, "actor", action_dim, list(hidden), "elu", True,
                    {"class_name": "rsl_rl.modules.GaussianDistribution", "init_std": 1.0}).eval()
