"""Action terms: from the policy's raw output to the motor command.

PPO samples and scores the raw output; an action term turns its slice of it
into the command its robot's actuators get in ``ctrl`` (for torque control
the normalised torque, torque / gear, in [-1, 1]). Every term is one protocol:

  raw_dim      the width of its slice of the policy's output;
  action_dim   the number of actuators it commands;
  forward(raw) the command, as a torch module, which is also its exported
               form: ``export.py`` folds the task's term into the deployable
               network as it is, so each formula and clip is written once.

``ActionGroup`` is a term made of terms, one per robot: the raw output is the
concatenation of their slices, the command that of their commands, put in
the order of the model's actuators.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import torch
from torch import nn

from lap_warp.errors import LapWarpError


@dataclass
class ActionsCfg:
    """How the policy's output becomes joint torques."""

    type: Literal["torque", "latent", "position", "reference_torque", "residual_pd"] = "torque"
    prior: str | None = None  # latent: decoder file (relative paths from the project root)
    full_action_weight: float = 0.1  # latent: w in (1 - w) * decoder(z) + w * a_full
    # position: joint targets standing pose + position_scale * clip(raw), held by a PD law
    # tau = kp (target - q) - kd qd at every physics sub-step, clipped to the motors' torque limits.
    kp: float | tuple[float, ...] = 0.0  # N m / rad: one for every joint, or one per joint in joint order
    kd: float | tuple[float, ...] = 0.0  # N m s / rad
    # rad of target offset per unit of raw output: one for every joint, or one per joint.
    # With ``prior`` the raw output goes through a prior fitted on joint positions first.
    position_scale: float | tuple[float, ...] = 1.0
    # reference_torque: a constant bias from this JSON file (the torques that hold the standing
    # pose, python -m lap_warp.tools.standing_torques) instead of the demo's torques at the phase.
    reference_torques: str | None = None
    # residual_pd: the fraction of the training budget over which the PD guidance (gains kp, kd)
    # decays linearly from 1 to 0.
    guidance_decay: float = 0.5


# What an action term may read from the task before each step, by name (``ActionTerm.inputs``).
ACTION_INPUTS = {
    "phase": "the gait phase [N] (long), of the state acted on",
    "joint_pos": "its robot's joint angles [N, J] (rad)",
    "joint_vel": "its robot's joint velocities [N, J] (rad/s)",
}


class ActionTerm(nn.Module):
    """The protocol: the ints ``raw_dim`` and ``action_dim``, set by each term,
    and ``forward(raw [N, raw_dim]) -> [N, action_dim]`` (scriptable). A term
    that reads the task's state declares it in ``inputs`` (names of
    ``ACTION_INPUTS``): before each step the task hands it those values
    through ``set_inputs`` (inside a group or a position term too)."""

    inputs: tuple[str, ...] = ()

    def set_inputs(self, **values: torch.Tensor) -> None:
        for name, value in values.items():
            setattr(self, name, value)

    def export_problem(self) -> str | None:
        """Why this term cannot be exported as it is, or None."""
        return None


def input_terms(term: nn.Module) -> list[ActionTerm]:
    """The terms in ``term`` (itself, the members of a group, a position term's inner one)
    that declare inputs."""
    for m in term.modules():
        unknown = set(getattr(m, "inputs", ())) - set(ACTION_INPUTS)
        if unknown:
            raise LapWarpError(f"action term {type(m).__name__} declares unknown inputs {sorted(unknown)}; "
                               f"the task provides {sorted(ACTION_INPUTS)}")
    return [m for m in term.modules() if getattr(m, "inputs", ())]


class TorqueAction(ActionTerm):
    """Direct torque control: the raw output, clipped to [-1, 1], is the command."""

    def __init__(self, action_dim: int):
        super().__init__()
        self.action_dim = action_dim
        self.raw_dim = action_dim

    def forward(self, raw: torch.Tensor) -> torch.Tensor:
        return raw.clamp(-1.0, 1.0)


class CommandAction(ActionTerm):
    """The raw output is the command itself (an exported policy's output)."""

    def __init__(self, action_dim: int):
        super().__init__()
        self.action_dim = self.raw_dim = action_dim

    def forward(self, raw: torch.Tensor) -> torch.Tensor:
        return raw


class LatentPriorAction(ActionTerm):
    """Latent action prior plus a weighted residual in the full action space.

    The raw output is ``[z (latent_dim) | a_full (action_dim)]``; both parts are
    clipped to [-1, 1] and the command is ``(1 - w) * decoder(z) + w * a_full``
    with the decoder frozen.
    """

    def __init__(self, decoder: torch.nn.Module, latent_dim: int, action_dim: int, full_action_weight: float):
        super().__init__()
        if not 0.0 <= full_action_weight <= 1.0:
            raise LapWarpError(f"actions.full_action_weight must be in [0, 1], got {full_action_weight}")
        self.decoder = decoder.eval()
        for p in self.decoder.parameters():
            p.requires_grad_(False)
        self.latent_dim = latent_dim
        self.action_dim = action_dim
        self.raw_dim = latent_dim + action_dim
        self.w = full_action_weight

    def forward(self, raw: torch.Tensor) -> torch.Tensor:
        raw = raw.clamp(-1.0, 1.0)
        z, a_full = raw[:, : self.latent_dim], raw[:, self.latent_dim :]
        with torch.no_grad():
            prior = self.decoder(z)
        return (1.0 - self.w) * prior + self.w * a_full


class PositionAction(ActionTerm):
    """Joint position targets, ``standing + scale * clip(u, -1, 1)`` (rad), with
    ``u`` the raw output, or the output of ``inner`` (a latent prior fitted on
    the demo's normalised joint positions), written to ``ctrl`` of actuators
    made PD servos by ``pd_servos``: MuJoCo then applies the PD law at every
    physics sub-step, inside the captured step, within the motors' torque limits."""

    def __init__(self, standing_joint_pos: torch.Tensor, scale, inner: ActionTerm | None = None):
        super().__init__()
        self.register_buffer("standing", standing_joint_pos.detach().clone().float())
        scale = torch.as_tensor(scale, dtype=torch.float32, device=self.standing.device)
        if scale.numel() not in (1, self.standing.numel()):
            raise LapWarpError(f"actions.position_scale has {scale.numel()} values for {self.standing.numel()} joints")
        self.register_buffer("scale", scale.expand_as(self.standing).clone())
        self.inner = inner
        self.action_dim = int(standing_joint_pos.numel())
        self.raw_dim = inner.raw_dim if inner is not None else self.action_dim

    def forward(self, raw: torch.Tensor) -> torch.Tensor:
        u = raw if self.inner is None else self.inner(raw)
        return self.standing + self.scale * u.clamp(-1.0, 1.0)


def pd_servos(mjm, actuator_ids: list[int], kp, kd) -> None:
    """Turn the torque motors ``actuator_ids`` of ``mjm`` (in place) into PD
    position servos: ctrl is the joint target (within the joint's range),
    the force ``kp (ctrl - q) - kd qd`` is clipped to the torque the motor could
    give (gear x its ctrl limit), and the gear becomes 1 (force in N m).
    ``kp`` and ``kd``: one gain for every servo, or one per servo."""
    import mujoco

    from lap_warp.sim.core import motor_torque_limits

    n = len(actuator_ids)
    gains = []
    for name, value in (("kp", kp), ("kd", kd)):
        values = [float(v) for v in value] if isinstance(value, (list, tuple)) else [float(value)] * n
        if len(values) != n:
            raise LapWarpError(f"actions.{name} has {len(values)} gains for {n} joints: give one, or one per joint")
        gains.append(values)
    if min(gains[0]) <= 0.0 or min(gains[1]) < 0.0:
        raise LapWarpError(f"position actions need actions.kp > 0 and actions.kd >= 0, got kp={kp}, kd={kd}")
    for a, kp, kd in zip(actuator_ids, *gains):
        if mjm.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT or mjm.actuator_biastype[a] != mujoco.mjtBias.mjBIAS_NONE:
            raise LapWarpError(f"actuator {a} is not a joint torque motor: it cannot be made a PD servo")
        (limit,) = motor_torque_limits(mjm, [a])
        if limit == float("inf"):
            raise LapWarpError(f"actuator {a} has no torque limit to keep (neither ctrlrange nor forcerange)")
        joint = int(mjm.actuator_trnid[a, 0])
        mjm.actuator_gear[a] = (1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        mjm.actuator_gaintype[a] = mujoco.mjtGain.mjGAIN_FIXED
        mjm.actuator_gainprm[a] = 0.0
        mjm.actuator_gainprm[a, 0] = kp
        mjm.actuator_biastype[a] = mujoco.mjtBias.mjBIAS_AFFINE
        mjm.actuator_biasprm[a] = 0.0
        mjm.actuator_biasprm[a, 1:3] = (-kp, -kd)
        mjm.actuator_forcelimited[a] = 1
        mjm.actuator_forcerange[a] = (-limit, limit)
        mjm.actuator_ctrllimited[a] = int(mjm.jnt_limited[joint])
        mjm.actuator_ctrlrange[a] = mjm.jnt_range[joint]


class ReferenceTorqueAction(ActionTerm):
    """Torque control biased by a reference: ``clip(clip(raw) + table[phase])``,
    with ``table`` [L, J] the demonstration's torque commands over its cycle
    (or one row: a constant bias). The task hands the term its phase before
    each step (its ``inputs``); a table of several rows cannot be exported,
    since the deployed network would need the phase as an input."""

    inputs = ("phase",)

    def __init__(self, table: torch.Tensor):
        super().__init__()
        self.register_buffer("table", table.detach().clone().float())
        self.action_dim = self.raw_dim = int(table.shape[1])
        self.phase = torch.zeros(1, dtype=torch.long, device=table.device)

    def forward(self, raw: torch.Tensor) -> torch.Tensor:
        bias = self.table[0] if self.table.shape[0] == 1 else self.table[self.phase]
        return (raw.clamp(-1.0, 1.0) + bias).clamp(-1.0, 1.0)

    def export_problem(self) -> str | None:
        if self.table.shape[0] > 1:
            return (f"the action depends on the phase (a reference torque table of {self.table.shape[0]} rows): "
                    "the deployed network has no phase input")
        return None


class ResidualPDAction(ActionTerm):
    """Torque control guided by the demonstration (residual RL, decaying as in
    DecAP): ``clip(clip(raw) + g * (kp (q_ref[phase] - q) - kd qd) / limit)``,
    with ``q_ref`` the demo's joint angles at the phase, ``q``, ``qd`` the
    robot's joints at the step's start and ``limit`` its motors' torque limits.
    The guidance ``g`` falls linearly from 1 to 0 over the first ``decay`` of the
    training budget (``set_progress``); the task hands the term its phase and
    its robot's joints before each step. With ``g = 0`` it is plain torque
    control, and only then exportable."""

    inputs = ("phase", "joint_pos", "joint_vel")

    def __init__(self, joint_targets: torch.Tensor, kp, kd, torque_limit: torch.Tensor, decay: float):
        super().__init__()
        if not 0.0 < decay <= 1.0:
            raise LapWarpError(f"actions.guidance_decay must be in (0, 1], got {decay}")
        n = joint_targets.shape[1]
        gain = lambda v: torch.as_tensor(v, dtype=torch.float32).expand(n).clone()  # noqa: E731
        self.register_buffer("targets", joint_targets.detach().clone().float())
        self.register_buffer("kp_over_limit", gain(kp).to(torque_limit.device) / torque_limit)
        self.register_buffer("kd_over_limit", gain(kd).to(torque_limit.device) / torque_limit)
        self.action_dim = self.raw_dim = n
        self.decay = float(decay)
        self.guidance = 1.0
        self.phase = torch.zeros(1, dtype=torch.long, device=joint_targets.device)
        self.joint_pos = self.joint_vel = None

    def set_progress(self, fraction: float) -> None:
        """Where training is, as a fraction of its budget."""
        self.guidance = max(0.0, 1.0 - fraction / self.decay)

    def forward(self, raw: torch.Tensor) -> torch.Tensor:
        command = raw.clamp(-1.0, 1.0)
        if self.guidance > 0.0:
            pd = self.kp_over_limit * (self.targets[self.phase] - self.joint_pos) - self.kd_over_limit * self.joint_vel
            command = command + self.guidance * pd
        return command.clamp(-1.0, 1.0)

    def export_problem(self) -> str | None:
        if self.guidance > 0.0:
            return (f"the PD guidance is still on (factor {self.guidance:.3f}): the deployed network has no "
                    "demo phase or joint input; export a policy from past the decay")
        return None


def progress_terms(term: nn.Module) -> list:
    """The terms in ``term`` that follow the training's progress (``set_progress``)."""
    return [m for m in term.modules() if hasattr(m, "set_progress")]


class ActionGroup(ActionTerm):
    """Several terms side by side, one per robot: term k reads its slice of the
    raw output and commands the actuators ``actuator_ids[k]``; together the
    terms command every actuator of the model once."""

    def __init__(self, terms: list[ActionTerm], actuator_ids: list[list[int]]):
        super().__init__()
        if len(terms) != len(actuator_ids):
            raise LapWarpError(f"{len(terms)} action terms for {len(actuator_ids)} robots")
        for term, ids in zip(terms, actuator_ids):
            if term.action_dim != len(ids):
                raise LapWarpError(f"an action term commands {term.action_dim} actuators, its robot has {len(ids)}")
        order = [a for ids in actuator_ids for a in ids]
        if sorted(order) != list(range(len(order))):
            raise LapWarpError(f"the robots' actuators {order} are not each of the model's actuators once")
        self.terms = nn.ModuleList(terms)
        self.raw_dims = [t.raw_dim for t in terms]
        self.raw_dim = sum(self.raw_dims)
        self.action_dim = len(order)
        # Position in the concatenated commands of each actuator, in the model's order.
        self.register_buffer("ctrl_order", torch.argsort(torch.tensor(order)))

    def export_problem(self) -> str | None:
        return next((p for p in (t.export_problem() for t in self.terms) if p), None)

    def forward(self, raw: torch.Tensor) -> torch.Tensor:
        commands = []
        start = 0
        for k, term in enumerate(self.terms):
            commands.append(term(raw[:, start : start + self.raw_dims[k]]))
            start += self.raw_dims[k]
        return torch.cat(commands, dim=-1).index_select(1, self.ctrl_order)


def load_reference_torques(path, joint_names, device) -> torch.Tensor:
    """The constant torque commands [J] of a JSON file ``{"joint_names": [...], "command": [...]}``,
    in the order of ``joint_names`` (matched by name)."""
    import json
    from pathlib import Path

    path = Path(path)
    if not path.is_file():
        raise LapWarpError(f"reference torques not found: {path} (python -m lap_warp.tools.standing_torques makes them)")
    data = json.loads(path.read_text())
    saved = dict(zip(data["joint_names"], data["command"]))
    if set(saved) != set(joint_names):
        raise LapWarpError(f"{path} names joints {sorted(saved)}, the robot's are {sorted(joint_names)}")
    return torch.tensor([saved[j] for j in joint_names], dtype=torch.float32, device=device)


def make_action_term(cfg: ActionsCfg, action_dim: int, joint_names, device, resolve_path,
                     standing_joint_pos: torch.Tensor | None = None, reference=None,
                     torque_limit: torch.Tensor | None = None) -> ActionTerm:
    """Build the configured action term; ``resolve_path`` turns config paths into
    files, ``reference`` is the task's demonstration (``lap_warp.mdp.reference``)."""
    if cfg.type == "torque":
        return TorqueAction(action_dim).to(device)
    if cfg.type == "position":
        inner = None
        if cfg.prior:
            inner = _latent_term(cfg, action_dim, joint_names, device, resolve_path, "joint_pos",
                                 (standing_joint_pos, cfg.position_scale))
        return PositionAction(standing_joint_pos, cfg.position_scale, inner).to(device)
    if cfg.type == "residual_pd":
        if reference is None:
            raise LapWarpError("actions.type=residual_pd needs style.demo (the poses it guides toward)")
        if float(torch.as_tensor(cfg.kp, dtype=torch.float32).min()) <= 0.0:
            raise LapWarpError("actions.type=residual_pd needs actions.kp > 0 (and kd >= 0): the expert's gains")
        return ResidualPDAction(reference.pose[:, 4:], cfg.kp, cfg.kd, torque_limit, cfg.guidance_decay).to(device)
    if cfg.type == "reference_torque" and cfg.reference_torques:
        return ReferenceTorqueAction(load_reference_torques(resolve_path(cfg.reference_torques), joint_names,
                                                            device)[None]).to(device)
    if cfg.type == "reference_torque":
        if reference is None:
            raise LapWarpError("actions.type=reference_torque needs style.demo (the demonstration's torques)")
        return ReferenceTorqueAction(reference.actions).to(device)
    if not cfg.prior:
        raise LapWarpError("actions.type=latent needs actions.prior (a decoder file fitted with lap_warp.prior)")
    return _latent_term(cfg, action_dim, joint_names, device, resolve_path, "actions")


def _latent_term(cfg: ActionsCfg, action_dim: int, joint_names, device, resolve_path, field: str,
                 normalisation=None) -> LatentPriorAction:
    """The latent prior of ``cfg.prior``, which must have been fitted on the demo's
    ``field`` ("actions": torques; "joint_pos": joint positions, normalised as
    ``normalisation`` = (offset, scale) says: the task's standing pose and position scale)."""
    from lap_warp.prior.autoencoder import load_decoder

    path = resolve_path(cfg.prior)
    decoder, meta = load_decoder(path, action_dim=action_dim, joint_names=joint_names, device=device)
    fitted_on = meta.get("field", "actions")
    if fitted_on != field:
        raise LapWarpError(f"prior {path} was fitted on the demo's {fitted_on}; actions.type={cfg.type} needs one "
                           f"fitted on its {field} (python -m lap_warp.prior --field {field})")
    if normalisation is not None:
        offset, scale = (torch.as_tensor(v, dtype=torch.float64).cpu().expand(action_dim) for v in normalisation)
        saved = meta["normalisation"]
        if not (torch.allclose(offset, torch.tensor(saved["offset"], dtype=torch.float64), atol=1e-6)
                and torch.allclose(scale, torch.tensor(saved["scale"], dtype=torch.float64), atol=1e-6)):
            raise LapWarpError(f"prior {path} normalised joint positions by offset {saved['offset']} and scale "
                               f"{saved['scale']}; the task's standing pose is {offset.tolist()} and its "
                               f"actions.position_scale {scale.tolist()}")
    return LatentPriorAction(decoder, int(meta["latent_dim"]), action_dim, cfg.full_action_weight).to(device)
