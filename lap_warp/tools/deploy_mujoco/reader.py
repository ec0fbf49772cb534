"""Reading an export: policy.onnx's metadata, scene.xml checked against it, and the velocity
command (``--command``, ``--command_schedule`` or the fixed command trained with)."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import mujoco
import numpy as np
import onnxruntime

from .state import DeployError
from .terms import TERMS

REQUIRED_KEYS = ("joint_names", "default_joint_pos", "action_type", "control_dt", "physics_dt", "observation_terms",
                 "command_names", "command_ranges", "latency_steps", "model_sha256", "robots", "joined_root",
                 "phase_cycle_steps")


def read_export(policy: Path, scene: Path):
    for path in (policy, scene):
        if not path.is_file():
            raise DeployError(f"{path} not found")
    session = onnxruntime.InferenceSession(str(policy), providers=["CPUExecutionProvider"])
    raw = session.get_modelmeta().custom_metadata_map
    missing = [k for k in REQUIRED_KEYS if k not in raw]
    if missing:
        raise DeployError(f"{policy} carries no deployment metadata {missing} (export it with lap-warp's play.py)")
    meta = {k: json.loads(v) for k, v in raw.items()}
    digest = hashlib.sha256(scene.read_bytes()).hexdigest()
    if digest != meta["model_sha256"]:
        raise DeployError(f"{scene} is not the scene {policy} was exported with (sha256 {digest[:12]}..., "
                          f"the metadata's {meta['model_sha256'][:12]}...)")
    functions = {t["function"] for t in meta["observation_terms"]}
    unknown = sorted(functions - set(TERMS))
    if unknown:
        raise DeployError(f"observation terms {unknown} are unknown to this runner; it reads {sorted(TERMS)}")
    # An export written before the raw action was an output has the command alone (no policy_outputs).
    if "last_action" in functions and "action" not in [o.name for o in session.get_outputs()]:
        raise DeployError(f"{policy} outputs no raw action, which its last_action term reads: "
                          "export it again with lap-warp's play.py")
    try:
        model = mujoco.MjModel.from_xml_path(str(scene))
    except ValueError as e:
        raise DeployError(f"{scene} does not load: {e}") from None
    return session, meta, model


def read_schedule(path: Path, names: list[str]) -> np.ndarray:
    """[K, 1 + C] (time, command) rows of a schedule file; a yaw rate only where the task has one."""
    if not path.is_file():
        raise DeployError(f"--command_schedule {path} is not a file")
    rows = []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if line:
            try:
                rows.append([float(v) for v in line.replace(",", " ").split()])
            except ValueError:
                raise DeployError(f"{path} line {number}: expected 'time vx vy [yaw]', got '{line}'") from None
    if not rows or len({len(r) for r in rows}) != 1 or len(rows[0]) not in (3, 4):
        raise DeployError(f"{path}: lines 'time vx vy' or 'time vx vy yaw', all alike, at least one")
    table = np.array(rows)
    if table[0, 0] != 0.0 or np.any(np.diff(table[:, 0]) <= 0) or not np.isfinite(table).all():
        raise DeployError(f"{path}: times must start at 0 and rise, every value finite")
    return np.column_stack((table[:, 0], np.array([check_command(r[1:], names) for r in table])))


def check_command(values, names: list[str]) -> list[float]:
    values = [float(v) for v in values]
    if not names:
        raise DeployError("this policy takes no velocity command: drop --command / --command_schedule")
    if len(values) not in (2, 3) or not all(map(math.isfinite, values)):
        raise DeployError(f"a velocity command is VX VY [YAW], finite, got {values}")
    if any(values[len(names):]):
        raise DeployError(f"this policy takes no yaw-rate command (its command: {' '.join(names)}): give VX VY")
    values = values[:len(names)]
    return values + [0.0] * (len(names) - len(values))  # VX VY to a policy with a yaw rate: none


def command_table(args, meta) -> np.ndarray:
    names, ranges = meta["command_names"], meta["command_ranges"]
    if args.command is not None and args.command_schedule is not None:
        raise DeployError("give --command or --command_schedule, not both")
    if args.command is not None:
        return np.array([[0.0, *check_command(args.command, names)]])
    if args.command_schedule is not None:
        return read_schedule(Path(args.command_schedule), names)
    if not names:
        return np.zeros((1, 1))
    if any(lo != hi for lo, hi in ranges):
        raise DeployError(f"the policy was trained on commands {names} in {ranges}: give --command")
    return np.array([[0.0, *(lo for lo, _ in ranges)]])
