"""A trained policy as one self-contained network: observation in, torque command out.

The exported network folds in everything between the "policy" observation
group and the motor command, so a deployment needs no rsl-rl and no lap-warp:

    obs [B, obs_dim] -> observation normaliser -> actor MLP (mean, no sampling)
        -> the task's action term, as it is (torque: clip; latent: (1 - w) * decoder(clip(z))
           + w * clip(a_full); a group: each robot's term on its slice)
        -> clip to the actuators' ctrlrange -> command [B, J]

The command is the normalised torque (torque / gear) that the task writes to
MuJoCo's ``ctrl``. Beside it, the network gives the actor's raw output, the
``action`` [B, A] the task's ``last_action`` observation reads back: ONNX's
second output, TorchScript's ``command_and_action(obs)`` (its ``forward`` stays
the command alone). Both files (TorchScript ``policy.pt`` and ``policy.onnx``)
are checked, both outputs, against the torch pipeline (the runner's inference
policy, then the task's action term) before they are put in place. An export
written before the ``action`` output existed has the command alone: its
metadata has no ``policy_outputs``.
"""

from __future__ import annotations

import copy
from pathlib import Path

import torch
from tensordict import TensorDict
from torch import nn

from lap_warp.errors import LapWarpError
from lap_warp.files import atomic_path
from lap_warp.output.rollout import OBS_GROUP, ctrl_limits

CHECK_TOL = 1e-5  # largest |exported - torch pipeline| accepted
CHECK_SAMPLES = 512  # random observations in the export check
POLICY_OUTPUTS = ("command", "action")  # the ONNX file's outputs, in order (the metadata's policy_outputs)


class PolicyCommand(nn.Module):
    """Deterministic actor, then the action term, then the ctrlrange clip, as one module."""

    def __init__(self, actor: nn.Module, action: nn.Module, ctrl_low: torch.Tensor, ctrl_high: torch.Tensor):
        super().__init__()
        self.actor = actor
        self.action = action
        self.register_buffer("ctrl_low", ctrl_low)
        self.register_buffer("ctrl_high", ctrl_high)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.command_and_action(obs)[0]

    @torch.jit.export
    def command_and_action(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The command [B, J] and the actor's raw action [B, A] it came from."""
        action = self.actor(obs)
        command = self.action(action)
        return torch.maximum(torch.minimum(command, self.ctrl_high), self.ctrl_low), action


class _BothOutputs(nn.Module):
    """What goes into ONNX: the command and the raw action, as two outputs."""

    def __init__(self, module: PolicyCommand):
        super().__init__()
        self.module = module

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.module.command_and_action(obs)


def build_policy_command(policy, task) -> PolicyCommand:
    """The exported module (CPU, float32, eval) from rsl-rl's actor and a copy of
    the task's action term (every term is a module: its forward is its exported form).

    ``policy.as_jit()`` is rsl-rl's own export view of the actor: the
    observation normaliser, the MLP and the distribution's deterministic output."""
    actor = policy.as_jit().cpu().eval()
    if not isinstance(task.action_term, nn.Module):
        raise LapWarpError(f"cannot export the action term {type(task.action_term).__name__}: it is not a module")
    problem = task.action_term.export_problem() if hasattr(task.action_term, "export_problem") else None
    if problem:
        raise LapWarpError(f"cannot export the policy: {problem}")
    action = copy.deepcopy(task.action_term).cpu().float().eval()
    low, high = ctrl_limits(task)
    module = PolicyCommand(actor, action, low, high)
    module.requires_grad_(False)
    return module.eval()


def pipeline_command(policy, task, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The reference: runner's inference policy, the task's action term, MuJoCo's ctrl clip;
    returns the command and the raw action."""
    low, high = (t.to(obs.device) for t in ctrl_limits(task))
    with torch.inference_mode():
        raw = policy(TensorDict({OBS_GROUP: obs}, batch_size=[obs.shape[0]]))
        command = task.action_term(raw)
    return torch.maximum(torch.minimum(command, high), low), raw


def check_observations(policy, task, count: int = CHECK_SAMPLES) -> torch.Tensor:
    """Observations [B, obs_dim] on the task's device for the export check:
    the task's current ones plus random draws around the normaliser's
    statistics (where the trained network is meant to work)."""
    now = task.get_observations()[OBS_GROUP]
    gen = torch.Generator(device=task.device).manual_seed(0)
    noise = torch.randn((count, now.shape[1]), generator=gen, device=task.device)
    norm = policy.obs_normalizer
    if hasattr(norm, "_mean") and hasattr(norm, "_std"):
        noise = norm._mean.to(task.device) + noise * (norm._std.to(task.device) + norm.eps)
    return torch.cat((now, noise), dim=0).float()


def _max_error(a: torch.Tensor, b: torch.Tensor) -> float:
    return float((a.detach().cpu().double() - b.detach().cpu().double()).abs().max())


def _onnx_session(path: Path):
    try:
        import onnxruntime
    except ImportError:
        raise LapWarpError("checking policy.onnx needs onnxruntime: pip install -e '.[export]'") from None
    return onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])


def export_policy(policy, task, out_dir: Path, metadata: dict[str, str] | None = None) -> dict:
    """Write ``policy.pt`` (TorchScript) and ``policy.onnx`` into ``out_dir``,
    each checked against the torch pipeline first; returns the check's errors.
    ``metadata`` (key -> JSON text, ``lap_warp.output.metadata``) goes into both:
    the ONNX file's ``metadata_props``, the TorchScript file's extra files.

    Raises ``LapWarpError`` (and leaves no file) if either export differs from
    the pipeline by more than ``CHECK_TOL``."""
    module = build_policy_command(policy, task)
    obs = check_observations(policy, task)
    want, want_action = pipeline_command(policy, task, obs)
    obs_cpu = obs.cpu()
    report = {"check_samples": int(obs.shape[0]), "tolerance": CHECK_TOL}

    scripted = torch.jit.script(module)
    with atomic_path(out_dir / "policy.pt") as tmp:
        scripted.save(str(tmp), _extra_files=dict(metadata or {}))
        loaded = torch.jit.load(str(tmp))
        got, got_action = loaded.command_and_action(obs_cpu)
        report["torchscript_max_abs_error"] = max(_check("policy.pt", loaded(obs_cpu), want),
                                                  _check("policy.pt", got, want),
                                                  _check("policy.pt's action", got_action, want_action))

    with atomic_path(out_dir / "policy.onnx") as tmp:
        _onnx_export(_BothOutputs(module), obs_cpu[:1], tmp, metadata or {})
        session = _onnx_session(tmp)
        got, got_action = (torch.from_numpy(a) for a in session.run(list(POLICY_OUTPUTS), {"obs": obs_cpu.numpy()}))
        report["onnx_max_abs_error"] = max(_check("policy.onnx", got, want),
                                           _check("policy.onnx's action", got_action, want_action))
    report |= {"obs_dim": int(obs.shape[1]), "command_dim": int(want.shape[1]), "action_dim": int(want_action.shape[1]),
               "inputs": ["obs"], "outputs": list(POLICY_OUTPUTS)}
    return report


def _check(name: str, got: torch.Tensor, want: torch.Tensor) -> float:
    if got.shape != want.shape:
        raise LapWarpError(f"exported {name} gives shape {list(got.shape)}, the pipeline {list(want.shape)}")
    error = _max_error(got, want)
    if not error <= CHECK_TOL:
        raise LapWarpError(f"exported {name} differs from the torch pipeline by {error:.3g} (> {CHECK_TOL:g})")
    return error


def _onnx_export(module: nn.Module, example: torch.Tensor, path: Path, metadata: dict[str, str]) -> None:
    """ONNX with a dynamic batch axis, weights inside the one file, ``metadata`` in its metadata_props."""
    try:
        import onnx
    except ImportError:
        raise LapWarpError("writing policy.onnx needs onnx: pip install -e '.[export]'") from None
    torch.onnx.export(
        module,
        (example,),
        str(path),
        input_names=["obs"],
        output_names=list(POLICY_OUTPUTS),
        dynamic_axes={"obs": {0: "batch"}} | {name: {0: "batch"} for name in POLICY_OUTPUTS},
        opset_version=18,
        dynamo=False,
    )
    if metadata:
        model = onnx.load(str(path))
        onnx.helper.set_model_props(model, metadata)
        onnx.save(model, str(path))


def read_metadata(path) -> dict:
    """The metadata of an exported ``policy.onnx`` or ``policy.pt``, key -> value (decoded JSON)."""
    import json

    path = Path(path)
    if not path.is_file():
        raise LapWarpError(f"exported policy not found: {path}")
    if path.suffix == ".onnx":
        import onnx

        return {p.key: json.loads(p.value) for p in onnx.load(str(path), load_external_data=False).metadata_props}
    import zipfile

    with zipfile.ZipFile(path) as archive:  # TorchScript's extra files lie in the archive's extra/ folder
        names = [n for n in archive.namelist() if "/extra/" in n]
        return {n.rsplit("/", 1)[1]: json.loads(archive.read(n)) for n in names}


def load_torchscript(path) -> torch.jit.ScriptModule:
    """The exported command network (CPU, eval): ``net(obs)`` is the command; an export
    with the raw action has ``net.command_and_action(obs)`` besides."""
    path = Path(path)
    if not path.is_file():
        raise LapWarpError(f"exported policy not found: {path}")
    return torch.jit.load(str(path), map_location="cpu").eval()


def load_onnx(path, with_action: bool = False):
    """The exported command network in onnxruntime, as a function of a torch
    observation batch [B, obs_dim] that returns the command (a CPU tensor), or with
    ``with_action`` (command, raw action), the action None in an export without one."""
    path = Path(path)
    if not path.is_file():
        raise LapWarpError(f"exported policy not found: {path}")
    session = _onnx_session(path)
    names = [o.name for o in session.get_outputs()]
    wanted = list(POLICY_OUTPUTS) if "action" in names else ["command"]

    def run(obs: torch.Tensor):
        batch = obs.detach().cpu().float().numpy()
        outputs = [torch.from_numpy(a) for a in session.run(wanted, {"obs": batch})]
        if not with_action:
            return outputs[0]
        return outputs[0], (outputs[1] if len(outputs) > 1 else None)

    return run


def torchscript_policy(net: torch.jit.ScriptModule):
    """``load_onnx(..., with_action=True)``'s function for a TorchScript export."""
    if hasattr(net, "command_and_action"):
        return lambda obs: net.command_and_action(obs.cpu())
    return lambda obs: (net(obs.cpu()), None)
