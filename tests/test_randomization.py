"""Randomisation events (lap_warp.mdp.randomization): each draw lands in the model per world,
within its range, independently across worlds and only in the worlds asked; the action
path's delay and strength reach ctrl; mass and COM draws change the dynamics and the
derived constants, as classic MuJoCo's mj_setConst computes them."""

from __future__ import annotations

import copy
import math
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest
import torch
import warp as wp

from lap_warp.errors import LapWarpError
from lap_warp.registry import get_task
from lap_warp.task_cfg import EventTermCfg, ObsTermCfg, randomization_events

N = 6
MASK = torch.tensor([True, False, True, True, False, True])


class CountingEvent:
    """An interval event that records the worlds it is called for, control step by control step."""

    def __init__(self, cfg, task):
        self.calls: list[torch.Tensor] = []

    def __call__(self, mask):
        self.calls.append(mask.clone())


def _build(name: str, events: dict, privileged: bool = True):
    entry = get_task(name)
    cfg = entry.make_cfg()
    cfg.env.num_envs = N
    cfg.events = {"start_state": cfg.events["start_state"]} | events
    if privileged:
        cfg.observations.privileged = {"randomization": ObsTermCfg("randomization_params")}
    cfg.observations.policy["noisy_height"] = ObsTermCfg("base_height", noise=0.05, noise_type="gaussian")
    return entry.task_class(cfg, "cpu")


@pytest.fixture(scope="module")
def torque_task():
    """The A1 (torque) with every draw at resets, so that a test can draw for a mask."""
    return _build("a1_flat", {
        "contact": EventTermCfg("contact_friction", params={"friction_range": [0.4, 1.3]}),
        "ground": EventTermCfg("ground_friction", params={"scale_range": [0.5, 0.9]}),
        "mass": EventTermCfg("base_mass", params={"added_range": [-1.0, 2.0]}),
        "com": EventTermCfg("base_com", params={"offset_range": [[-0.05, 0.05], [-0.02, 0.02], [0.0, 0.03]]}),
        "strength": EventTermCfg("motor_strength", params={"scale_range": [0.8, 1.2]}),
        "latency": EventTermCfg("action_latency", params={"steps_range": [0, 2]}),
        "push": EventTermCfg("push_base", "interval", (0.5, 0.5), {"velocity": 1.0}),
    })


@pytest.fixture(scope="module")
def position_task():
    """The A1 holding joint targets (it stands through a run of zero actions): the PD gains,
    a start-up friction draw and a counting interval event."""
    events = {k: v for k, v in randomization_events(position=True).items() if k in ("friction", "pd_gains")}
    events["count"] = EventTermCfg("tests.test_randomization:CountingEvent", "interval", (0.035, 0.065))
    return _build("a1_flat_position", events)


def _draw(task, name: str, read):
    """The values ``read()`` [N, ...] before and after the event ``name`` draws for MASK."""
    before = read().clone()
    task.events.terms[name](MASK)
    return before, read().clone()


def _check(before, after, low, high):
    """Only the masked worlds changed, each within [low, high], not all alike."""
    torch.testing.assert_close(after[~MASK], before[~MASK], rtol=0, atol=0)
    drawn = after[MASK]
    assert (drawn != before[MASK]).any(-1).all() if drawn.dim() > 1 else (drawn != before[MASK]).all()
    assert (drawn >= low - 1e-6).all() and (drawn <= high + 1e-6).all()
    assert drawn.reshape(drawn.shape[0], -1).unique(dim=0).shape[0] == drawn.shape[0]  # independent across worlds


def test_friction_draws_land_in_the_feet_and_the_floor_per_world(torque_task):
    t = torque_task
    plane = int(np.flatnonzero(t.sim.mjm.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)[0])
    feet = t.foot_geom_ids
    before, after = _draw(t, "contact", lambda: t.sim.geom_friction[:, feet + [plane], 0])
    _check(before[:, :1], after[:, :1], 0.4, 1.3)
    assert (after[MASK] == after[MASK][:, :1]).all()  # the feet and the floor: one coefficient, the contact's
    base = float(t.sim.mjm.geom_friction[plane, 0])
    before, after = _draw(t, "ground", lambda: t.sim.geom_friction[:, plane, 0])
    _check(before, after, 0.5 * base, 0.9 * base)
    assert t.sim.geom_friction.shape[0] == N and t.sim.model.geom_friction.shape[0] == N


def _classic_constants(mjm, mass, ipos):
    """Classic MuJoCo's set_const for one world's base mass and COM."""
    model = copy.copy(mjm)
    model.body_mass[:] = mass
    model.body_ipos[:] = ipos
    mujoco.mj_setConst(model, mujoco.MjData(model))
    return model


def test_mass_and_com_draws_land_per_world_and_the_derived_constants_follow(torque_task):
    t = torque_task
    trunk = t.robot.trunk_id
    mass0, ipos0 = float(t.sim.mjm.body_mass[trunk]), t.sim.mjm.body_ipos[trunk]
    mass = t.sim.per_world("body_mass")
    ipos = t.sim.per_world("body_ipos")
    before, after = _draw(t, "mass", lambda: mass[:, trunk])
    _check(before, after, mass0 - 1.0, mass0 + 2.0)
    before, after = _draw(t, "com", lambda: ipos[:, trunk] - torch.tensor(ipos0, dtype=torch.float32))
    _check(before, after, torch.tensor([-0.05, -0.02, 0.0]), torch.tensor([0.05, 0.02, 0.03]))
    subtree = wp.to_torch(t.sim.model.body_subtreemass)
    total0 = float(t.sim.mjm.body_subtreemass[0])
    torch.testing.assert_close(subtree[:, 0], total0 + mass[:, trunk] - mass0)
    g = float(-t.sim.mjm.opt.gravity[2])  # the robot's weight per world, the cost of transport's
    torch.testing.assert_close(t.robot.world_weights(), (t.robot.weight / g + mass[:, trunk] - mass0) * g)
    for w in (0, 1, 2):  # a masked world, an unmasked one: each as classic MuJoCo derives it
        ref = _classic_constants(t.sim.mjm, mass[w].double().numpy(), ipos[w].double().numpy())
        np.testing.assert_allclose(subtree[w].numpy(), ref.body_subtreemass, rtol=1e-5)
        np.testing.assert_allclose(wp.to_torch(t.sim.model.dof_invweight0)[w].numpy(), ref.dof_invweight0,
                                   rtol=2e-3)
        np.testing.assert_allclose(wp.to_torch(t.sim.model.body_invweight0)[w].numpy(), ref.body_invweight0,
                                   rtol=2e-3, atol=1e-6)


def test_mass_and_com_change_the_dynamics(torque_task):
    t = torque_task
    trunk = t.robot.trunk_id
    mass, ipos = t.sim.per_world("body_mass"), t.sim.per_world("body_ipos")
    mass[:, trunk] = float(t.sim.mjm.body_mass[trunk])
    ipos[:, trunk] = torch.tensor(t.sim.mjm.body_ipos[trunk], dtype=torch.float32)
    t.sim.geom_friction[:] = torch.tensor(t.sim.mjm.geom_friction, dtype=torch.float32)  # the friction as built
    mass[1, trunk] += 1.0  # world 1: a kilogram more; world 2: the base's COM 3 cm forward; the rest as built
    ipos[2, trunk, 0] += 0.03
    t.sim.recompute_constants()
    every = torch.ones(N, dtype=torch.bool)
    qpos = t.sim.default_qpos.expand(N, -1).clone()
    t.sim.reset(every, qpos, torch.zeros(N, t.sim.mjm.nv))
    t.sim.refresh_bodies()
    for w in range(3):  # the whole robot's centre of mass, as classic MuJoCo puts it
        ref = _classic_constants(t.sim.mjm, mass[w].double().numpy(), ipos[w].double().numpy())
        d = mujoco.MjData(ref)
        d.qpos[:] = qpos[w].double().numpy()
        mujoco.mj_forward(ref, d)
        np.testing.assert_allclose(t.sim.subtree_com[w, 0].numpy(), d.subtree_com[0], atol=1e-5)
    assert (t.sim.subtree_com[1:3, 0] - t.sim.subtree_com[0, 0]).abs().amax(-1).min() > 1e-3
    t.sim.ctrl.zero_()
    for _ in range(8):  # the limp robot drops onto its feet: the contacts carry the weight
        t.sim.step()
    vel = t.sim.qvel[:, :6]
    torch.testing.assert_close(vel[3:], vel[:1].expand(N - 3, -1), rtol=0, atol=1e-5)  # the same world
    assert (vel[1:3] - vel[0]).abs().amax(-1).min() > 1e-3  # heavier, or balanced elsewhere: not the same


def test_motor_strength_scales_the_torque_and_latency_delays_the_command(torque_task):
    t = torque_task
    t.reset_all()
    strength, latency = t.events.terms["strength"], t.events.terms["latency"]
    assert set(latency.delay.tolist()) <= {0, 1, 2} and latency.delay.unique().numel() > 1
    before, after = _draw(t, "strength", lambda: strength.scale)
    _check(before, after, 0.8, 1.2)
    latency.delay = torch.tensor([0, 1, 2, 0, 1, 2])  # each delay twice, whatever was drawn
    gen = torch.Generator().manual_seed(1)
    sent = [0.5 * (2 * torch.rand(N, t.num_actions, generator=gen) - 1) for _ in range(5)]
    for step, action in enumerate(sent):
        t.step(action)
        for w in range(N):
            k = int(latency.delay[w])
            want = sent[max(step - k, 0)][w] * strength.scale[w]
            torch.testing.assert_close(t.sim.ctrl[w], want, msg=f"world {w}, delay {k}, step {step}")
    # The actuators apply what ctrl says: |command| < 1, no clip, force = ctrl (torque = gear x force).
    torch.testing.assert_close(t.sim.actuator_force, t.sim.ctrl)


def test_pd_gains_land_in_the_servos_per_world_and_scale_their_force(position_task):
    t = position_task
    gain, bias = t.sim.per_world("actuator_gainprm"), t.sim.per_world("actuator_biasprm")
    kp0 = torch.tensor(t.sim.mjm.actuator_gainprm[:, 0], dtype=torch.float32)
    kd0 = torch.tensor(-t.sim.mjm.actuator_biasprm[:, 2], dtype=torch.float32)
    before, after = _draw(t, "pd_gains", lambda: torch.cat((gain[:, :, 0] / kp0, -bias[:, :, 2] / kd0), -1))
    _check(before, after, 0.9, 1.1)
    torch.testing.assert_close(bias[:, :, 1], -gain[:, :, 0])
    every = torch.ones(N, dtype=torch.bool)
    t.sim.reset(every, t.sim.default_qpos.expand(N, -1).clone(), torch.zeros(N, t.sim.mjm.nv))
    t.sim.ctrl.copy_(t.robot.joint_pos + 0.01)  # 0.01 rad from every joint, at rest
    t.sim.forward()
    torch.testing.assert_close(t.sim.actuator_force, 0.01 * gain[:, :, 0], rtol=1e-3, atol=1e-5)


def test_an_interval_event_fires_per_world_at_the_intervals_it_says_and_startup_draws_stay(position_task):
    t = position_task
    friction = t.sim.geom_friction[:, t.foot_geom_ids[0], 0].clone()
    assert ((friction >= 0.5) & (friction <= 1.25)).all() and friction.unique().numel() == N  # at start-up
    t.reset_all()
    counter = t.events.terms["count"]
    counter.calls.clear()
    dones = []
    for _ in range(30):
        dones.append(t.step(torch.zeros(N, t.num_actions))[2])
    assert not torch.stack(dones).any()  # standing: no reset restarts a clock
    fired = torch.stack(counter.calls)  # [steps, N]: the worlds the event was called for
    assert fired.shape == (30, N)
    assert not (fired == fired[:, :1]).all()  # per world, not all at once
    for w in range(N):
        steps = torch.nonzero(fired[:, w]).flatten().tolist()
        gaps = [b - a for a, b in zip([-1] + steps, steps)]
        # 0.035 to 0.065 s at 0.01 s a control step: due after 4 to 7 steps, again and again.
        assert len(steps) >= 4 and all(math.ceil(0.035 / 0.01) <= g <= math.ceil(0.065 / 0.01) for g in gaps), gaps
    torch.testing.assert_close(t.sim.geom_friction[:, t.foot_geom_ids[0], 0], friction)  # resets keep start-up draws


def test_a_push_kicks_only_the_worlds_it_is_due_in(torque_task):
    t = torque_task
    before = t.sim.qvel.clone()
    t.events.terms["push"](MASK)
    kick = t.sim.qvel - before
    assert (kick[~MASK] == 0).all() and (kick[MASK][:, 2:] == 0).all()
    planar = kick[MASK][:, :2]
    assert (planar.abs() <= 1.0).all() and (planar != 0).all() and planar.unique(dim=0).shape[0] == int(MASK.sum())


def test_the_privileged_observation_reads_every_draw(torque_task, position_task):
    t = torque_task
    obs = t.get_observations()
    params = obs["critic"][:, obs["policy"].shape[1]:]
    trunk = t.robot.trunk_id
    terms = t.events.terms
    want = torch.cat((terms["contact"].value[:, None], terms["ground"].scale[:, None],
                      t.sim.per_world("body_mass")[:, trunk : trunk + 1] - float(t.sim.mjm.body_mass[trunk]),
                      t.sim.per_world("body_ipos")[:, trunk] - torch.tensor(t.sim.mjm.body_ipos[trunk]).float(),
                      terms["strength"].scale, terms["latency"].delay[:, None].float()), -1)
    torch.testing.assert_close(params, want)
    assert position_task.get_observations()["critic"].shape[1] \
        == position_task.get_observations()["policy"].shape[1] + 1 + 2 * 12


def test_gaussian_observation_noise_has_the_standard_deviation_it_says(torque_task):
    t = torque_task
    height = t.robot.base.pos_w[:, 2]
    at = t.obs_policy.slices()["noisy_height"]
    noise = torch.stack([t.obs_policy.compute()[:, at][:, 0] - height for _ in range(300)])  # [300, N]
    assert abs(float(noise.std()) - 0.05) < 0.005 and abs(float(noise.mean())) < 0.005
    assert (noise.abs() > 0.05).float().mean() > 0.25  # a gaussian's tails: uniform noise of +- 0.05 has none


def test_events_refuse_the_wrong_kind_of_task_or_mode():
    from lap_warp.mdp.randomization import action_latency, base_com, motor_strength, pd_gains

    task = SimpleNamespace(cfg=SimpleNamespace(actions=SimpleNamespace(type="position")))
    with pytest.raises(LapWarpError, match="a position task's torques come from its PD servos"):
        motor_strength(EventTermCfg("motor_strength"), task)
    task.cfg.actions.type = "torque"
    with pytest.raises(LapWarpError, match="pd_gains randomises the PD servos of a position task"):
        pd_gains(EventTermCfg("pd_gains"), task)
    with pytest.raises(LapWarpError, match="its mode must be 'reset', got 'startup'"):
        action_latency(EventTermCfg("action_latency", "startup"), task)
    with pytest.raises(LapWarpError, match=r"steps_range must be whole control steps"):
        action_latency(EventTermCfg("action_latency"), task, steps_range=(0, 1.5))
    with pytest.raises(LapWarpError, match="offset_range is \\[low, high\\] along x, y and z"):
        base_com(EventTermCfg("base_com"), task, offset_range=[[0, 1]])


def test_the_velocity_defaults_draw_at_start_up_and_step():
    t = _build("a1_flat", randomization_events())
    trunk = t.robot.trunk_id
    added = t.sim.per_world("body_mass")[:, trunk] - float(t.sim.mjm.body_mass[trunk])
    offset = t.sim.per_world("body_ipos")[:, trunk] - torch.tensor(t.sim.mjm.body_ipos[trunk]).float()
    friction = t.sim.geom_friction[:, t.foot_geom_ids[0], 0]
    for values, low, high in ((added, -1.0, 1.0), (offset, torch.tensor([-0.025, -0.025, -0.03]),
                                                  torch.tensor([0.025, 0.025, 0.03])), (friction, 0.5, 1.25)):
        assert (values >= low - 1e-6).all() and (values <= high + 1e-6).all()
        assert values.reshape(N, -1).unique(dim=0).shape[0] == N
    total = wp.to_torch(t.sim.model.body_subtreemass)[:, 0]
    torch.testing.assert_close(total, float(t.sim.mjm.body_subtreemass[0]) + added)  # after both draws
    for _ in range(3):
        t.step(torch.zeros(N, t.num_actions))
    assert set(t.events.terms) == {"start_state", "friction", "base_mass", "base_com", "motor_strength", "latency", "push"}
    assert t.cfg.events["push"].interval_s == (8.0, 15.0) and t.cfg.events["push"].params == {"velocity": 1.0}


def test_a_field_made_per_world_after_a_step_reaches_the_captured_physics():
    from lap_warp.sim import Sim

    sim = Sim("robots/a1/a1.xml", 2, "cpu")
    every = torch.ones(2, dtype=torch.bool)
    start = sim.default_qpos.expand(2, -1).clone()
    sim.reset(every, start, torch.zeros(2, sim.mjm.nv))
    sim.step()  # the physics captured with the shared mass
    mass = sim.per_world("body_mass")
    mass[1, sim.body_id("trunk")] += 3.0
    sim.recompute_constants()
    sim.reset(every, start, torch.zeros(2, sim.mjm.nv))
    for _ in range(8):
        sim.step()
    assert (sim.qvel[0, :6] - sim.qvel[1, :6]).abs().max() > 1e-3  # the heavier world lands otherwise
