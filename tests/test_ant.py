"""The Gymnasium ant: its model, the benchmark's reward, observation and healthy termination."""

import math

import mujoco
import pytest
import torch
from conftest import make_task

from lap_warp.math_utils import rpy_to_quat
from lap_warp.mdp.rewards import healthy
from lap_warp.paths import resolve_path
from robots import ant

WORLDS = 4


@pytest.fixture(scope="module")
def task():
    return make_task("ant", num_envs=WORLDS)


def test_the_model_has_the_benchmarks_motors():
    mjm = mujoco.MjModel.from_xml_path(str(resolve_path(ant.MODEL_XML)))
    assert mjm.nu == 8 and mjm.nq == 15 and mjm.nv == 14
    assert tuple(mjm.joint(int(j)).name for j in mjm.actuator_trnid[:, 0]) == ant.JOINT_NAMES
    assert set(mjm.actuator_gear[:, 0].tolist()) == {150.0}
    assert mjm.body_subtreemass[1] == pytest.approx(0.91, abs=0.01)  # spheres and capsules at density 5
    assert math.degrees(mjm.joint("ankle_1").range[0]) == pytest.approx(30.0)


def test_the_observation_leaves_out_the_planar_position(task):
    obs = task.reset_all()["policy"]
    assert obs.shape == (WORLDS, 27)
    torch.testing.assert_close(obs, torch.cat((task.sim.qpos[:, 2:], task.sim.qvel), -1))


def put_torso(task, z):
    q = task.sim.qpos.clone()
    q[:, 2] = torch.as_tensor(z)
    q[:, 3:7] = rpy_to_quat(torch.zeros(WORLDS, 3))
    task.sim.qpos.copy_(q)
    task.sim.qvel.zero_()
    task.sim.refresh_bodies()


def test_healthy_termination_fires_outside_the_benchmarks_height_range(task):
    task.reset_all()
    put_torso(task, [0.19, 0.5, 0.99, 1.05])  # the heights after the step are close to these
    task.sim.forward()
    assert healthy(task, task.robot, ant.HEALTHY_Z).tolist() == [0.0, 1.0, 1.0, 0.0]
    assert task.check_terminations().tolist() == [True, False, False, True]


def test_the_reward_is_the_benchmarks(task):
    task.reset_all()
    action = torch.linspace(-1.2, 1.2, WORLDS * 8).reshape(WORLDS, 8)
    x_before = task.sim.qpos[:, 0].clone()
    task.step(action)
    forward = (task.sim.qpos[:, 0] - x_before) / (ant.TIMESTEP * ant.FRAME_SKIP)
    z = task.sim.qpos[:, 2]
    healthy = ((z >= 0.2) & (z <= 1.0)).float()
    expected = forward + healthy - 0.5 * action.clamp(-1, 1).square().sum(-1)
    torch.testing.assert_close(task.rewards.last_values["task"], expected)


def test_the_committed_demo_is_the_experts_and_reproduces_bit_for_bit():
    """The committed gait gives the committed demo and return to the bit (deterministic classic
    MuJoCo). The documented command's seeded search, which found that gait, takes about 25 s:
    too long for the suite, it is not run here."""
    import numpy as np

    from lap_warp.prior.demos import load_demo, model_checksum
    from robots import open_loop
    from robots.ant import expert

    demo = load_demo(resolve_path("robots/ant/run_demo.npz"), joint_names=ant.JOINT_NAMES, nq=15, nv=14)
    assert demo.num_steps == 11 and demo.rate_hz == 20.0  # the paper's 11 transitions
    assert demo.metadata["model_sha256"] == model_checksum(resolve_path(ant.MODEL_XML))
    assert demo.metadata["speed_mps"] > 0.1 and demo.metadata["expert_return"] > 1000  # it walks forward, upright
    mjm = open_loop.load_model(ant)
    params = expert.GaitParams(**{k: tuple(v) if isinstance(v, list) else v for k, v in demo.metadata["params"].items()})
    again = expert.make_demo(mjm, params, "test", expert.episode_return(mjm, params))
    for key in ("qpos", "qvel", "joint_pos", "joint_vel", "trunk_height", "trunk_rpy", "base_lin_vel", "actions"):
        np.testing.assert_array_equal(getattr(again, key), getattr(demo, key), err_msg=key)
    assert again.metadata["expert_return"] == demo.metadata["expert_return"]
    assert again.metadata["speed_mps"] == demo.metadata["speed_mps"]


def test_the_latent_task_and_the_style_reward_on_the_demo():
    task = make_task("ant_latent_style", num_envs=11)
    assert task.num_actions == 4 + 8  # latent size 4 (half the action size) and the residual
    phase = torch.arange(11)
    qpos, qvel = task.demo.start_states(phase, task.sim.qpos[:, :2].clone())
    task.sim.reset(torch.ones(11, dtype=torch.bool), qpos, qvel)
    task.phase = phase
    torch.testing.assert_close(task.rewards.terms["style"](), torch.ones(11), atol=1e-4, rtol=0)
