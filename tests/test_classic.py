"""The classic engine (sim-to-sim reference): the solver it really runs, and MuJoCo's warnings."""

import mujoco
import numpy as np
import pytest
import torch
from conftest import make_task

from lap_warp.errors import LapWarpError
from lap_warp.output.classic import ClassicPhysics, reference_solver, solver_settings


@pytest.fixture(scope="module")
def classic_task():
    return make_task("a1_flat", num_envs=2)


def test_the_reference_engine_runs_a_converged_solver(classic_task):
    training = solver_settings(classic_task.sim.mjm)
    assert (training["iterations"], training["ls_iterations"]) == (5, 10)  # the training default stops short
    physics = ClassicPhysics(classic_task)
    for m in physics.models:  # MuJoCo's own defaults, in the models it steps
        assert (m.opt.iterations, m.opt.ls_iterations, m.opt.tolerance) == (100, 50, 1e-8)
        # The physics itself is the task's.
        assert (m.opt.timestep, m.opt.cone, m.opt.impratio) == (
            classic_task.sim.mjm.opt.timestep, classic_task.sim.mjm.opt.cone, classic_task.sim.mjm.opt.impratio)
    assert solver_settings(physics.models[0])["iterations"] == 100


def test_a_stated_solver_is_the_one_run(classic_task):
    physics = ClassicPhysics(classic_task, reference_solver(iterations=30, ls_iterations=40))
    assert {(m.opt.iterations, m.opt.ls_iterations) for m in physics.models} == {(30, 40)}
    with pytest.raises(LapWarpError, match="--mujoco_iterations must be >= 1"):
        reference_solver(iterations=0)


def test_warnings_are_counted_across_resets(classic_task, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warnings to MUJOCO_LOG.TXT in the working folder
    classic_task.reset_all()
    physics = ClassicPhysics(classic_task)
    assert physics.warnings() == {}
    m, d = physics.models[1], physics.datas[1]
    d.qvel[:] = 1e30  # an exploded state: MuJoCo warns and resets the world
    mujoco.mj_step(m, d)
    assert physics.warnings() == {"BADQVEL": 1}
    classic_task.episode_steps.zero_()  # a new episode everywhere: the worlds take start states
    physics.step()
    assert physics.warnings()["BADQVEL"] == 1  # still counted after the reset cleared MuJoCo's counter
    assert d.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number == 0


# ------------------------------------------------------------------ randomisation on
STEPS = 30


@pytest.fixture(scope="module")
def randomised():
    """Two a1_velocity tasks with the randomisation defaults: one run in Warp, one for the classic engine."""
    return make_task("a1_velocity", num_envs=3), make_task("a1_velocity", num_envs=3)


def _warp_transitions(task, steps: int) -> list[dict]:
    """Each control step of a Warp run under random actions: the state it starts from, the ctrl the
    actuators got (after latency and motor strength), the randomised fields and the qpos it reached."""
    task.reset_all()
    g = torch.Generator().manual_seed(3)
    rows = []
    for _ in range(steps):
        row = {"qpos": task.sim.qpos.clone(), "qvel": task.sim.qvel.clone(),
               "fields": {n: v.clone() for n, v in task.sim.per_world_fields.items()}}
        task.step(0.5 * torch.randn(task.num_envs, task.num_actions, generator=g))
        row |= {"ctrl": task.sim.ctrl.clone(), "after": task.sim.qpos.clone(), "kept": task.episode_steps != 0}
        rows.append(row)
    return rows


def _classic_errors(task, rows: list[dict]) -> np.ndarray:
    """Each Warp transition of ``rows`` stepped by the classic engine from the same state with the same
    ctrl and the Warp world's randomised fields: the largest qpos error per world and step."""
    physics = ClassicPhysics(task)
    errors = []
    for row in rows:
        for name, values in row["fields"].items():
            task.sim.per_world(name).copy_(values)
        task.sim.qpos.copy_(row["qpos"])
        task.sim.qvel.copy_(row["qvel"])
        task.sim.ctrl.copy_(row["ctrl"])
        task.episode_steps.zero_()  # every world takes the state as a start state
        physics.step()
        errors.append((task.sim.qpos - row["after"]).abs().amax(-1)[row["kept"]].numpy())
    return np.concatenate(errors), physics


def test_classic_worlds_carry_their_warp_worlds_randomisation(randomised, monkeypatch):
    """The classic engine steps each Warp transition of a randomised a1_velocity run as Warp did
    (test_play's tolerance of a replayed transition: a median error of 1e-5); with the randomised
    fields left out of its models, it does not."""
    warp, classic = randomised
    fields = set(warp.sim.per_world_fields)
    assert {"geom_friction", "body_mass", "body_ipos"} <= fields
    rows = _warp_transitions(warp, STEPS)
    errors, physics = _classic_errors(classic, rows)
    assert len(errors) > STEPS and np.median(errors) < 1e-5, np.median(errors)
    mass = warp.sim.per_world("body_mass").numpy()
    for k, m in enumerate(physics.models):  # each model holds its world's draw, its constants derived from it
        np.testing.assert_allclose(m.body_mass, mass[k], rtol=1e-6)
        assert m.body_subtreemass[0] == pytest.approx(m.body_mass.sum())
    assert len({float(m.body_mass.sum()) for m in physics.models}) == 3
    monkeypatch.setattr(ClassicPhysics, "_take_randomised_fields", lambda self: None)
    assert np.median(_classic_errors(classic, rows)[0]) > 1e-5


def test_classic_models_take_the_drawn_pd_gains():
    """A position task's PD gains, drawn per world at each reset, reach each world's classic model.
    (Its transitions are not compared: unrandomised, Warp's stiff servos already differ from the
    converged classic solver's by ~3e-4 in a median step.)"""
    task = make_task("a1_velocity_position", num_envs=3)
    task.reset_all()
    physics = ClassicPhysics(task)
    task.step(torch.zeros(task.num_envs, task.num_actions))
    gains = task.events.terms["pd_gains"]
    kp, kd = (gains.kp0 * gains.kp_scale).numpy(), (gains.kd0 * gains.kd_scale).numpy()
    for k, m in enumerate(physics.models):
        np.testing.assert_allclose(m.actuator_gainprm[:, 0], kp[k], rtol=1e-6)
        np.testing.assert_allclose(m.actuator_biasprm[:, 1:3], -np.stack((kp[k], kd[k]), -1), rtol=1e-6)
    assert not np.allclose(physics.models[0].actuator_gainprm[:, 0], physics.models[1].actuator_gainprm[:, 0])


def test_a_push_reaches_the_classic_worlds(randomised):
    """An event's change of velocity between steps (push_base) goes into the classic state."""
    _, task = randomised
    task.reset_all()
    physics = ClassicPhysics(task)
    physics.step()
    task.episode_steps.fill_(1)  # mid-episode: no world takes a start state
    before = [(d.qpos.copy(), d.qvel.copy()) for d in physics.datas]
    qvel = task.sim.qvel.clone()
    task.events.terms["push"](torch.ones(task.num_envs, dtype=torch.bool))
    kick = (task.sim.qvel - qvel).double().numpy()
    assert (np.abs(kick[:, :2]) > 0).all()
    physics.step()
    for k, (m, (qpos, qvel_k)) in enumerate(zip(physics.models, before)):
        def stepped(qvel_start, m=m, k=k, qpos=qpos):
            d = mujoco.MjData(m)  # a fresh solver warm start: agrees to ~1e-7
            d.qpos[:], d.qvel[:], d.ctrl[:] = qpos, qvel_start, physics.datas[k].ctrl
            for _ in range(physics.decimation):
                mujoco.mj_step(m, d)
            return d.qpos

        np.testing.assert_allclose(physics.datas[k].qpos, stepped(qvel_k + kick[k]), rtol=0, atol=1e-6)
        assert np.abs(physics.datas[k].qpos - stepped(qvel_k)).max() > 1e-4  # the kick made a difference
