"""The Gymnasium humanoid: its model, the benchmark's reward (centre-of-mass velocity),
observation and healthy termination, and its expert's task and contact schedule."""

import math

import mujoco
import numpy as np
import pytest
import torch
from conftest import make_task

from lap_warp.math_utils import rpy_to_quat
from lap_warp.mdp.rewards import healthy
from lap_warp.paths import resolve_path
from robots import humanoid

WORLDS = 4


@pytest.fixture(scope="module")
def task():
    return make_task("humanoid", num_envs=WORLDS)


def test_the_model_has_the_benchmarks_motors_and_mass():
    mjm = mujoco.MjModel.from_xml_path(str(resolve_path(humanoid.MODEL_XML)))
    assert mjm.nu == 17 and mjm.nq == 24 and mjm.nv == 23
    assert tuple(mjm.joint(int(j)).name for j in mjm.actuator_trnid[:, 0]) == humanoid.JOINT_NAMES
    # The benchmark's gears (100, 300, 200, 25) times its ctrl range 0.4: the same torques from [-1, 1].
    gears = dict(zip(humanoid.JOINT_NAMES, mjm.actuator_gear[:, 0].tolist()))
    assert (gears["abdomen_y"], gears["right_hip_y"], gears["left_knee"], gears["left_elbow"]) == (40, 120, 80, 10)
    assert mjm.body("torso").mass[0] == pytest.approx(8.907, abs=1e-3)  # capsules and spheres at density 1000
    assert mjm.body_subtreemass[1] == pytest.approx(42.12, abs=0.01)
    assert math.degrees(mjm.joint("right_knee").range[0]) == pytest.approx(-160.0)
    assert mjm.opt.timestep == humanoid.TIMESTEP == 0.003


def test_the_observation_leaves_out_the_planar_position(task):
    obs = task.reset_all()["policy"]
    assert obs.shape == (WORLDS, 22 + 23)
    torch.testing.assert_close(obs, torch.cat((task.sim.qpos[:, 2:], task.sim.qvel), -1))


def test_healthy_termination_fires_outside_the_benchmarks_height_range(task):
    task.reset_all()
    q = task.sim.qpos.clone()
    q[:, 2] = torch.tensor([0.99, 1.01, 1.99, 2.01])
    q[:, 3:7] = rpy_to_quat(torch.zeros(WORLDS, 3))
    task.sim.qpos.copy_(q)
    task.sim.qvel.zero_()
    task.sim.forward()
    assert healthy(task, task.robot, humanoid.HEALTHY_Z).tolist() == [0.0, 1.0, 1.0, 0.0]
    assert task.check_terminations().tolist() == [True, False, False, True]


def mass_centre_x(mjm, qpos: np.ndarray) -> np.ndarray:
    data = mujoco.MjData(mjm)
    out = []
    for q in qpos:
        data.qpos[:] = q
        mujoco.mj_kinematics(mjm, data)
        out.append(float((mjm.body_mass @ data.xipos)[0] / mjm.body_mass.sum()))
    return np.asarray(out)


def test_the_reward_is_the_benchmarks_with_the_centre_of_mass_velocity(task):
    task.reset_all()
    mjm = task.sim.mjm
    action = torch.linspace(-1.2, 1.2, WORLDS * 17).reshape(WORLDS, 17)
    # Moving forward and pitching: the centre of mass, below the torso, moves unlike it.
    qvel = task.sim.qvel.clone()
    qvel[:, 0], qvel[:, 4] = torch.tensor([0.5, 1.0, 1.5, 2.0]), 2.0
    task.sim.qvel.copy_(qvel)
    before, torso_before = mass_centre_x(mjm, task.sim.qpos.numpy()), task.sim.qpos[:, 0].clone()
    task.step(action)
    after = mass_centre_x(mjm, task.sim.qpos.numpy())
    forward = torch.as_tensor((after - before) / 0.015, dtype=torch.float32)
    torso = (task.sim.qpos[:, 0] - torso_before) / 0.015
    assert not task.terminated.any() and forward.abs().max() > 0.05
    assert (forward - torso).abs().max() > 0.05  # the centre of mass's velocity, not the torso's
    z = task.sim.qpos[:, 2]
    healthy = ((z >= 1.0) & (z <= 2.0)).float()
    # The benchmark's 0.1 * sum(ctrl^2) with its ctrl = 0.4 x ours.
    expected = 1.25 * forward + 5.0 * healthy - 0.1 * (0.4 * action.clamp(-1, 1)).square().sum(-1)
    torch.testing.assert_close(task.rewards.last_values["task"], expected, atol=2e-4, rtol=1e-4)
    torch.testing.assert_close(task.rewards.objects["task"].velocity, forward, atol=2e-4, rtol=1e-4)


def test_the_latent_variants_take_the_papers_settings():
    from lap_warp.registry import get_task

    cfg = get_task("humanoid_latent").make_cfg()
    assert cfg.actions.full_action_weight == 0.5 and cfg.runner.hidden_dims == (512, 512)
    assert get_task("ant_latent").make_cfg().actions.full_action_weight == 0.1


def test_the_experts_contact_schedule(monkeypatch):
    task = make_task("humanoid_expert", num_envs=3)
    phase = task.obs_policy.slices()["phase"]
    assert task.cycle_length == 22 and phase.stop - phase.start == 2
    task.reset_all()
    task.phase = torch.tensor([0, 5, 11])  # left stance, left stance, right stance
    weight = task.robot.weight
    forces = torch.tensor([[weight, 0.0], [weight, weight], [0.0, 0.01 * weight]])
    monkeypatch.setattr(type(task.robot), "foot_forces", property(lambda robot: forces))
    assert task.rewards.terms["gait_contact"]().tolist() == [1.0, 0.5, 0.5]  # the last: too light a touch to count


def test_the_recorder_checks_the_experts_speed(monkeypatch):
    from robots import policy_expert

    monkeypatch.setattr(policy_expert, "summarize", lambda record: {"falls": 0, "diverged": 0, "capacity_resets": 0,
                                                                   "first_episodes": {"task_return": 900.0}})
    no = np.zeros((20, 2), dtype=bool)
    record = {"forward_speed": np.concatenate((np.zeros((10, 2)), np.full((10, 2), [0.8, 1.4]))),
              "terminated": no, "nonfinite": no, "capacity_overflow": no}
    speed, stats = policy_expert.walk_check(record, 10, None, 0.1, min_speed=1.0)  # the humanoid: 1.1 m/s on average
    assert speed.tolist() == pytest.approx([0.8, 1.4]) and stats["speed_mean_mps"] == pytest.approx(1.1)
    with pytest.raises(Exception, match="under 1.2 m/s"):
        policy_expert.walk_check(record, 10, None, 0.1, min_speed=1.2)
    with pytest.raises(Exception, match="walks at 1.100 m/s, not 1.25"):  # the H1: a target speed
        policy_expert.walk_check(record, 10, 1.25, 0.1)


def test_the_recorder_may_allow_a_share_of_falls_and_cuts_from_a_world_that_stands(monkeypatch):
    from robots import policy_expert

    monkeypatch.setattr(policy_expert, "summarize", lambda record: {"falls": 1, "diverged": 0, "capacity_resets": 0,
                                                                   "first_episodes": {"task_return": 700.0}})
    no = np.zeros((20, 4), dtype=bool)
    fell = no.copy()
    fell[12, 3] = True  # world 3 falls, and it was the fastest
    record = {"forward_speed": np.concatenate((np.zeros((10, 4)), np.full((10, 4), [1.0, 1.2, 1.1, 3.0]))),
              "terminated": fell, "nonfinite": no, "capacity_overflow": no}
    with pytest.raises(Exception, match="1 of 4 worlds fell"):
        policy_expert.walk_check(record, 10, None, 0.1, min_speed=1.0)  # by default none may
    with pytest.raises(Exception, match="1 of 4 worlds fell"):
        policy_expert.walk_check(record, 10, None, 0.1, min_speed=1.0, max_fall_share=0.2)
    speed, stats = policy_expert.walk_check(record, 10, None, 0.1, min_speed=1.0, max_fall_share=0.25)
    assert stats["fell_worlds"] == 1 and stats["speed_mean_mps"] == pytest.approx(1.1)  # the three that stand
    assert int(np.nanargmax(speed)) == 1 and stats["task_return"] == 700.0  # the return counts the fall


def test_the_recorder_refuses_an_expert_that_falls(tmp_path):
    from lap_warp.cli import run_training
    from robots.humanoid import expert

    run = run_training(["--task", "humanoid_expert", "--device", "cpu", "--num_envs", "2", "--max_iterations", "1",
                         "--set", "runner.num_steps_per_env=4", "runner.hidden_dims=[16, 16]", "eval.num_envs=0",
                         "--log_root", str(tmp_path)])
    out = tmp_path / "demo.npz"
    with pytest.raises(Exception, match="the expert does not walk"):  # it falls within a second
        expert.main(["--checkpoint", str(run), "--out", str(out), "--device", "cpu", "--worlds", "2",
                     "--steps", "120", "--settle", "20"])
    assert not out.exists()


def test_the_committed_demo_is_one_cycle_of_a_running_expert_that_fits_the_robot():
    from lap_warp.prior.demos import load_demo, model_checksum
    from tasks.gym import HUMANOID_GAIT_CYCLE

    demo = load_demo(resolve_path("robots/humanoid/run_demo.npz"), joint_names=humanoid.JOINT_NAMES, nq=24, nv=23)
    assert demo.num_steps == HUMANOID_GAIT_CYCLE  # one whole cycle of the expert's clock, the paper's 22
    assert demo.rate_hz == pytest.approx(1.0 / (humanoid.TIMESTEP * humanoid.FRAME_SKIP))
    meta = demo.metadata
    assert meta["model_sha256"] == model_checksum(resolve_path(humanoid.MODEL_XML))
    rollout = meta["rollout"]  # the recorder's check: 64 worlds, 1000 steps, none diverged or fell, 1 m/s or more
    assert rollout["worlds"] >= 64 and rollout["diverged"] == rollout["capacity_resets"] == rollout["fell_worlds"] == 0
    assert rollout["speed_mean_mps"] >= 1.0 and meta["expert_return"] == pytest.approx(rollout["task_return"])
    assert np.abs(demo.actions).max() <= 1.0


def test_the_committed_prior_is_fitted_on_the_demo_and_the_style_reward_is_one_on_it():
    from lap_warp.prior.autoencoder import load_decoder
    from lap_warp.prior.demos import file_checksum

    _, meta = load_decoder(resolve_path("robots/humanoid/prior_decoder.pt"), action_dim=17, joint_names=humanoid.JOINT_NAMES)
    assert meta["latent_dim"] == 8 and meta["final_mse"] < 1e-4
    assert meta["demo_sha256"] == file_checksum(resolve_path("robots/humanoid/run_demo.npz"))
    task = make_task("humanoid_latent_style", num_envs=22)
    assert task.num_actions == 8 + 17 and task.cycle_length == 22  # latent size 8 and the full-space residual
    phase = torch.arange(22)
    start_qpos, start_qvel = task.demo.start_states(phase, task.sim.qpos[:, :2].clone())
    task.sim.reset(torch.ones(22, dtype=torch.bool), start_qpos, start_qvel)
    task.sim.refresh_bodies()
    task.phase = phase
    torch.testing.assert_close(task.rewards.terms["style"](), torch.ones(22), atol=1e-4, rtol=0)
    _, reward, _, _ = task.step(torch.zeros(22, task.num_actions))
    assert torch.isfinite(reward).all()
