import mujoco
import numpy as np
import pytest
import torch

from lap_warp.errors import LapWarpError
from lap_warp.sim import Sim, SimCfg
from robots.a1 import MODEL_XML


@pytest.fixture(scope="module")
def sims():
    """The same A1 worlds, one stepping 5 sub-steps per call, one 1."""
    return Sim(MODEL_XML, 3, "cpu", SimCfg(decimation=5)), Sim(MODEL_XML, 3, "cpu", SimCfg(decimation=1))


def start(sim):
    n = sim.num_worlds
    qpos = sim.default_qpos.expand(n, -1).clone()
    qpos[:, 2] += torch.tensor([0.0, 0.01, 0.02])  # worlds differ
    sim.reset(torch.ones(n, dtype=torch.bool), qpos, sim.default_qvel.expand(n, -1).clone())


def test_views_shapes_dtypes(sims):
    sim = sims[0]
    m = sim.mjm
    n = sim.num_worlds
    expected = {
        "qpos": (n, m.nq), "qvel": (n, m.nv), "ctrl": (n, m.nu), "xpos_w": (n, m.nbody, 3),
        "xquat_w": (n, m.nbody, 4), "cvel": (n, m.nbody, 6), "sensordata": (n, m.nsensordata),
        "qfrc_actuator": (n, m.nv),
    }
    for name, shape in expected.items():
        view = getattr(sim, name)
        assert tuple(view.shape) == shape, name
        assert view.dtype == torch.float32, name


def test_views_are_zero_copy(sims):
    sim = sims[0]
    sim.ctrl.fill_(0.25)
    assert np.allclose(sim.data.ctrl.numpy(), 0.25)
    sim.ctrl.zero_()


def test_decimated_step_equals_single_steps(sims):
    coarse, fine = sims
    start(coarse)
    start(fine)
    torque = torch.linspace(-0.3, 0.3, coarse.mjm.nu)
    for _ in range(4):
        coarse.ctrl[:] = torque
        fine.ctrl[:] = torque
        coarse.step()
        for _ in range(5):
            fine.step()
    torch.testing.assert_close(coarse.qpos, fine.qpos, rtol=0, atol=1e-6)
    torch.testing.assert_close(coarse.qvel, fine.qvel, rtol=0, atol=1e-5)


def test_masked_reset_changes_only_masked_worlds(sims):
    sim, reference = sims[0], Sim(MODEL_XML, 3, "cpu", SimCfg(decimation=5))
    for s in (sim, reference):
        start(s)
        for _ in range(3):
            s.step()
    before_qpos, before_qvel = sim.qpos.clone(), sim.qvel.clone()
    mask = torch.tensor([False, True, False])
    target_q = torch.full_like(sim.qpos, 0.0)
    target_q[:, 2] = 0.5
    target_q[:, 3] = 1.0
    sim.reset(mask, target_q, torch.zeros_like(sim.qvel))
    assert torch.equal(sim.qpos[1], target_q[1]) and torch.equal(sim.qvel[1], torch.zeros_like(sim.qvel[1]))
    keep = ~mask
    assert torch.equal(sim.qpos[keep], before_qpos[keep]) and torch.equal(sim.qvel[keep], before_qvel[keep])
    # The forward pass of the reset leaves the other worlds' dynamics as they were.
    sim.step()
    reference.step()
    assert torch.equal(sim.qpos[keep], reference.qpos[keep])
    # The reset world's derived quantities were refreshed: trunk body at the new position.
    assert abs(sim.xpos_w[1, 1, 2].item() - 0.5) < 0.05


def test_reset_refresh_modes_agree_after_a_step(sims):
    """A reset that recomputes only body poses leaves nothing stale that the
    physics uses: one step later the state equals that of a full forward pass."""
    kin, full = sims[0], Sim(MODEL_XML, 3, "cpu", SimCfg(decimation=5, reset_refresh="full"))
    for s in (kin, full):
        start(s)
        for _ in range(2):
            s.step()
    q = kin.qpos.clone()
    q[0, 2] = 0.45  # world 0 starts again, higher
    mask = torch.tensor([True, False, False])
    for s in (kin, full):
        s.reset(mask, q, torch.zeros_like(kin.qvel))
    torch.testing.assert_close(kin.xpos_w, full.xpos_w, rtol=0, atol=1e-6)  # body poses refreshed in both
    for s in (kin, full):
        s.step()
    assert torch.equal(kin.qpos, full.qpos) and torch.equal(kin.qvel, full.qvel)


def test_matches_classic_mujoco(sims):
    """The Warp worlds follow the C engine from the same state (a few steps)."""
    sim = sims[1]
    start(sim)
    mjm = sim.mjm
    mjd = mujoco.MjData(mjm)
    mjd.qpos[:] = sim.qpos[0].numpy()
    mujoco.mj_forward(mjm, mjd)
    for _ in range(10):
        sim.step()
        mujoco.mj_step(mjm, mjd)
    assert np.allclose(sim.qpos[0].numpy(), mjd.qpos, atol=2e-3)


def test_capacity_overflow_is_a_clear_error():
    sim = Sim(MODEL_XML, 2, "cpu", SimCfg(decimation=2, njmax=16))
    start_q = sim.default_qpos.expand(2, -1).clone()
    start_q[:, 2] = 0.1  # lying on the floor: many contacts, many rows
    sim.reset(torch.ones(2, dtype=torch.bool), start_q, sim.default_qvel.expand(2, -1).clone())
    sim.step()
    with pytest.raises(LapWarpError, match="sim.njmax"):
        sim.check_capacity()


def test_capacities_sized_from_model(sims):
    sim = sims[0]
    start(sim)
    sim.step()
    stats = sim.stats()
    assert 0 < stats["rows_per_world_max"] <= sim.njmax
    assert 0 < stats["contacts_per_world"] <= sim.nconmax


def test_solver_iteration_limit_share(sims):
    """A world lying on the floor makes the solver stop at sim.iterations; the
    share is reported per world and cleared by the world's reset."""
    sim = sims[0]
    start(sim)
    sim.step()
    assert sim.stats()["solver_limit_share"] == 0.0  # standing: converges
    q = sim.qpos.clone()
    q[1, 2] = 0.1
    sim.reset(torch.tensor([False, True, False]), q, torch.zeros_like(sim.qvel))
    sim.step()
    stats = sim.stats()
    assert stats["solver_limit_share"] == pytest.approx(1 / 3)
    assert 1 <= stats["solver_iterations_mean"] < stats["solver_iterations_max"] <= sim.cfg.iterations
    start(sim)
    assert sim.stats()["solver_limit_share"] == 0.0


GEOM_PAIRS = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05"/>
    <body name="box1" pos="0 0 0.5"><freejoint/><geom type="box" size="0.1 0.1 0.1"/></body>
    <body name="box2" pos="0.5 0 0.5"><freejoint/><geom type="box" size="0.1 0.1 0.1"/>
      <body name="arm" pos="0.2 0 0"><joint type="hinge"/><geom type="capsule" size="0.02 0.1"/></body>
    </body>
    <body name="ball" pos="1 0 0.5"><freejoint/><geom type="sphere" size="0.1" condim="6"/></body>
  </worldbody>
  <contact><exclude body1="box1" body2="ball"/></contact>
</mujoco>
"""


def test_capacities_count_contacts_between_geoms():
    from lap_warp.sim import contact_bound

    m = mujoco.MjModel.from_xml_string(GEOM_PAIRS)
    ncon, nrows = contact_bound(m)
    # floor: box 4 + box 4 + capsule 2 + sphere 1; box1-box2 8, box1-arm 8, box2-ball 1, arm-ball 1
    # (box2-arm: parent and child; box1-ball: excluded)
    assert ncon == 11 + 18
    # elliptic cones off (pyramidal): condim 3 -> 4 rows, condim 6 -> 10 rows (the ball's pairs take 6)
    assert nrows == 4 * (4 + 4 + 2 + 8 + 8) + 10 * (1 + 1 + 1)
    a1 = mujoco.MjModel.from_xml_path(str(MODEL_XML))
    assert contact_bound(a1) == (76, 264)  # its geoms touch the floor only (contype 0)


DEVICES = ["cpu"] + (["cuda:0"] if torch.cuda.is_available() else [])


@pytest.mark.parametrize("device", DEVICES)
def test_graphed_passes_give_the_eager_passes_values(device):
    """The sub-steps and each kinematics pass outside them, replayed as a graph (a CUDA graph
    on a GPU, Warp's recorded launches on the CPU), compute what they compute launched kernel
    by kernel, and a replay follows the state it is given (not the captured one)."""
    if device.startswith("cuda"):
        from lap_warp.sim.streams import use_warp_stream

        use_warp_stream(device)
    graphed, eager = (Sim(MODEL_XML, 4, device, SimCfg(cuda_graph=flag, graph_passes=flag))
                      for flag in (True, False))
    gen = torch.Generator(device=device).manual_seed(0)
    for _ in range(2):  # the second replay sees new states
        qpos = graphed.default_qpos.expand(4, -1) + 0.1 * torch.randn(4, graphed.mjm.nq, device=device,
                                                                       generator=gen)
        qvel = torch.randn(4, graphed.mjm.nv, device=device, generator=gen)
        for sim in (graphed, eager):
            sim.qpos.copy_(qpos)
            sim.qvel.copy_(qvel)
            sim.refresh_bodies()
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        for name in ("xpos_w", "xquat_w", "cvel", "subtree_com"):
            torch.testing.assert_close(getattr(graphed, name), getattr(eager, name), rtol=0, atol=1e-6)
    ctrl = 0.3 * torch.randn(4, graphed.mjm.nu, device=device, generator=gen)
    for sim in (graphed, eager):  # then the physics from one state, with contacts
        sim.qpos.copy_(graphed.default_qpos.expand(4, -1))
        sim.qvel.zero_()
        sim.ctrl.copy_(ctrl)
        for _ in range(20):
            sim.step()
    # On a GPU the solver's float atomics add in no fixed order, so its results differ a little
    # from run to run, graphed or not; the CPU adds in order.
    atol = 1e-4 if device.startswith("cuda") else 1e-5
    torch.testing.assert_close(graphed.qpos, eager.qpos, rtol=0, atol=atol)
    assert graphed._refresh_bodies.graph is not None and eager._refresh_bodies.graph is None
    assert graphed.physics.step.graph is not None and eager.physics.step.graph is None


def test_a_pass_that_cannot_be_captured_runs_eagerly_with_one_warning(capsys):
    """Capture is tried once; a failure (here, a host read inside the capture)
    leaves the pass running uncaptured instead of ending the run."""
    import warp as wp

    from lap_warp.sim.core import Replay

    calls = []

    def host_reading_pass():
        if wp.get_device("cpu").is_capturing:
            raise RuntimeError("host read inside a capture")
        calls.append(1)

    replay = Replay(wp.get_device("cpu"), host_reading_pass, graphed=True)
    replay()
    replay()
    assert calls == [1, 1] and replay.graph is None and not replay.graphed
    assert capsys.readouterr().err.count("capture of host_reading_pass failed") == 1
