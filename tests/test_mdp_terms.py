"""Observations and terminations declared as term lists in the config."""

import pytest
import torch
from conftest import make_task

from lap_warp.errors import LapWarpError


@pytest.fixture(scope="module")
def task():
    # The A1's policy terms plus a scaled, clipped copy of the base height, and one noisy one.
    extra = {"height_x10": {"func": "base_height", "scale": 10.0, "clip": 2.5},
             "noisy_height": {"func": "base_height", "noise": 0.01}}
    return make_task("a1_flat", num_envs=4, observations={"policy": extra})


def test_the_groups_are_their_terms_side_by_side(task):
    task.reset_all()
    obs = task.get_observations()
    robot = task.robot
    names = list(task.cfg.observations.policy)
    assert names[:5] == ["base_height", "base_quat", "joint_pos", "dof_vel", "command"]
    assert names[5:] == ["height_x10", "noisy_height"]
    z = robot.base.pos_w[:, 2:3]
    want = torch.cat((z, robot.base.quat_w, robot.joint_pos - robot.standing_joint_pos, task.sim.qvel,
                      task.command_vel_w, (10 * z).clamp(-2.5, 2.5)), dim=-1)
    policy = obs["policy"]
    assert policy.shape[1] == want.shape[1] + 1 == 1 + 4 + 12 + 18 + 2 + 1 + 1
    torch.testing.assert_close(policy[:, :-1], want)
    noise = policy[:, -1:] - z
    assert noise.abs().max() <= 0.01 and noise.abs().max() > 0
    # The critic: the policy's terms, then the privileged foot forces (none at an episode's start).
    assert obs["critic"].shape[1] == policy.shape[1] + 4 and (obs["critic"][:, -4:] == 0).all()


def test_terminations_are_any_of_their_terms(task):
    task.reset_all()
    low = task.sim.qpos.clone()
    low[0, 2] = 0.1  # below the A1's 0.19 m
    task.sim.qpos.copy_(low)
    fell = task.check_terminations()
    assert fell.tolist() == [True, False, False, False]
    assert set(task.cfg.terminations) == {"base_low", "base_tilted"}


@pytest.mark.parametrize("observations, message", [
    ({"policy": {"x": {"func": "warp_drive"}}}, "observations.policy.x: unknown observation term 'warp_drive'"),
    ({"policy": {"x": {"func": "base_height", "params": {"gain": 2}}}}, "bad parameters"),
    ({"policy": {"x": {"func": "base_height", "robot": "h1"}}}, "unknown robot 'h1'; the task's robots: \\['a1'\\]"),
])
def test_a_bad_term_is_a_start_up_error(observations, message):
    with pytest.raises(LapWarpError, match=message):
        make_task("a1_flat", num_envs=2, observations=observations)


def test_a_bad_termination_is_a_start_up_error():
    with pytest.raises(LapWarpError, match="terminations.low: bad parameters"):
        make_task("a1_flat", num_envs=2, terminations={"low": {"func": "base_below"}})  # min_height missing
