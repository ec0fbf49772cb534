"""Action terms as one protocol: a group of terms, one per robot, and its export."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from conftest import actor_network
from tensordict import TensorDict

from lap_warp.errors import LapWarpError
from lap_warp.mdp.actions import ActionGroup, LatentPriorAction, TorqueAction
from lap_warp.prior.autoencoder import ActionAutoencoder
from lap_warp.sim.scene import attach, compile_scene, floor_scene, load_spec

ROOT = Path(__file__).resolve().parent.parent

A1 = "robots/a1/a1.xml"


def two_latent_terms():
    torch.manual_seed(0)
    return [LatentPriorAction(ActionAutoencoder(12, 6).decoder, 6, 12, w) for w in (0.1, 0.4)]


def test_a_group_splits_the_raw_output_and_orders_the_commands():
    left, right = two_latent_terms()
    # The second robot's motors come first in the model: the group puts each command in its place.
    group = ActionGroup([left, right], [list(range(12, 24)), list(range(12))])
    assert group.raw_dim == 36 and group.action_dim == 24
    raw = 3.0 * torch.randn(50, 36)
    command = group(raw)
    assert torch.equal(command[:, 12:], left(raw[:, :18]))
    assert torch.equal(command[:, :12], right(raw[:, 18:]))


def test_a_group_refuses_actuators_it_does_not_cover_once():
    with pytest.raises(LapWarpError, match="each of the model's actuators once"):
        ActionGroup([TorqueAction(2), TorqueAction(2)], [[0, 1], [1, 2]])
    with pytest.raises(LapWarpError, match="commands 2 actuators, its robot has 3"):
        ActionGroup([TorqueAction(2)], [[0, 1, 2]])


def test_the_export_of_two_latent_terms_matches_the_pipeline(tmp_path):
    from lap_warp.output.export import export_policy, load_onnx, load_torchscript

    scene = floor_scene(load_spec(A1))
    attach(scene, A1, "trunk", "a1_0/", (0.0, -0.5, 0.27))
    attach(scene, A1, "trunk", "a1_1/", (0.0, 0.5, 0.27))
    mjm = compile_scene(scene)
    group = ActionGroup(two_latent_terms(), [list(range(12)), list(range(12, 24))])
    obs_dim = 70
    obs = TensorDict({"policy": torch.randn(3, obs_dim)}, batch_size=[3])
    policy = actor_network(obs, group.raw_dim, hidden=(16, 16))
    policy.obs_normalizer._mean.uniform_(-1, 1)
    policy.obs_normalizer._std.uniform_(0.1, 2)
    policy.eval()
    task = SimpleNamespace(sim=SimpleNamespace(mjm=mjm), action_term=group, device=torch.device("cpu"),
                           get_observations=lambda: obs)
    report = export_policy(policy, task, tmp_path)
    assert report["command_dim"] == 24
    assert report["torchscript_max_abs_error"] <= 1e-5 and report["onnx_max_abs_error"] <= 1e-5
    x = torch.randn(40, obs_dim) * 3
    with torch.no_grad():
        want = group(policy(TensorDict({"policy": x}, batch_size=[40]))).clamp(-1, 1)
    np.testing.assert_allclose(load_torchscript(tmp_path / "policy.pt")(x).numpy(), want.numpy(), atol=1e-5)
    np.testing.assert_allclose(load_onnx(tmp_path / "policy.onnx")(x).numpy(), want.numpy(), atol=1e-5)


def test_a_reference_torque_term_adds_the_demo_torque_of_the_phase(tmp_path):
    from conftest import make_task

    task = make_task("a1_flat", num_envs=4, actions={"type": "reference_torque"})
    task.reset_all()
    demo_actions = task.demo.actions
    for _ in range(3):
        phase = task.phase.clone()  # the phase of the state the policy acts on
        raw = 1.5 * torch.randn(task.num_envs, task.num_actions)
        task.step(raw)
        want = (raw.clamp(-1, 1) + demo_actions[phase]).clamp(-1, 1)
        assert torch.equal(task.applied_action, want) and torch.equal(task.sim.ctrl, want)
    assert not torch.equal(demo_actions[0], demo_actions[1])  # the bias follows the gait

    from lap_warp.output.export import export_policy

    obs = task.get_observations()
    policy = actor_network(obs, task.num_actions)
    with pytest.raises(LapWarpError, match="depends on the phase"):
        export_policy(policy, task, tmp_path)
    assert not any(tmp_path.iterdir())


def test_the_standing_torques_file_is_reproduced_and_biases_the_baseline(tmp_path):
    """robots/a1/standing_torques.json is what the tool measures; the refTorques
    baseline adds it to every command, and its export matches the pipeline."""
    import json

    from conftest import make_task

    from lap_warp.output.export import export_policy
    from lap_warp.tools import standing_torques
    saved = json.loads((ROOT / "robots/a1/standing_torques.json").read_text())
    again = standing_torques.measure("a1_flat", saved["kp"], saved["kd"], saved["seconds"])
    np.testing.assert_allclose(again["command"], saved["command"], atol=1e-6)
    calf = [saved["joint_names"].index(f"{leg}_calf_joint") for leg in ("FR", "FL", "RR", "RL")]
    assert min(saved["command"][i] for i in calf) > 0.05  # the knees carry the weight

    task = make_task("a1_flat_reftorque_style", num_envs=3)
    bias = torch.tensor(saved["command"])
    raw = 1.5 * torch.randn(task.num_envs, task.num_actions)
    task.step(raw)
    assert torch.equal(task.applied_action, (raw.clamp(-1, 1) + bias).clamp(-1, 1))
    obs = task.get_observations()
    policy = actor_network(obs, task.num_actions)
    report = export_policy(policy, task, tmp_path)
    assert report["torchscript_max_abs_error"] <= 1e-5 and report["onnx_max_abs_error"] <= 1e-5


def test_the_standing_torques_tool_writes_nothing_for_a_robot_that_falls(tmp_path):
    from lap_warp.tools import standing_torques

    out = tmp_path / "t.json"
    with pytest.raises(LapWarpError, match="falls under the PD hold"):
        standing_torques.main(["--task", "a1_flat", "--kp", "0.5", "--kd", "0.01", "--seconds", "1.5",
                               "--out", str(out)])
    assert not out.exists()


def test_the_resrl_term_adds_a_decaying_pd_pull_toward_the_demo(tmp_path):
    from conftest import make_task

    from lap_warp.output.export import export_policy
    from robots import a1

    task = make_task("a1_flat_resrl_style", num_envs=3)
    task.reset_all()
    demo_q = task.demo.pose[:, 4:]
    for progress, guidance in ((0.0, 1.0), (0.25, 0.5)):
        assert task.set_training_progress(progress) == {"guidance": guidance}
        phase, q, qd = task.phase.clone(), task.robot.joint_pos.clone(), task.robot.joint_vel.clone()
        raw = 1.5 * torch.randn(task.num_envs, task.num_actions)
        task.step(raw)
        pd = (a1.EXPERT_KP * (demo_q[phase] - q) - a1.EXPERT_KD * qd) / a1.MOTOR_GEAR
        torch.testing.assert_close(task.applied_action, (raw.clamp(-1, 1) + guidance * pd).clamp(-1, 1))
    obs = task.get_observations()
    policy = actor_network(obs, task.num_actions)
    with pytest.raises(LapWarpError, match="guidance is still on"):
        export_policy(policy, task, tmp_path)
    assert task.set_training_progress(0.5) == {"guidance": 0.0}  # half the budget: plain torque control
    raw = 1.5 * torch.randn(task.num_envs, task.num_actions)
    task.step(raw)
    assert torch.equal(task.applied_action, raw.clamp(-1, 1))
    report = export_policy(policy, task, tmp_path)
    assert report["torchscript_max_abs_error"] <= 1e-5


def test_training_decays_the_guidance_and_evaluates_with_it(tmp_path):
    import json

    from lap_warp.cli import run_training

    run = run_training(["--task", "a1_flat_resrl_style", "--device", "cpu", "--num_envs", "4",
                         "--max_iterations", "4", "--eval_every", "1", "--log_root", str(tmp_path),
                         "--set", "runner.num_steps_per_env=4", "runner.hidden_dims=[16, 16]", "eval.num_envs=2",
                         "env.episode_length=8"])
    evals = [json.loads(line) for line in (run / "eval.jsonl").read_text().splitlines()]
    # After iteration k, (k + 1) / 4 of the budget is done: guidance 1 - that / 0.5.
    assert [e["guidance"] for e in evals] == [0.5, 0.0, 0.0, 0.0]


def test_an_action_term_gets_what_it_declares_and_an_unknown_input_is_refused():
    from lap_warp.mdp.actions import ActionGroup, ActionTerm, TorqueAction, input_terms

    class Phased(TorqueAction):
        inputs = ("phase",)

    class Odd(TorqueAction):
        inputs = ("wind",)

    phased = Phased(2)
    group = ActionGroup([TorqueAction(2), phased], [[0, 1], [2, 3]])
    assert input_terms(group) == [phased] and ActionTerm.inputs == ()
    phased.set_inputs(phase=torch.tensor([3]))
    assert phased.phase.tolist() == [3]
    with pytest.raises(LapWarpError, match=r"Odd declares unknown inputs \['wind'\]; the task provides"):
        input_terms(Odd(2))
