"""The latent action space, the style reward, the phase and the task variants (CPU)."""

from __future__ import annotations

import math

import pytest
import torch
from conftest import make_task

from lap_warp.errors import LapWarpError
from lap_warp.mdp.actions import LatentPriorAction
from lap_warp.prior.autoencoder import ActionAutoencoder, save_prior
from lap_warp.registry import get_task, task_names


@pytest.fixture(scope="module")
def latent_style_task():
    """a1_flat_latent_style where every reset starts from a demonstration state."""
    return make_task("a1_flat_latent_style", events={"start_state": {"params": {"from_demo_prob": 1.0}}})


def demo_pose(task, phase):
    ref = task.demo
    return ref.qpos[phase], ref.qvel[phase]


def put_on_demo(task, phase: torch.Tensor) -> None:
    """Every world exactly on the demonstration state of its ``phase``."""
    qpos, qvel = task.demo.start_states(phase, task.base_pos_w[:, :2].clone())
    task.sim.reset(torch.ones(task.num_envs, dtype=torch.bool), qpos, qvel)
    task.phase = phase.clone()


# ------------------------------------------------------------- latent actions
def test_action_formula_holds_exactly():
    torch.manual_seed(0)
    decoder = ActionAutoencoder(12, 6).decoder
    term = LatentPriorAction(decoder, latent_dim=6, action_dim=12, full_action_weight=0.3)
    raw = 3.0 * torch.randn(64, 18)  # well outside [-1, 1] in places: the clip matters
    z, a_full = raw[:, :6].clamp(-1, 1), raw[:, 6:].clamp(-1, 1)
    expected = 0.7 * decoder(z) + 0.3 * a_full
    assert torch.equal(term(raw), expected)
    assert term.raw_dim == 18


def test_latent_task_applies_the_formula(latent_style_task):
    task = latent_style_task
    task.reset_all()
    assert task.num_actions == 6 + 12
    raw = 2.0 * torch.randn(task.num_envs, task.num_actions)
    task.step(raw)
    w = task.cfg.actions.full_action_weight
    expected = (1 - w) * task.action_term.decoder(raw[:, :6].clamp(-1, 1)) + w * raw[:, 6:].clamp(-1, 1)
    torch.testing.assert_close(task.applied_action, expected)
    torch.testing.assert_close(task.sim.ctrl, expected)


def test_ppo_update_leaves_decoder_unchanged(latent_style_task):
    from lap_warp.config import to_dict
    from lap_warp.learn.rl import RslRlVecEnv, Runner, runner_dict

    task = latent_style_task
    task.cfg.runner.num_steps_per_env = 4
    task.cfg.runner.hidden_dims = (32, 32)
    env = RslRlVecEnv(task, to_dict(task.cfg))
    runner = Runner(env, runner_dict(task.cfg.runner), log_dir=None, device="cpu")
    decoder_before = {k: v.clone() for k, v in task.action_term.decoder.state_dict().items()}
    actor = runner.alg.actor if hasattr(runner.alg, "actor") else runner.alg.policy
    actor_before = [p.detach().clone() for p in actor.parameters()]
    runner.learn(1)
    for k, v in task.action_term.decoder.state_dict().items():
        assert torch.equal(v, decoder_before[k]), k
    # The update did change the policy, so an unchanged decoder means something.
    assert any(not torch.equal(p, q) for p, q in zip(actor.parameters(), actor_before))


def test_mismatched_decoder_is_a_start_up_error(tmp_path):
    wrong = tmp_path / "h1_sized.pt"
    model = ActionAutoencoder(11, 5)
    save_prior(wrong, model, {"joint_names": [f"j{i}" for i in range(11)], "demo_sha256": "0", "final_loss": 0.0})
    with pytest.raises(LapWarpError, match="outputs 11 actions but the robot has 12"):
        make_task("a1_flat_latent", actions={"prior": str(wrong)})


# ------------------------------------------------------------------ the style
def test_style_is_one_on_the_reference_and_falls_with_distance(latent_style_task):
    task = latent_style_task
    phase = torch.arange(task.num_envs) * 7 % task.cycle_length
    put_on_demo(task, phase)
    torch.testing.assert_close(task.rewards.terms["style"](), torch.ones(task.num_envs), atol=1e-4, rtol=0)

    previous = task.rewards.terms["style"]()
    for offset in (0.05, 0.2, 0.5):
        qpos, qvel = task.demo.start_states(phase, task.base_pos_w[:, :2].clone())
        qpos[:, task.robot.joint_qpos_ids[0]] += offset
        task.sim.reset(torch.ones(task.num_envs, dtype=torch.bool), qpos, qvel)
        value = task.rewards.terms["style"]()
        torch.testing.assert_close(value, torch.full_like(value, math.exp(-offset)), atol=1e-4, rtol=0)
        assert (value < previous).all()
        previous = value


def test_style_compares_with_the_phase_it_is_at(latent_style_task):
    task = latent_style_task
    phase = torch.zeros(task.num_envs, dtype=torch.long)
    put_on_demo(task, phase)
    on_phase = task.rewards.terms["style"]()
    task.phase = phase + task.cycle_length // 2  # the same pose, the wrong half of the cycle
    assert (task.rewards.terms["style"]() < on_phase - 0.1).all()


def test_style_yaw_is_wrapped(latent_style_task):
    """A yaw error of 2 pi is no error."""
    task = latent_style_task
    phase = torch.zeros(task.num_envs, dtype=torch.long)
    put_on_demo(task, phase)
    on_ref = task.rewards.terms["style"]()
    task.command_dir = torch.full((task.num_envs,), 2 * math.pi)
    torch.testing.assert_close(task.rewards.terms["style"](), on_ref, atol=1e-4, rtol=0)
    task.command_dir = torch.zeros(task.num_envs)


def test_style_term_needs_a_demo():
    with pytest.raises(LapWarpError, match="style.demo"):
        make_task("a1_flat", style={"demo": None}, monitor=[], rewards={"task": 1.0, "style": 0.5})


# ------------------------------------------------------------------ the phase
def test_phase_matches_demo_states_through_resets(latent_style_task):
    task = latent_style_task
    task.reset_all()
    ref = task.demo

    def assert_on_phase(worlds):
        # joint angles of a world started from the demo are those of its phase
        torch.testing.assert_close(task.joint_pos[worlds], ref.pose[task.phase[worlds], 4:])

    assert_on_phase(torch.arange(task.num_envs))
    features = task.get_observations()["policy"][:, -2:]
    angle = 2 * math.pi * task.phase.float() / task.cycle_length
    torch.testing.assert_close(features, torch.stack((angle.sin(), angle.cos()), -1))

    start = task.phase.clone()
    zero = torch.zeros(task.num_envs, task.num_actions)
    for _ in range(3):
        task.step(zero)
    torch.testing.assert_close(task.phase, (start + 3) % task.cycle_length)

    # Knock world 0 over: its reset draws a new phase and the matching demo state.
    qpos = task.sim.qpos.clone()
    qpos[0, 2] = 0.05
    task.sim.reset(torch.arange(task.num_envs) == 0, qpos, task.sim.qvel.clone())
    before = task.phase.clone()
    _, _, done, _ = task.step(zero)
    assert bool(done[0])
    assert_on_phase(torch.tensor([0]))
    assert task.episode_length_buf[0] == 0
    others = ~done
    torch.testing.assert_close(task.phase[others], (before[others] + 1) % task.cycle_length)


def test_a_demo_drives_the_phase_alone():
    with pytest.raises(LapWarpError, match="a phase_clock with style.demo: the demonstration's cycle drives the phase"):
        make_task("a1_flat_style", commands={"phase": {"func": "phase_clock", "params": {"cycle": 10}}})
    with pytest.raises(LapWarpError, match="from_demo_prob needs style.demo"):
        make_task("a1_flat", style={"demo": None}, monitor=[], rewards={"style": None},
                  events={"start_state": {"params": {"from_demo_prob": 0.5}}})


def test_demo_rate_must_match_control_rate():
    with pytest.raises(LapWarpError, match="Hz"):
        make_task("a1_flat_style", sim={"decimation": 10})


# --------------------------------------------------------------- the variants
def weights(cfg) -> dict[str, float]:
    return {name: term.weight for name, term in cfg.rewards.items()}


def test_variants_are_registered_with_the_papers_settings():
    names = set(task_names())
    for base in ("a1_flat", "a1_flat_x2", "a1_flat_x3", "a1_flat_x4", "a1_anydir"):
        assert {base, f"{base}_style", f"{base}_latent", f"{base}_latent_style"} <= names
        style = get_task(f"{base}_style").make_cfg()
        assert style.actions.type == "torque" and weights(style) == {"task": 0.67, "style": 0.33}
        assert "phase" in style.observations.policy
        assert style.commands == get_task(base).make_cfg().commands
    expected_w = {"a1_flat": 0.1, "a1_flat_x2": 0.1, "a1_flat_x3": 0.3, "a1_flat_x4": 0.5, "a1_anydir": 0.2}
    for base, w in expected_w.items():
        cfg = get_task(f"{base}_latent_style").make_cfg()
        assert cfg.actions.type == "latent" and cfg.actions.full_action_weight == w
        assert weights(cfg) == {"task": 0.67, "style": 0.33} and "phase" in cfg.observations.policy
        assert cfg.rewards["task"].params == {"sharpness": 5.0} and cfg.rewards["style"].params == {"scale": 1.0}
    speeds = {"a1_flat": 0.23, "a1_flat_x2": 0.46, "a1_flat_x3": 0.69, "a1_flat_x4": 0.92}
    for base, speed in speeds.items():
        assert get_task(f"{base}_latent").make_cfg().commands["velocity"].params["speed"] == pytest.approx(speed)
    plain = get_task("a1_flat").make_cfg()
    assert plain.actions.type == "torque" and weights(plain) == {"task": 1.0, "style": 0.0} and "style" in plain.monitor
    assert get_task("a1_anydir").make_cfg().commands["velocity"].params["any_direction"]


def test_any_direction_draws_the_whole_circle():
    task = make_task("a1_anydir", num_envs=64)
    dirs = task.command_dir
    assert dirs.min() < -2.0 and dirs.max() > 2.0  # not just a quadrant
    torch.testing.assert_close(task.command_vel_w.norm(dim=-1), torch.full((64,), 0.23))
