"""The classic engine (sim-to-sim reference): the solver it really runs, and MuJoCo's warnings."""

import mujoco
import pytest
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
