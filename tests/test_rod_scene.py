"""The two-A1 rod scene: built from the one A1 model, its robots hang from the
rod's ends, and the light rod between two heavy trunks stays stable at the
training solver settings (a PD hold of both robots for two seconds)."""

import dataclasses

import mujoco
import pytest
import torch

from lap_warp.mdp.actions import ActionsCfg
from lap_warp.sim.scene import compile_scene
from robots import a1
from robots.a1x2_rod import HINGE_ABOVE_TRUNK, ROBOTS, ROD_BODY, ROD_HALF_LENGTH, build_scene
from tasks.a1_flat import A1Flat, a1_flat_cfg, a1_robot_cfg


class RodHold(A1Flat):
    def build_scene(self) -> mujoco.MjSpec:
        return build_scene()


def test_the_scene_joins_each_trunk_to_a_rod_end():
    m = compile_scene(build_scene())
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    assert m.nu == 24 and m.njnt == 1 + 2 * (3 + 12)  # the rod's free joint; hinges and legs per robot
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE and m.body_jntadr[m.body(ROD_BODY).id] == 0
    for name, side in zip(ROBOTS, (-1, 1)):
        trunk = m.body(f"{name}/trunk").id
        assert m.body_parentid[trunk] == m.body(ROD_BODY).id
        assert d.xpos[trunk] == pytest.approx([0.0, side * ROD_HALF_LENGTH, a1.STANDING_HEIGHT])
    assert d.xpos[m.body(ROD_BODY).id][2] == pytest.approx(a1.STANDING_HEIGHT + HINGE_ABOVE_TRUNK)


def test_the_light_rod_is_stable_at_the_training_solver():
    cfg = a1_flat_cfg()
    cfg.robots = {n: dataclasses.replace(a1_robot_cfg(), name=n) for n in ROBOTS}
    cfg.style.demo, cfg.monitor, cfg.rewards = None, (), {"alive": 1.0}
    cfg.actions = ActionsCfg(type="position", kp=40.0, kd=1.0)
    cfg.terminations = {f"{n}_low": dataclasses.replace(cfg.terminations["base_low"], robot=n) for n in ROBOTS}
    cfg.observations.policy = {f"{n}_{k}": dataclasses.replace(v, robot=n)
                               for n in ROBOTS for k, v in cfg.observations.policy.items()}
    cfg.observations.privileged = {}
    cfg.env.num_envs = 2
    task = RodHold(cfg, "cpu")
    assert (task.sim.mjm.opt.iterations, task.sim.mjm.opt.ls_iterations) == (cfg.sim.iterations, cfg.sim.ls_iterations)
    assert task.joined_root.name == ROD_BODY
    task.reset_all()
    hold = torch.zeros(task.num_envs, task.num_actions)  # joint targets at the standing pose
    for _ in range(200):  # 2 s
        _, _, done, _ = task.step(hold)
        assert not done.any()
    assert not task.capacity_overflow.any() and torch.isfinite(task.sim.qpos).all()
    for robot in task.robots.values():
        assert ((robot.base.pos_w[:, 2] - a1.STANDING_HEIGHT).abs() < 0.04).all()
    rod_z = task.joined_root.pos_w[:, 2]
    assert ((rod_z - a1.STANDING_HEIGHT - HINGE_ABOVE_TRUNK).abs() < 0.05).all()
