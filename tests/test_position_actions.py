"""Position actions: a PD law at every physics sub-step (MuJoCo position servos
made from the torque motors), within the motors' torque limits, and its
applied torque recorded."""

import mujoco
import numpy as np
import pytest
import torch
from conftest import actor_network, make_task

from lap_warp.mdp.actions import pd_servos
from lap_warp.output.rollout import ctrl_limits, run_rollout
from lap_warp.sim import Sim, SimCfg
from robots.a1 import JOINT_NAMES, MODEL_XML, MOTOR_GEAR

KP, KD = 60.0, 1.5
POSITION = {"type": "position", "kp": KP, "kd": KD, "position_scale": 0.5}


def rollout(task, steps: int, raw: float = 0.0) -> dict:
    task.reset_all()
    act = lambda obs: torch.full((task.num_envs, task.num_actions), raw)  # noqa: E731
    return run_rollout(task, act, steps).arrays({})


def pd_law(record: dict, task) -> np.ndarray:
    """tau = kp (target - q) - kd qd, the target within the joint's range, tau within the motor's limit."""
    q = record["qpos"][..., task.robot.joint_qpos_ids.numpy()]
    qd = record["qvel"][..., task.robot.joint_dof_ids.numpy()]
    low, high = (t.numpy() for t in ctrl_limits(task))
    target = np.clip(record["command"], low, high)
    return np.clip(KP * (target - q) - KD * qd, -MOTOR_GEAR, MOTOR_GEAR)


def test_the_pd_term_holds_the_a1_standing_for_one_second():
    task = make_task("a1_flat", num_envs=4, actions=POSITION)
    steps = round(1.0 / task.control_dt)
    record = rollout(task, steps)
    assert not record["terminated"].any()  # no fall in one second
    height = record["qpos"][:, :, 2]
    assert height.min() > 0.22 and abs(height[-1].mean() - task.cfg.robot.standing_height) < 0.03
    np.testing.assert_allclose(record["command"], np.broadcast_to(task.robot.standing_joint_pos.numpy(),
                                                                  record["command"].shape))
    assert (np.abs(record["torque"]) <= MOTOR_GEAR + 1e-4).all() and np.abs(record["torque"]).max() > 1.0


def test_recorded_torques_are_the_pd_law_of_the_recorded_states():
    # One sub-step a control step: the recorded state is the one the law was applied to.
    task = make_task("a1_flat", num_envs=3, actions=POSITION | {"position_scale": 1.0}, sim={"decimation": 1},
                     monitor=[], style={"demo": None})  # the demo is sampled at the control rate of 5 sub-steps
    record = rollout(task, 60, raw=1.0)  # targets far from the pose, some past the joint range: limits reached
    law = pd_law(record, task)
    live = ~record["done"]
    np.testing.assert_allclose(record["torque"][live], law[live], atol=2e-3)
    assert (np.abs(law) >= MOTOR_GEAR - 1e-6).any()  # the torque limit held
    low, high = (t.numpy() for t in ctrl_limits(task))
    assert (record["command"] > high).any()  # and the joint range clipped some targets


def test_the_step_mean_force_is_the_mean_over_sub_steps():
    mjm = Sim.load(MODEL_XML)
    ids = list(range(mjm.nu))
    pd_servos(mjm, ids, KP, KD)
    assert (mjm.actuator_gear[:, 0] == 1).all() and (mjm.actuator_forcerange[:, 1] == MOTOR_GEAR).all()
    from lap_warp.sim.robot import motor_torque_limits

    assert motor_torque_limits(mjm, ids) == [MOTOR_GEAR] * len(ids)  # the servos keep the motors' limits
    three = Sim(mjm, 2, "cpu", SimCfg(decimation=3), track_force=True)
    one = Sim(mjm, 2, "cpu", SimCfg(decimation=1), track_force=True)
    target = torch.tensor(mjm.key_qpos[0, 7:], dtype=torch.float32) + 0.3
    for sim in (three, one):
        sim.ctrl[:] = target
    three.step()
    forces = []
    for _ in range(3):
        one.step()
        forces.append(one.actuator_force.clone())
    assert torch.equal(three.qpos, one.qpos)
    torch.testing.assert_close(three.force_mean, torch.stack(forces).mean(0), rtol=1e-6, atol=1e-5)
    assert not torch.allclose(forces[0], forces[2])  # the force changed within the control step


def test_servos_need_gains_and_torque_motors():
    from lap_warp.errors import LapWarpError

    mjm = Sim.load(MODEL_XML)
    with pytest.raises(LapWarpError, match="kp > 0"):
        pd_servos(mjm, [0], 0.0, 1.0)
    pd_servos(mjm, [0], KP, KD)
    with pytest.raises(LapWarpError, match="not a joint torque motor"):
        pd_servos(mjm, [0], KP, KD)  # already a servo
    assert mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_JOINT, int(mjm.actuator_trnid[0, 0])) == JOINT_NAMES[0]


def test_the_position_baseline_with_a_joint_position_prior(tmp_path):
    """Targets standing + scale x clip((1 - w) decoder(z) + w a_full), the prior
    fitted on the demo's positions normalised with the task's own pose and scale;
    the export matches the pipeline; a torque prior or another scale is refused."""
    from lap_warp.errors import LapWarpError
    from lap_warp.output.export import export_policy
    from lap_warp.prior.autoencoder import load_decoder
    from robots import a1

    task = make_task("a1_flat_position_latent", num_envs=3)
    assert task.num_actions == 6 + 12
    decoder, meta = load_decoder("robots/a1/position_prior_decoder.pt", 12)
    assert meta["field"] == "joint_pos" and meta["normalisation"]["scale"] == list(a1.POSITION_SCALE)
    raw = 2.0 * torch.randn(3, task.num_actions)
    task.step(raw)
    clipped = raw.clamp(-1, 1)
    w = task.cfg.actions.full_action_weight
    u = ((1 - w) * decoder(clipped[:, :6]) + w * clipped[:, 6:]).clamp(-1, 1)
    want = task.robot.standing_joint_pos + torch.tensor(a1.POSITION_SCALE) * u
    torch.testing.assert_close(task.applied_action, want)
    obs = task.get_observations()
    policy = actor_network(obs, task.num_actions)
    report = export_policy(policy, task, tmp_path)
    assert report["torchscript_max_abs_error"] <= 1e-5 and report["onnx_max_abs_error"] <= 1e-5

    with pytest.raises(LapWarpError, match="fitted on the demo's actions"):
        make_task("a1_flat_position_latent", num_envs=1, actions={"prior": "robots/a1/prior_decoder.pt"})
    with pytest.raises(LapWarpError, match="normalised joint positions by offset"):
        make_task("a1_flat_position_latent", num_envs=1, actions={"position_scale": 0.3})
    with pytest.raises(LapWarpError, match="fitted on the demo's joint_pos"):
        make_task("a1_flat_latent", num_envs=1, actions={"prior": "robots/a1/position_prior_decoder.pt"})


def test_the_prior_tool_checks_the_position_normalisation(tmp_path, capsys):
    from lap_warp.prior import fit as prior

    demo, out = "robots/a1/trot_demo.npz", str(tmp_path / "p.pt")
    assert prior.main(["--demo", demo, "--field", "joint_pos", "--out", out]) == 2
    assert "needs --offset" in capsys.readouterr().err
    assert prior.main(["--demo", demo, "--field", "joint_pos", "--offset", "0", "0.9", "-1.8", "--scale", "0.2",
                       "--out", out]) == 2
    assert "one value or 12" in capsys.readouterr().err
    standing = ["0", "0.9", "-1.8"] * 4
    assert prior.main(["--demo", demo, "--field", "joint_pos", "--offset", *standing, "--scale", "0.15",
                       "--out", out]) == 2  # the thighs swing 0.217 rad: beyond 0.15
    assert "widen --scale" in capsys.readouterr().err
    assert not (tmp_path / "p.pt").exists()
