"""Action terms: from the policy's raw output to the motor command.

PPO samples and scores the raw output; an action term turns it into the
normalised torque command written to ``ctrl`` (torque / gear, in [-1, 1]).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import torch

from lap_warp.errors import LapWarpError


@dataclass
class ActionsCfg:
    """How the policy's output becomes joint torques."""

    type: Literal["torque", "latent"] = "torque"
    prior: str | None = None  # latent: decoder file (relative paths from the project root)
    full_action_weight: float = 0.1  # latent: w in (1 - w) * decoder(z) + w * a_full


class TorqueAction:
    """Direct torque control: the raw output, clipped to [-1, 1], is the command."""

    def __init__(self, action_dim: int):
        self.action_dim = action_dim
        self.raw_dim = action_dim

    def __call__(self, raw: torch.Tensor) -> torch.Tensor:
        return raw.clamp(-1.0, 1.0)


class LatentPriorAction:
    """Latent action prior plus a weighted residual in the full action space.

    The raw output is ``[z (latent_dim) | a_full (action_dim)]``; both parts are
    clipped to [-1, 1] and the command is ``(1 - w) * decoder(z) + w * a_full``
    with the decoder frozen.
    """

    def __init__(self, decoder: torch.nn.Module, latent_dim: int, action_dim: int, full_action_weight: float):
        if not 0.0 <= full_action_weight <= 1.0:
            raise LapWarpError(f"actions.full_action_weight must be in [0, 1], got {full_action_weight}")
        self.decoder = decoder.eval()
        for p in self.decoder.parameters():
            p.requires_grad_(False)
        self.latent_dim = latent_dim
        self.action_dim = action_dim
        self.raw_dim = latent_dim + action_dim
        self.w = full_action_weight

    def __call__(self, raw: torch.Tensor) -> torch.Tensor:
        raw = raw.clamp(-1.0, 1.0)
        z, a_full = raw[:, : self.latent_dim], raw[:, self.latent_dim :]
        with torch.no_grad():
            prior = self.decoder(z)
        return (1.0 - self.w) * prior + self.w * a_full


def make_action_term(cfg: ActionsCfg, action_dim: int, joint_names, device, resolve_path) -> TorqueAction | LatentPriorAction:
    """Build the configured action term; ``resolve_path`` turns config paths into files."""
    if cfg.type == "torque":
        return TorqueAction(action_dim)
    if not cfg.prior:
        raise LapWarpError("actions.type=latent needs actions.prior (a decoder file fitted with lap_warp.prior)")
    from lap_warp.prior import load_decoder

    decoder, meta = load_decoder(resolve_path(cfg.prior), action_dim=action_dim, joint_names=joint_names, device=device)
    return LatentPriorAction(decoder, int(meta["latent_dim"]), action_dim, cfg.full_action_weight)
