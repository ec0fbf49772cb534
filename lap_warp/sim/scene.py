"""Scenes of several robots, built in code from the robots' own models (MjSpec
attach): each robot's body tree, motors and sensors come over with its
names prefixed, so one model file serves every copy."""

from __future__ import annotations

from pathlib import Path

import mujoco

from lap_warp.errors import LapWarpError


def read_model(model: str | Path, loader):
    """``loader(path)`` of a model file (MjModel.from_xml_path, MjSpec.from_file), with one-line errors."""
    path = Path(model)
    if not path.is_file():
        raise LapWarpError(f"model file not found: {path}")
    try:
        return loader(str(path))
    except ValueError as e:
        raise LapWarpError(f"could not load model {path}: {e}") from None


def load_spec(model: str | Path) -> mujoco.MjSpec:
    return read_model(model, mujoco.MjSpec.from_file)


def floor_scene(options_from: mujoco.MjSpec | None = None) -> mujoco.MjSpec:
    """An empty world with a floor plane, and the physics options of
    ``options_from`` (the robots' model: attach keeps the scene's options)."""
    scene = mujoco.MjSpec()
    if options_from is not None:
        for name in ("timestep", "cone", "impratio", "iterations", "ls_iterations"):
            setattr(scene.option, name, getattr(options_from.option, name))
    scene.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], condim=3)
    scene.worldbody.add_light(name="sun", pos=[0, 0, 3], dir=[0, 0.3, -1])
    return scene


def attach(parent: mujoco.MjsBody | mujoco.MjSpec, model: str | Path, body: str, prefix: str,
           pos=(0.0, 0.0, 0.0)) -> mujoco.MjsBody:
    """Attach the body tree ``body`` of ``model`` (with its motors and sensors)
    to ``parent`` (a body, or a scene's world) at ``pos``, every name prefixed."""
    child = load_spec(model)
    root = child.body(body)
    if root is None:
        raise LapWarpError(f"model {model} has no body named '{body}'")
    target = parent.worldbody if isinstance(parent, mujoco.MjSpec) else parent
    frame = target.add_frame(pos=list(pos))
    return frame.attach_body(root, prefix, "")


def compile_scene(scene: mujoco.MjSpec) -> mujoco.MjModel:
    """The model of ``scene``; keyframes of the attached robots are dropped
    (each describes its own model's coordinates, not the scene's)."""
    for key in list(scene.keys):
        scene.delete(key)
    try:
        return scene.compile()
    except ValueError as e:
        raise LapWarpError(f"the scene does not compile: {e}") from None
