"""Two A1s carrying a rod: the scene, built in code from the one A1 model.

The rod carries the scene's free joint; each of its ends holds one A1 trunk
through three hinges (roll, pitch, yaw) 0.1 m above the trunk, so neither
A1 has a free joint of its own. The rod lies across the robots (along y),
both facing +x, one metre apart: the layout of the paper's figure, as far as
it can be read. The robots' names are prefixed ``a/`` and ``b/``; their geoms
touch the floor and the rod, never each other (A1 geoms have contype 0).
"""

from __future__ import annotations

import mujoco
import numpy as np

from lap_warp.sim.scene import attach, floor_scene, load_spec
from robots import a1

ROD_BODY = "rod"
ROD_RADIUS = 0.03
ROD_HALF_LENGTH = 0.5
ROD_MASS = 0.01
HINGE_ABOVE_TRUNK = 0.1
ROBOTS = ("a", "b")  # at the rod's -y and +y ends
HINGES = (("roll", (1.0, 0.0, 0.0)), ("pitch", (0.0, 1.0, 0.0)), ("yaw", (0.0, 0.0, 1.0)))


TRACK_CAMERA_POS = (-1.6, -2.4, 1.4)  # m from the rod's centre: both robots and the target ahead in view


def look_at_xyaxes(pos, target=(0.6, 0.0, -0.3)) -> list[float]:
    """A camera's x and y axes (MuJoCo's ``xyaxes``) at ``pos`` looking at ``target``, its x axis level."""
    forward = np.subtract(target, pos) / np.linalg.norm(np.subtract(target, pos))
    right = np.cross(forward, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return [*right.tolist(), *up.tolist()]


def build_scene(model=a1.MODEL_XML) -> mujoco.MjSpec:
    """The floor, the rod at the height that stands both trunks at the A1's
    standing height, and an A1 under each end."""
    scene = floor_scene(load_spec(model))
    rod = scene.worldbody.add_body(name=ROD_BODY, pos=[0.0, 0.0, a1.STANDING_HEIGHT + HINGE_ABOVE_TRUNK])
    rod.add_freejoint(name=f"{ROD_BODY}_free")
    rod.add_geom(name=ROD_BODY, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[ROD_RADIUS, 0.0, 0.0],
                 fromto=[0.0, -ROD_HALF_LENGTH, 0.0, 0.0, ROD_HALF_LENGTH, 0.0], mass=ROD_MASS,
                 contype=1, conaffinity=1)
    # The video's camera: behind and beside the rod, following the scene's centre of mass.
    rod.add_camera(name="track", mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM, pos=TRACK_CAMERA_POS,
                   xyaxes=look_at_xyaxes(TRACK_CAMERA_POS))
    trunk_pos = load_spec(model).body(a1.TRUNK_BODY).pos  # the trunk's place in its own model
    for name, side in zip(ROBOTS, (-1.0, 1.0)):
        # The attach frame cancels the trunk's own offset: the hinge point is the rod's end.
        frame = (0.0, side * ROD_HALF_LENGTH, -HINGE_ABOVE_TRUNK - float(trunk_pos[2]))
        trunk = attach(rod, model, a1.TRUNK_BODY, f"{name}/", frame)
        scene.delete(trunk.joints[0])  # the A1's own free joint
        for hinge, axis in HINGES:
            trunk.add_joint(name=f"{name}/{hinge}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(axis),
                            pos=[0.0, 0.0, HINGE_ABOVE_TRUNK])
    return scene
