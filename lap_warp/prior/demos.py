"""Expert demonstrations: one gait cycle of state-action pairs in one ``.npz``.

Why a format of our own: the style reward, the demo-state resets and the
latent action prior all read the same few arrays, and a file made for
another robot (or another joint order) must be refused with a clear message
rather than silently produce a wrong reference. The file holds plain arrays
plus one JSON string ``metadata`` (robot, speed, the command that made it,
the model's sha256, ...), so it loads with ``numpy.load`` alone and needs no
pickle.

Arrays (T samples at ``rate_hz``, J actuated joints, model sizes nq / nv):
  qpos [T, nq], qvel [T, nv]     full MuJoCo states, for resets from demo states
  joint_pos [T, J], joint_vel [T, J]
  trunk_height [T], trunk_rpy [T, 3] (roll, pitch, yaw in radians)
  base_lin_vel [T, 3]            world frame
  actions [T, J]                 torque / gear, in [-1, 1]
  joint_names [J]                the order of every per-joint column
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lap_warp.errors import LapWarpError
from lap_warp.files import atomic_path

# Per-sample arrays and their trailing shape: "J" = number of joints,
# "nq" / "nv" = model sizes (checked only when the caller gives them).
_ARRAYS = {
    "qpos": ("nq",),
    "qvel": ("nv",),
    "joint_pos": ("J",),
    "joint_vel": ("J",),
    "trunk_height": (),
    "trunk_rpy": (3,),
    "base_lin_vel": (3,),
    "actions": ("J",),
}
_REQUIRED_KEYS = ("rate_hz", "joint_names", "metadata", *_ARRAYS)
# Arrays whose columns follow ``joint_names`` (reordered together).
_PER_JOINT = ("joint_pos", "joint_vel", "actions")
# Small slack for float32 round-off when checking the action range.
_ACTION_TOL = 1e-6


@dataclass
class Demonstration:
    """One demonstration; see the module docstring for the array layout."""

    rate_hz: float
    joint_names: tuple[str, ...]
    qpos: np.ndarray
    qvel: np.ndarray
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    trunk_height: np.ndarray
    trunk_rpy: np.ndarray
    base_lin_vel: np.ndarray
    actions: np.ndarray
    metadata: dict = field(default_factory=dict)

    @property
    def num_steps(self) -> int:
        """Number of samples T (one gait cycle for the expert demos)."""
        return int(self.actions.shape[0])

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    def reorder(self, joint_names) -> "Demonstration":
        """The same demo with its per-joint columns in the order ``joint_names``.

        Joints are matched by name, never by position, because two models of
        one robot may list their joints differently. ``qpos`` / ``qvel`` are
        full model states and are left as they are.
        """
        joint_names = tuple(joint_names)
        _check_same_joints(self.joint_names, joint_names)
        index = [self.joint_names.index(n) for n in joint_names]
        columns = {k: getattr(self, k)[:, index] for k in _PER_JOINT}
        return dataclasses.replace(self, joint_names=joint_names, **columns)


def model_checksum(xml_path) -> str:
    """sha256 (hex) of a model file, stored in demos and priors so that a file
    made with another model version can be recognised."""
    path = Path(xml_path)
    if not path.is_file():
        raise LapWarpError(f"model file not found: {path}")
    return hashlib.sha256(path.read_bytes()).hexdigest()


def file_checksum(path) -> str:
    """sha256 (hex) of any file (the prior records the demo it was fitted on)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def save_demo(path, demo: Demonstration) -> None:
    """Write ``demo`` to ``path`` (.npz), atomically: a temp file in the same
    folder is renamed over the target, so a reader never sees half a file."""
    _validate(demo, source="demonstration to save")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {k: np.asarray(getattr(demo, k), dtype=np.float64) for k in _ARRAYS}
    arrays["rate_hz"] = np.float64(demo.rate_hz)
    arrays["joint_names"] = np.array(demo.joint_names, dtype=np.str_)
    arrays["metadata"] = np.array(json.dumps(demo.metadata, sort_keys=True))
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)


def load_demo(path, joint_names=None, nq: int | None = None, nv: int | None = None) -> Demonstration:
    """Read and check a demonstration file.

    ``joint_names`` (the robot's actuated joints, in its order): the demo
    must hold exactly these joints, and its per-joint columns are returned in
    this order. ``nq`` / ``nv``: the model's sizes, checked against the
    stored full states. Raises ``LapWarpError`` saying what is wrong.
    """
    path = Path(path)
    if not path.is_file():
        raise LapWarpError(
            f"demonstration file not found: {path} (each robot's expert makes one, e.g. python -m robots.a1.expert --out {path})"
        )
    try:
        with np.load(path, allow_pickle=False) as data:
            raw = {k: data[k] for k in data.files}
    except Exception as e:  # zip / format errors of every kind
        raise LapWarpError(f"could not read demonstration {path}: not a valid .npz file ({e})") from None
    missing = [k for k in _REQUIRED_KEYS if k not in raw]
    if missing:
        raise LapWarpError(
            f"demonstration {path} lacks the keys {missing}; a demo needs {list(_REQUIRED_KEYS)}"
        )
    try:
        metadata = json.loads(str(raw["metadata"]))
    except json.JSONDecodeError as e:
        raise LapWarpError(f"demonstration {path}: 'metadata' is not a JSON string ({e})") from None
    if not isinstance(metadata, dict):
        raise LapWarpError(f"demonstration {path}: 'metadata' must be a JSON object, got {type(metadata).__name__}")
    names = raw["joint_names"]
    if names.ndim != 1 or names.dtype.kind != "U":
        raise LapWarpError(f"demonstration {path}: 'joint_names' must be a 1-D array of strings")
    if raw["rate_hz"].shape != () or not np.isfinite(raw["rate_hz"]) or float(raw["rate_hz"]) <= 0:
        raise LapWarpError(f"demonstration {path}: 'rate_hz' must be one positive number, got {raw['rate_hz']!r}")
    demo = Demonstration(
        rate_hz=float(raw["rate_hz"]),
        joint_names=tuple(str(n) for n in names),
        metadata=metadata,
        **{k: np.asarray(raw[k], dtype=np.float64) for k in _ARRAYS},
    )
    _validate(demo, source=f"demonstration {path}", nq=nq, nv=nv)
    if joint_names is not None:
        try:
            demo = demo.reorder(joint_names)
        except LapWarpError as e:
            raise LapWarpError(f"demonstration {path}: {e}") from None
    return demo


def _check_same_joints(have, want) -> None:
    """Raise unless ``have`` and ``want`` name the same joints (any order)."""
    have, want = tuple(have), tuple(want)
    if len(set(have)) != len(have):
        raise LapWarpError(f"joint names repeat: {list(have)}")
    extra = [n for n in have if n not in want]
    lacking = [n for n in want if n not in have]
    if extra or lacking:
        raise LapWarpError(
            f"joint names do not match the robot's: not in the robot {extra}, missing from the demo {lacking}; "
            f"the robot's joints are {list(want)}"
        )


def _validate(demo: Demonstration, source: str, nq: int | None = None, nv: int | None = None) -> None:
    """Shapes consistent, values finite, actions in [-1, 1]."""
    sizes = {"J": len(demo.joint_names), "nq": nq, "nv": nv}
    steps = None
    for key, trailing in _ARRAYS.items():
        arr = np.asarray(getattr(demo, key))
        expected = tuple(sizes[d] if isinstance(d, str) else d for d in trailing)
        shape_ok = arr.ndim == 1 + len(trailing) and all(
            e is None or a == e for a, e in zip(arr.shape[1:], expected)
        )
        if not shape_ok:
            want = "[T" + "".join(f", {e if e is not None else d}" for e, d in zip(expected, trailing)) + "]"
            raise LapWarpError(f"{source}: '{key}' has shape {list(arr.shape)}, expected {want}")
        if steps is None:
            steps = arr.shape[0]
        elif arr.shape[0] != steps:
            raise LapWarpError(
                f"{source}: '{key}' has {arr.shape[0]} samples but 'qpos' has {steps}; all arrays need the same T"
            )
        if not np.all(np.isfinite(arr)):
            bad = int(np.count_nonzero(~np.isfinite(arr)))
            raise LapWarpError(f"{source}: '{key}' holds {bad} non-finite values (NaN or inf)")
    if steps == 0:
        raise LapWarpError(f"{source}: holds no samples (T = 0)")
    worst = float(np.max(np.abs(demo.actions)))
    if worst > 1.0 + _ACTION_TOL:
        raise LapWarpError(f"{source}: actions must lie in [-1, 1] (torque / gear), largest |action| is {worst:.4f}")
