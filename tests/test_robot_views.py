"""Robot views into one Sim: two A1s in one world, a hinged base, a planar base.
Each view's base state is checked against MuJoCo's own body kinematics."""

import mujoco
import numpy as np
import pytest
import torch

from lap_warp.sim import Sim, SimCfg
from lap_warp.sim.robot import BodyView, Robot
from lap_warp.sim.scene import attach, compile_scene, floor_scene, load_spec
from tasks.a1_flat import a1_robot_cfg

A1 = "robots/a1/a1.xml"
WORLDS = 3


def standing(robot: Robot, n: int, xy=(0.0, 0.0)) -> tuple[torch.Tensor, torch.Tensor]:
    """A standing start of a free-base robot in its own coordinates (qpos_ids / dof_ids order)."""
    qpos = torch.cat((torch.tensor([*xy, robot.cfg.standing_height, 1.0, 0.0, 0.0, 0.0]), robot.standing_joint_pos))
    return qpos.expand(n, -1).clone(), torch.zeros(n, len(robot.dof_ids))


def check_against_kinematics(sim: Sim, view: BodyView) -> None:
    """The view's pose and velocity equal classic MuJoCo's of the same state
    (mj_forward, then mj_objectVelocity of the body frame, XBODY), in every world.
    A hinged view reads the body kinematics: the caller refreshes them first."""
    m, d, b = sim.mjm, mujoco.MjData(sim.mjm), view.body_id
    got = [t.detach().double().numpy() for t in (view.pos_w, view.quat_w, view.lin_vel_w, view.ang_vel_w,
                                                  view.lin_vel_b, view.ang_vel_b)]
    for k in range(sim.num_worlds):
        d.qpos[:], d.qvel[:] = sim.qpos[k].double().numpy(), sim.qvel[k].double().numpy()
        mujoco.mj_forward(m, d)
        world, local = np.zeros(6), np.zeros(6)  # (angular, linear)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, b, world, 0)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, b, local, 1)
        quat = got[1][k] * np.sign(got[1][k] @ d.xquat[b])  # q and -q are one rotation
        for name, value, want in (("pos", got[0][k], d.xpos[b]), ("quat", quat, d.xquat[b]),
                                  ("lin_vel_w", got[2][k], world[3:]), ("ang_vel_w", got[3][k], world[:3]),
                                  ("lin_vel_b", got[4][k], local[3:]), ("ang_vel_b", got[5][k], local[:3])):
            np.testing.assert_allclose(value, want, atol=2e-4, err_msg=f"{view.name} {name}, world {k}")


@pytest.fixture(scope="module")
def two_a1s():
    scene = floor_scene(load_spec(A1))
    attach(scene, A1, "trunk", "a1_0/", (0.0, -0.5, 0.27))
    attach(scene, A1, "trunk", "a1_1/", (0.0, 0.5, 0.27))
    sim = Sim(compile_scene(scene), WORLDS, "cpu", SimCfg())
    return sim, Robot(sim, a1_robot_cfg(), "a1_0/"), Robot(sim, a1_robot_cfg(), "a1_1/")


def test_two_a1s_each_own_their_motors(two_a1s):
    sim, left, right = two_a1s
    assert sim.mjm.nu == 24 and left.actuator_ids.tolist() == list(range(12))
    assert right.actuator_ids.tolist() == list(range(12, 24))
    assert set(left.dof_ids.tolist()).isdisjoint(right.dof_ids.tolist())
    assert (left.torque_limit == 34.0).all() and (right.torque_limit == 34.0).all()  # gear 34 x ctrl 1
    ones = torch.ones(WORLDS, dtype=torch.bool)
    for robot, y in ((left, -0.5), (right, 0.5)):
        robot.reset(ones, *standing(robot, WORLDS, (0.0, y)))
    action = torch.zeros(WORLDS, 24)
    action[:, :12] = 0.5  # the first robot's slice of one 24-entry action
    left.set_ctrl(action[:, :12])
    right.set_ctrl(action[:, 12:])
    sim.step()
    force = sim.qfrc_actuator
    assert (force[:, left.joint_dof_ids].abs() > 1.0).all()  # 0.5 of the 34 N m gear
    assert (force[:, right.joint_dof_ids] == 0).all()  # the other robot's motors did nothing
    check_against_kinematics(sim, left.base)
    check_against_kinematics(sim, right.base)


def test_two_a1s_reset_independently(two_a1s):
    sim, left, right = two_a1s
    ones = torch.ones(WORLDS, dtype=torch.bool)
    for robot, y in ((left, -0.5), (right, 0.5)):
        robot.reset(ones, *standing(robot, WORLDS, (0.0, y)))
    for _ in range(5):
        sim.step()
    before = sim.qpos.clone()
    mask = torch.tensor([False, True, False])
    qpos, qvel = standing(left, WORLDS, (2.0, -0.5))
    left.reset(mask, qpos, qvel)
    after = sim.qpos
    np.testing.assert_array_equal(after[1, left.qpos_ids], qpos[1])  # the reset robot of the reset world
    np.testing.assert_array_equal(after[1, right.qpos_ids], before[1, right.qpos_ids])  # its neighbour runs on
    np.testing.assert_array_equal(after[~mask], before[~mask])  # the other worlds are untouched
    assert torch.allclose(left.base.pos_w[1], torch.tensor([2.0, -0.5, 0.27]))
    assert (sim.ctrl[1, left.actuator_ids] == 0).all()


def test_a_hinged_base_hangs_from_a_free_body():
    """An A1 trunk under a free carrier through roll, pitch and yaw hinges 0.1 m above it."""
    scene = floor_scene(load_spec(A1))
    carrier = scene.worldbody.add_body(name="carrier", pos=[0, 0, 0.7])
    carrier.add_freejoint(name="carrier_free")
    carrier.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 0.05, 0.05], mass=0.5)
    trunk = attach(carrier, A1, "trunk", "a1/", (0.0, 0.0, -0.4))
    scene.delete(trunk.joints[0])  # the A1's own free joint
    for name, axis in (("roll", [1, 0, 0]), ("pitch", [0, 1, 0]), ("yaw", [0, 0, 1])):
        trunk.add_joint(name=f"a1/{name}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis, pos=[0, 0, 0.1])
    sim = Sim(compile_scene(scene), WORLDS, "cpu", SimCfg())
    robot = Robot(sim, a1_robot_cfg(), "a1/")
    body = BodyView(sim, "carrier")
    assert robot.base.kind == "hinged" and robot.base.needs_refresh and body.kind == "free"
    assert len(robot.base.dof_ids) == 3 and len(robot.dof_ids) == 15
    ones = torch.ones(WORLDS, dtype=torch.bool)
    qpos = torch.cat((torch.tensor([0.1, -0.2, 0.05]), robot.standing_joint_pos)).expand(WORLDS, -1)
    qvel = torch.zeros(WORLDS, 15)
    qvel[:, :3] = torch.tensor([0.5, 0.3, -0.4])
    robot.reset(ones, qpos, qvel)
    sim.refresh_bodies()  # the hinged view reads the kinematics
    check_against_kinematics(sim, robot.base)
    robot.set_ctrl(torch.full((WORLDS, 12), 0.2))
    for _ in range(10):
        sim.step()
    sim.refresh_bodies()
    check_against_kinematics(sim, robot.base)
    check_against_kinematics(sim, body)
    assert torch.isfinite(robot.base.lin_vel_b).all() and robot.base.pos_w[:, 2].min() > 0.0


PLANAR = """
<mujoco>
  <option timestep="0.002"/>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05"/>
    <body name="torso" pos="0.3 0 0.5" quat="0.9659 0 0.2588 0">
      <joint name="rootx" type="slide" axis="1 0 0"/>
      <joint name="rootz" type="slide" axis="0 0 1"/>
      <joint name="rooty" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="-0.3 0 0 0.3 0 0" size="0.05"/>
      <body name="thigh" pos="0.3 0 0">
        <joint name="thigh" type="hinge" axis="0 1 0" range="-1 1"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.04"/>
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="thigh" gear="20" ctrlrange="-1 1"/></actuator>
</mujoco>
"""


def test_a_planar_base_is_composed_from_its_joints():
    from lap_warp.task_cfg import RobotCfg

    sim = Sim(mujoco.MjModel.from_xml_string(PLANAR), WORLDS, "cpu", SimCfg())
    robot = Robot(sim, RobotCfg(joint_names=("thigh",), trunk_body="torso", standing_joint_pos=(0.0,)))
    assert robot.base.kind == "planar" and not robot.base.needs_refresh
    assert robot.qpos_ids.tolist() == [0, 1, 2, 3]
    qpos = torch.tensor([[0.1, 0.0, 0.3, 0.0], [-0.4, 0.2, -1.1, 0.5], [2.0, -0.1, 2.5, -0.3]])
    qvel = torch.tensor([[0.5, 0.0, 1.0, 0.0], [-0.2, 0.4, -0.7, 0.1], [1.5, -0.3, 2.0, 0.2]])
    robot.reset(torch.ones(WORLDS, dtype=torch.bool), qpos, qvel)
    check_against_kinematics(sim, robot.base)
    robot.set_ctrl(torch.full((WORLDS, 1), 0.5))
    for _ in range(20):
        sim.step()
    check_against_kinematics(sim, robot.base)  # composed from qpos / qvel: exact after the step
