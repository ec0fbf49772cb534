"""A task of two A1s in one world, acting through one policy: one latent term
per robot side by side, observations and terminations per robot."""

import dataclasses

import pytest
import torch
from conftest import actor_network

from lap_warp.output.rollout import run_rollout
from lap_warp.task_cfg import ObsTermCfg, TermCfg, legged_policy_terms
from robots import a1
from tasks.a1_flat import A1Flat, a1_flat_cfg, a1_robot_cfg

ROBOTS = {"left": (0.0, -0.5, 0.0), "right": (0.0, 0.5, 0.0)}


def two_a1_cfg():
    cfg = a1_flat_cfg(latent=True, style=True)
    cfg.robots = {name: dataclasses.replace(a1_robot_cfg(), name=name, spawn_pos=pos) for name, pos in ROBOTS.items()}
    per_robot = {k: v for k, v in legged_policy_terms().items() if k != "command"}
    cfg.observations.policy = {f"{name}_{k}": dataclasses.replace(v, robot=name)
                               for name in ROBOTS for k, v in per_robot.items()}
    cfg.observations.policy |= {"command": ObsTermCfg("command_velocity", robot="left"),
                                "phase": ObsTermCfg("phase", robot="left")}
    cfg.observations.privileged = {f"{name}_feet": ObsTermCfg("foot_contact_forces", robot=name) for name in ROBOTS}
    cfg.terminations = {f"{name}_low": TermCfg("base_below", robot=name, params={"min_height": a1.MIN_TRUNK_HEIGHT})
                        for name in ROBOTS}
    cfg.env.num_envs = 3
    return cfg


@pytest.fixture(scope="module")
def task():
    return A1Flat(two_a1_cfg(), "cpu")


def test_one_policy_acts_for_both_robots(task):
    left, right = task.robots["left"], task.robots["right"]
    assert task.sim.mjm.nu == 24 and task.num_actions == 2 * (6 + 12)  # a latent term each
    assert left.actuator_ids.tolist() == list(range(12)) and right.actuator_ids.tolist() == list(range(12, 24))
    task.reset_all()
    raw = 2.0 * torch.randn(task.num_envs, task.num_actions)
    task.step(raw)
    left_term, right_term = task.action_term.terms
    torch.testing.assert_close(task.sim.ctrl[:, left.actuator_ids], left_term(raw[:, :18]))
    torch.testing.assert_close(task.sim.ctrl[:, right.actuator_ids], right_term(raw[:, 18:]))
    # Each starts where it was spawned, a metre apart.
    gap = right.base.pos_w[:, 1] - left.base.pos_w[:, 1]
    assert torch.allclose(gap, torch.ones_like(gap), atol=0.05)


def test_observations_and_falls_per_robot(task):
    obs = task.reset_all()
    per_robot = 1 + 4 + 12 + 18
    assert obs["policy"].shape == (task.num_envs, 2 * per_robot + 2 + 2)
    assert obs["critic"].shape[1] == obs["policy"].shape[1] + 2 * 4
    q = task.sim.qpos.clone()
    q[1, task.robots["right"].base.qpos_adr + 2] = 0.1  # only the right robot of world 1 is down
    task.sim.qpos.copy_(q)
    assert task.check_terminations().tolist() == [False, True, False]


def test_it_rolls_out_with_resets_and_records_both(task):
    task.reset_all()
    record = run_rollout(task, lambda obs: 3.0 * torch.randn(task.num_envs, task.num_actions), 60).arrays({})
    assert record["done"].any()  # random torques: falls and resets
    assert record["command"].shape == (60, task.num_envs, 24)
    assert list(record["joint_names"][:2]) == ["left/FR_hip_joint", "left/FR_thigh_joint"]
    assert list(record["joint_names"][12:13]) == ["right/FR_hip_joint"]
    assert 0.0 <= record["reward_style"].min() and record["reward_style"].max() <= 1.0


def test_a_group_of_reference_terms_gets_the_phase_and_refuses_export(tmp_path):
    from lap_warp.errors import LapWarpError
    from lap_warp.output.export import export_policy

    cfg = two_a1_cfg()
    cfg.actions.type = "reference_torque"
    task = A1Flat(cfg, "cpu")
    task.reset_all()
    phase = task.phase.clone()
    raw = 1.5 * torch.randn(task.num_envs, task.num_actions)
    task.step(raw)
    torques = task.demo.actions[phase]
    for k, robot in enumerate(task.robots.values()):  # each robot's slice, biased at the phase it acted in
        want = (raw[:, 12 * k : 12 * (k + 1)].clamp(-1, 1) + torques).clamp(-1, 1)
        assert torch.equal(task.sim.ctrl[:, robot.actuator_ids], want)
    policy = actor_network(task.get_observations(), task.num_actions)
    with pytest.raises(LapWarpError, match="depends on the phase"):
        export_policy(policy, task, tmp_path)
    assert not any(tmp_path.iterdir())


def test_generic_reward_terms_per_robot_and_their_mean(task):
    from lap_warp.mdp.reward_manager import RewardManager

    task.reset_all()
    manager = RewardManager(task, {"torque_l2": -1.0, "left/torque_l2": -1.0, "right/torque_l2": -1.0})
    ctrl = torch.zeros(task.num_envs, 24)
    ctrl[:, :12] = 0.5  # the left robot's motors only
    task.sim.ctrl.copy_(ctrl)
    left, right, mean = (manager.terms[n]() for n in ("left/torque_l2", "right/torque_l2", "torque_l2"))
    torch.testing.assert_close(left, torch.full((task.num_envs,), 3.0))
    torch.testing.assert_close(right, torch.zeros(task.num_envs))
    torch.testing.assert_close(mean, (left + right) / 2)
    with pytest.raises(Exception, match=r"rewards.middle/torque_l2: unknown robot .middle.; the task.s robots: \[.left., .right.\]"):
        RewardManager(task, {"middle/torque_l2": 1.0})
