"""Every registered task's config round-trips through YAML (as config.yaml holds
it), without building the task; one task per task class, rebuilt from its YAML,
steps as the registered one does."""

import pytest
import torch
import yaml

from lap_warp.config import from_dict, to_dict
from lap_warp.registry import get_task, task_names
from lap_warp.task_cfg import TaskCfg
from tests.golden_steps import TASKS as ONE_PER_CLASS


def through_yaml(cfg):
    return from_dict(TaskCfg, yaml.safe_load(yaml.safe_dump(to_dict(cfg), sort_keys=False)))


def test_every_registered_config_round_trips_through_yaml():
    names = task_names()
    assert len(names) > 40
    for name in names:
        cfg = get_task(name).make_cfg()
        back = through_yaml(cfg)
        assert to_dict(back) == to_dict(cfg), name
        assert type(back.rewards["task"]) is type(cfg.rewards["task"]), name  # terms stay term configs


def test_a_whole_config_replaces_the_defaults_terms():
    cfg = get_task("ant").make_cfg()  # its policy terms are not the default legged ones
    assert "base_quat" in TaskCfg().observations.policy and "base_quat" not in cfg.observations.policy
    assert set(through_yaml(cfg).observations.policy) == set(cfg.observations.policy)


@pytest.mark.parametrize("name", ["a1_flat_latent_style", "h1_expert", "a1x2_rod_latent_style", "humanoid_latent_style"])
def test_a_task_rebuilt_from_its_yaml_steps_the_same(name):
    assert name in ONE_PER_CLASS
    entry = get_task(name)
    cfg = entry.make_cfg()
    cfg.env.num_envs = 2
    tasks = [entry.task_class(c, "cpu") for c in (cfg, through_yaml(cfg))]
    action = torch.linspace(-0.5, 0.5, 2 * tasks[0].num_actions).reshape(2, -1)
    first = [t.get_observations()["policy"] for t in tasks]
    torch.testing.assert_close(first[0], first[1], rtol=0, atol=0)
    stepped = [t.step(action) for t in tasks]
    torch.testing.assert_close(stepped[0][0]["critic"], stepped[1][0]["critic"], rtol=0, atol=0)
    torch.testing.assert_close(stepped[0][1], stepped[1][1], rtol=0, atol=0)
