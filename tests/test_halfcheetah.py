"""The Gymnasium half-cheetah: its model, the benchmark's reward, observation, start states and episodes."""

import mujoco
import numpy as np
import pytest
import torch
from conftest import make_task

from lap_warp.paths import resolve_path
from robots import halfcheetah as hc

WORLDS = 4


@pytest.fixture(scope="module")
def task():
    return make_task("halfcheetah", num_envs=WORLDS, env={"episode_length": 12})


def test_the_model_has_the_benchmarks_motors_and_mass():
    mjm = mujoco.MjModel.from_xml_path(str(resolve_path(hc.MODEL_XML)))
    assert mjm.nu == 6 and mjm.nq == mjm.nv == 9
    names = [mjm.joint(int(j)).name for j in mjm.actuator_trnid[:, 0]]
    assert tuple(names) == hc.JOINT_NAMES
    assert mjm.actuator_gear[:, 0].tolist() == [120, 90, 60, 120, 60, 30]
    assert mjm.body_subtreemass[1] == pytest.approx(14.0, abs=1e-3)
    assert mjm.opt.timestep == hc.TIMESTEP
    assert {mjm.geom(g).type.item() for g in range(1, mjm.ngeom)} == {int(mujoco.mjtGeom.mjGEOM_CAPSULE)}


def test_start_states_are_the_pose_plus_the_benchmarks_noise(task):
    task.reset_all(keep_place=False)
    q, v = task.sim.qpos, task.sim.qvel
    assert (q.abs() <= hc.RESET_NOISE + 1e-6).all() and (v.abs() <= hc.RESET_NOISE + 1e-6).all()
    assert q.std() > 0.02 and v.std() > 0.02  # noise on every coordinate, not only the joints


def test_the_observation_leaves_out_the_forward_position(task):
    task.reset_all()
    obs = task.get_observations()["policy"]
    torch.testing.assert_close(obs, torch.cat((task.sim.qpos[:, 1:], task.sim.qvel), -1))


def test_the_reward_is_the_benchmarks(task):
    task.reset_all()
    action = torch.linspace(-1.5, 1.5, WORLDS * 6).reshape(WORLDS, 6)
    x_before = task.sim.qpos[:, 0].clone()
    _, reward, _, _ = task.step(action)
    forward = (task.sim.qpos[:, 0] - x_before) / (hc.TIMESTEP * hc.FRAME_SKIP)
    ctrl = action.clamp(-1, 1).square().sum(-1)
    torch.testing.assert_close(task.rewards.last_values["task"], forward - 0.1 * ctrl)
    torch.testing.assert_close(reward, task.rewards.last_values["task"])  # weight 1, the only term


def test_episodes_end_only_at_the_time_out(task):
    task.reset_all()
    ends = []
    for _ in range(12):
        _, _, done, _ = task.step(3.0 * torch.randn(WORLDS, 6))  # however it moves, it never "falls"
        ends.append((bool(done.any()), bool(task.terminated.any())))
    assert ends[:-1] == [(False, False)] * 11 and ends[-1] == (True, False)
    assert bool(task.time_out.all())
    np.testing.assert_array_equal(task.episode_steps.numpy(), 0)


def test_the_committed_demo_is_one_cycle_of_the_expert_and_fits_the_robot():
    from lap_warp.prior.demos import load_demo, model_checksum

    demo = load_demo(resolve_path("robots/halfcheetah/run_demo.npz"), joint_names=hc.JOINT_NAMES, nq=9, nv=9)
    assert demo.num_steps == 5 and demo.rate_hz == 20.0  # the paper's 5 transitions
    assert demo.metadata["model_sha256"] == model_checksum(resolve_path(hc.MODEL_XML))
    assert demo.metadata["expert_return"] > 0 and demo.metadata["speed_mps"] > 0.5  # it runs forward
    assert np.abs(demo.actions).max() <= 1.0


def test_the_documented_command_makes_the_committed_demo_bit_for_bit(tmp_path):
    """``python -m robots.halfcheetah.expert --out robots/halfcheetah/run_demo.npz --overwrite``
    (here with another --out), its grid search included (about 5 s): the committed gait, return
    and arrays, to the bit. The recorder is deterministic classic MuJoCo, its solver settings
    the model file's (their checksum is in the demo) and recorded with it."""
    from lap_warp.prior.demos import load_demo
    from robots.halfcheetah import expert

    demo = load_demo(resolve_path("robots/halfcheetah/run_demo.npz"))
    out = tmp_path / "run_demo.npz"
    expert.main(["--out", str(out)])
    again = load_demo(out)
    for key in ("qpos", "qvel", "joint_pos", "joint_vel", "trunk_height", "trunk_rpy", "base_lin_vel", "actions"):
        np.testing.assert_array_equal(getattr(again, key), getattr(demo, key), err_msg=key)
    for key in ("params", "expert_return", "speed_mps", "freq_hz", "model_sha256"):
        assert again.metadata[key] == demo.metadata[key], key
    assert again.metadata["command"] == f"python -m robots.halfcheetah.expert --out {out}"
    sim = again.metadata["sim"]
    assert (sim["engine"], sim["timestep"], sim["frame_skip"]) == ("classic MuJoCo", 0.01, 5)
    assert (sim["integrator"], sim["iterations"], sim["ls_iterations"]) == ("mjINT_EULER", 100, 50)


def test_the_style_reward_is_one_on_the_demos_states():
    task = make_task("halfcheetah_latent_style", num_envs=5)
    demo = task.demo
    phase = torch.arange(5)
    task.sim.reset(torch.ones(5, dtype=torch.bool), demo.qpos[phase], demo.qvel[phase])
    task.phase = phase
    torch.testing.assert_close(task.rewards.terms["style"](), torch.ones(5), atol=1e-4, rtol=0)
    assert task.num_actions == 3 + 6  # latent size 3 (half the action size) and the residual
