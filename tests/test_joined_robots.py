"""Robots joined to a scene body: an A1 trunk hanging from a free carrier
through three hinges, as each A1 hangs from the rod. Its start state is
coupled to the carrier's, and its generic terms read the hinged base."""

import dataclasses

import mujoco
import numpy as np
import pytest
import torch

from lap_warp.mdp.reward_manager import RewardManager
from lap_warp.paths import resolve_path
from lap_warp.sim.scene import attach, floor_scene, load_spec
from tasks.a1_flat import A1Flat, a1_flat_cfg, a1_robot_cfg

HINGE_ABOVE_TRUNK = 0.1


class CarriedA1(A1Flat):
    """One A1 whose trunk hangs from a free box through roll, pitch and yaw hinges."""

    def build_scene(self) -> mujoco.MjSpec:
        rc, prefix = self.robot_cfgs["a1"]
        scene = floor_scene(load_spec(resolve_path(rc.model)))
        carrier = scene.worldbody.add_body(name="carrier", pos=[0, 0, 0.7])
        carrier.add_freejoint(name="carrier_free")
        carrier.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 0.05, 0.05], mass=0.5)
        trunk = attach(carrier, resolve_path(rc.model), rc.trunk_body, prefix, (0.0, 0.0, -0.4))
        scene.delete(trunk.joints[0])  # the A1's own free joint
        for name, axis in (("roll", [1, 0, 0]), ("pitch", [0, 1, 0]), ("yaw", [0, 0, 1])):
            trunk.add_joint(name=f"{prefix}{name}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis,
                            pos=[0, 0, HINGE_ABOVE_TRUNK])
        return scene


@pytest.fixture(scope="module")
def task():
    cfg = a1_flat_cfg()
    cfg.robots = {"a1": dataclasses.replace(a1_robot_cfg(), name="a1")}
    cfg.env.num_envs = 3
    return CarriedA1(cfg, "cpu")


def kinematics_of(task, world: int) -> mujoco.MjData:
    data = mujoco.MjData(task.sim.mjm)
    data.qpos[:] = task.sim.qpos[world].double().numpy()
    mujoco.mj_kinematics(task.sim.mjm, data)
    return data


def test_the_carrier_starts_where_the_trunk_stands(task):
    robot, root = task.robots["a1"], task.joined_root
    assert robot.base.kind == "hinged" and root is not None and root.name == "carrier"
    assert task.start_bases == [root]  # the hinged trunk has no planar position of its own to keep
    task.reset_all()
    ic = task.events.terms["start_state"]  # its parameters, by name
    hinges = task.sim.qpos[:, robot.base.qpos_ids]
    assert hinges.abs().max() <= ic.rpy_noise and hinges.abs().max() > 0  # noise about level
    trunk_z = robot.base.pos_w[:, 2]
    # The carrier's height noise moves the trunk; its tilt and the hinges' move it a few mm more.
    assert (trunk_z - robot.cfg.standing_height).abs().max() < ic.height_noise + 0.02
    for k in range(task.num_envs):  # the hinged view reads the refreshed kinematics
        np.testing.assert_allclose(robot.base.pos_w[k].numpy(), kinematics_of(task, k).xpos[robot.trunk_id],
                                   atol=1e-5)


def test_a_reset_keeps_the_carriers_place_and_moves_only_its_world(task):
    task.reset_all()
    gen = torch.Generator().manual_seed(0)
    for _ in range(10):
        task.step(torch.rand(task.num_envs, task.num_actions, generator=gen) * 2 - 1)
    assert torch.isfinite(task.sim.qpos).all()
    before = task.sim.qpos.clone()
    here = task.joined_root.pos_w[:, :2].clone()
    mask = torch.tensor([False, True, False])
    task.reset_worlds(mask)
    np.testing.assert_array_equal(task.sim.qpos[~mask], before[~mask])
    torch.testing.assert_close(task.joined_root.pos_w[1, :2], here[1])
    robot = task.robots["a1"]
    task._refresh_bodies()
    assert abs(float(robot.base.pos_w[1, 2]) - robot.cfg.standing_height) < 0.03


def test_generic_terms_read_the_hinged_base(task):
    task.reset_all()
    manager = RewardManager(task, {"torque_l2": -1.0, "a1/torque_l2": -1.0, "planar_velocity_tracking": 1.0})
    task.sim.ctrl.fill_(0.5)
    values = {name: fn() for name, fn in manager.terms.items()}
    torch.testing.assert_close(values["torque_l2"], torch.full((task.num_envs,), 12 * 0.25))
    torch.testing.assert_close(values["a1/torque_l2"], values["torque_l2"])
    speed = torch.linalg.norm(task.robots["a1"].base.lin_vel_w[:, :2] - task.command_vel_w, dim=-1)
    torch.testing.assert_close(values["planar_velocity_tracking"], torch.exp(-5.0 * speed))
