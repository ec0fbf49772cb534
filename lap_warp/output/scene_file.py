"""The simulated model as a file: ``scene.xml`` (MjSpec's XML) beside the policy.

A task's model is a robot's file or a scene composed in code (MjSpec attach:
the two A1s and the rod), and the task then edits the compiled model in
place (the physics options of ``SimCfg``; PD servos for position actions).
The XML is written from the task's spec with those edits carried over,
every number at full precision, and is read back and compared field by
field with the model that was simulated before it is put in place: a
``rollout.npz`` of the task replays against it, and classic MuJoCo loading it
steps the same physics. Files the spec names (meshes, textures, height
fields) are copied into ``scene_assets/`` beside it.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import shutil
from pathlib import Path

import mujoco
import numpy as np

from lap_warp.errors import LapWarpError
from lap_warp.files import atomic_path
from lap_warp.paths import resolve_path
from lap_warp.sim.scene import load_spec

SCENE_FILE = "scene.xml"
ASSET_DIR = "scene_assets"
# Actuator fields an in-place edit of the compiled model may change (``pd_servos``).
_ACTUATOR_FIELDS = ("gear", "gaintype", "gainprm", "biastype", "biasprm", "forcelimited", "forcerange",
                    "ctrllimited", "ctrlrange")


def task_spec(task) -> tuple[mujoco.MjSpec, Path]:
    """The spec the task's model was compiled from, and the folder its files are relative to."""
    if task.cfg.robots:
        first = next(iter(task.robot_cfgs.values()))[0]
        spec = task.build_scene()
        for key in list(spec.keys):  # as ``compile_scene`` drops them
            spec.delete(key)
        return spec, resolve_path(first.model).parent
    path = resolve_path(task.cfg.robot.model)
    if getattr(task, "terrain", None) is not None:  # the robot on its terrain, the height field's samples inline
        return task.terrain_scene(), path.parent
    return load_spec(path), path.parent


def carry_model_edits(spec: mujoco.MjSpec, mjm: mujoco.MjModel) -> None:
    """Put into ``spec`` what the task changed in its compiled model ``mjm``:
    every physics option, and each actuator's gains, biases and ranges."""
    for name in dir(spec.option):
        if name.startswith("_") or not hasattr(mjm.opt, name):
            continue
        value = getattr(mjm.opt, name)
        with contextlib.suppress(AttributeError, TypeError):  # read-only or differently typed: left as it is
            setattr(spec.option, name, value.copy() if isinstance(value, np.ndarray) else value)
    if len(spec.actuators) != mjm.nu:
        raise LapWarpError(f"the task's spec has {len(spec.actuators)} actuators, its model {mjm.nu}")
    for i, actuator in enumerate(spec.actuators):
        for field in _ACTUATOR_FIELDS:
            value = getattr(mjm, f"actuator_{field}")[i]
            current = getattr(actuator, field)
            if isinstance(current, np.ndarray) or hasattr(current, "__len__"):
                current[:] = value[: len(current)]
            else:
                setattr(actuator, field, type(current)(value))


@contextlib.contextmanager
def _full_precision():
    """MuJoCo writes 6 significant digits unless told otherwise; 17 read back as the same
    double. The switch is an exported but private function of the library (thread-local):
    where it is missing the XML is written as usual, and the read-back check says how far off it is."""
    lib = Path(mujoco.__file__).parent
    found = sorted(lib.glob("libmujoco.so*")) + sorted(lib.glob("libmujoco*.dylib")) + sorted(lib.glob("mujoco*.dll"))
    setter = getter = None
    with contextlib.suppress(OSError, AttributeError, IndexError):
        native = ctypes.CDLL(str(found[0]))
        setter, getter = native._mjPRIVATE__set_xml_precision, native._mjPRIVATE__get_xml_precision
        setter.argtypes, setter.restype, getter.restype = [ctypes.c_int], None, ctypes.c_int
    if setter is None:
        yield
        return
    previous = getter()
    setter(17)
    try:
        yield
    finally:
        setter(previous)


def _copy_assets(spec: mujoco.MjSpec, model_dir: Path, asset_dir: Path) -> list[Path]:
    """Copy every file the spec names into ``asset_dir`` and point the spec at the copies."""
    copied: dict[str, Path] = {}
    kinds = ((spec.meshes, spec.compiler.meshdir), (spec.hfields, spec.compiler.meshdir),
             (spec.textures, spec.compiler.texturedir))
    for elements, folder in kinds:
        for element in elements:
            if not element.file:
                continue
            source = Path(element.file)
            if not source.is_absolute():
                source = model_dir / (folder or "") / source
            if not source.is_file():
                raise LapWarpError(f"the scene names the file {source}, which does not exist")
            name = source.name
            while name in copied and copied[name] != source:
                name = f"_{name}"
            copied[name] = source
            element.file = name
    spec.compiler.meshdir = spec.compiler.texturedir = ASSET_DIR
    if copied:
        asset_dir.mkdir(parents=True, exist_ok=True)
        for name, source in copied.items():
            shutil.copyfile(source, asset_dir / name)
    return [asset_dir / name for name in copied]


def model_differences(a: mujoco.MjModel, b: mujoco.MjModel) -> dict[str, float]:
    """Numeric fields of two models that differ: the largest absolute difference of each
    (inf where the sizes differ)."""
    out = {}
    for name in dir(a):
        # actuator_acc0 is derived by the compiler from the gears, for the compiler's own use (the
        # servos' dampratio); an in-place edit of the gears leaves the simulated model's stale.
        if name.startswith("_") or name == "actuator_acc0":
            continue
        try:
            x, y = getattr(a, name), getattr(b, name)
        except Exception:  # a field the bindings cannot read here
            continue
        if not isinstance(x, np.ndarray) or x.dtype.kind not in "fiub":
            continue
        if x.shape != y.shape:
            out[name] = float("inf")
        elif x.size and not np.array_equal(x, y, equal_nan=True):
            out[name] = float(np.nanmax(np.abs(x.astype(np.float64) - y.astype(np.float64))))
    for name in ("timestep", "impratio", "tolerance", "iterations", "ls_iterations", "cone", "integrator"):
        if getattr(a.opt, name) != getattr(b.opt, name):
            out[f"opt.{name}"] = abs(float(getattr(a.opt, name)) - float(getattr(b.opt, name)))
    return out


def export_scene(task, out_dir: Path) -> dict:
    """Write ``scene.xml`` (and ``scene_assets/``) of ``task``'s simulated model into
    ``out_dir``; returns its sha256 and the asset files. Raises ``LapWarpError`` (and
    writes no scene.xml) where the file read back differs from the simulated model."""
    spec, model_dir = task_spec(task)
    carry_model_edits(spec, task.sim.mjm)
    assets = _copy_assets(spec, model_dir, out_dir / ASSET_DIR)
    with _full_precision():
        xml = spec.to_xml()
    with atomic_path(out_dir / SCENE_FILE) as tmp:
        tmp.write_text(xml)
        # Read back from the folder it lies in, so that the asset paths resolve as they will.
        probe = out_dir / f".{SCENE_FILE}.check.xml"
        shutil.copyfile(tmp, probe)
        try:
            loaded = mujoco.MjModel.from_xml_path(str(probe))
        except ValueError as e:
            raise LapWarpError(f"the exported {SCENE_FILE} does not load: {e}") from None
        finally:
            probe.unlink(missing_ok=True)
        differ = model_differences(task.sim.mjm, loaded)
        if differ:
            worst = ", ".join(f"{k} ({v:.3g})" for k, v in sorted(differ.items())[:6])
            raise LapWarpError(f"the exported {SCENE_FILE} differs from the simulated model in {worst}")
    return {"file": SCENE_FILE, "sha256": hashlib.sha256(xml.encode()).hexdigest(),
            "assets": [str(p.relative_to(out_dir)) for p in assets]}
