"""Latent action prior: an autoencoder on the expert's actions of one gait cycle.

The paper's observation is that a trot's joint torques live near a
low-dimensional manifold (half the action dimensions explain > 97 % of the
variance). A small non-linear autoencoder learns that manifold; its decoder,
frozen, then maps a policy's latent action z in [-1, 1]^L to full torques.
The extra loss term keeps the latents inside [-1, 1] so a policy whose
outputs are clipped to [-1, 1] can reach the whole manifold.

The model, its loss and fit, and the decoder's file (``save_prior``,
``load_decoder``); ``python -m lap_warp.prior`` fits one (``lap_warp.prior.fit``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn

from lap_warp.errors import LapWarpError
from lap_warp.files import atomic_path

# Latent norm term: zero inside [-LATENT_FREE, LATENT_FREE], then a steep wall
# exp((z / LATENT_SCALE) ** 10) - 1 that is ~1.7 at |z| = 1.2 and explodes beyond.
LATENT_FREE = 0.8
LATENT_SCALE = 1.2
PCA_TARGET = 0.97
FORMAT_VERSION = 1
_META_KEYS = ("format_version", "action_dim", "latent_dim", "joint_names", "decoder_state_dict")


def pca_report(actions) -> dict:
    """Principal components of the actions [T, dim]: explained variance ratio
    per component (sorted, sums to 1), its running sum, and how many
    components reach ``PCA_TARGET`` of the variance."""
    a = np.asarray(actions, dtype=np.float64)
    if a.ndim != 2 or a.shape[0] < 2:
        raise LapWarpError(f"PCA needs actions of shape [T >= 2, dim], got {list(a.shape)}")
    centred = a - a.mean(axis=0)
    singular = np.linalg.svd(centred, compute_uv=False)
    var = singular**2
    if var.sum() <= 0:
        raise LapWarpError("PCA: the actions do not vary (all samples equal)")
    ratio = var / var.sum()
    # Pad to dim when T < dim so every action dimension has an entry.
    ratio = np.concatenate([ratio, np.zeros(max(0, a.shape[1] - ratio.size))])[: a.shape[1]]
    cumulative = np.cumsum(ratio)
    reach = int(np.searchsorted(cumulative, PCA_TARGET - 1e-12) + 1)
    return {
        "explained_variance_ratio": ratio.tolist(),
        "cumulative": cumulative.tolist(),
        "target": PCA_TARGET,
        "components_for_target": min(reach, a.shape[1]),
    }


class ActionAutoencoder(nn.Module):
    """Encoder dim -> 2L -> 2L -> L and decoder L -> 2L -> 2L -> dim, tanh
    between layers (the authors' code has two hidden layers).

    The final layers are linear: the latent range is shaped by the loss's
    norm term, not squashed (a tanh would hide latents outside [-1, 1] from
    that term), and the expert's torques never reach +-1, so no output
    squashing is needed either; the policy side clips applied actions.
    """

    def __init__(self, action_dim: int, latent_dim: int):
        super().__init__()
        if action_dim < 1 or latent_dim < 1:
            raise LapWarpError(f"action_dim and latent_dim must be >= 1, got {action_dim} and {latent_dim}")
        self.action_dim, self.latent_dim = action_dim, latent_dim
        self.encoder = _mlp(action_dim, 2 * latent_dim, latent_dim)
        self.decoder = _mlp(latent_dim, 2 * latent_dim, action_dim)

    def forward(self, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(reconstruction, latent) of actions [B, dim]."""
        z = self.encoder(actions)
        return self.decoder(z), z


def _mlp(inp: int, hidden: int, out: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Linear(inp, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh(), nn.Linear(hidden, out)
    )


def latent_norm_penalty(z: torch.Tensor) -> torch.Tensor:
    """mean(exp((z_masked / 1.2) ** 10) - 1), z_masked = z where |z| > 0.8 else 0:
    exactly 0 for latents inside [-0.8, 0.8], growing steeply outside."""
    z_masked = torch.where(z.abs() > LATENT_FREE, z, torch.zeros_like(z))
    return torch.mean(torch.exp((z_masked / LATENT_SCALE) ** 10) - 1.0)


def prior_loss(a: torch.Tensor, a_hat: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """Reconstruction MSE plus the latent norm term (the paper's loss)."""
    return torch.mean((a - a_hat) ** 2) + latent_norm_penalty(z)


def fit_prior(
    actions,
    latent_dim: int,
    epochs: int,
    batch_size: int = 32,
    lr: float = 3e-4,
    weight_decay: float = 1e-8,
    seed: int = 0,
    dtype: torch.dtype = torch.float64,
    log_every: int = 0,
    log=print,
) -> tuple[ActionAutoencoder, dict]:
    """Train the autoencoder with Adam on minibatches of the actions [T, dim].

    Deterministic for a given seed: seeded initialisation and shuffling (own
    generator), deterministic torch ops, CPU. Returns the model (eval mode)
    and a history: loss per epoch (mean over its batches), final loss, MSE
    and largest |z| over the whole data set.
    """
    data = torch.as_tensor(np.asarray(actions), dtype=dtype)
    if data.ndim != 2 or data.shape[0] < 1:
        raise LapWarpError(f"fit_prior needs actions of shape [T, dim], got {list(data.shape)}")
    if epochs < 1 or batch_size < 1:
        raise LapWarpError(f"epochs and batch_size must be >= 1, got {epochs} and {batch_size}")
    was_deterministic = torch.are_deterministic_algorithms_enabled()
    torch.use_deterministic_algorithms(True)
    try:
        return _train(data, latent_dim, epochs, batch_size, lr, weight_decay, seed, log_every, log)
    finally:  # a global switch: leave it as the caller had it
        torch.use_deterministic_algorithms(was_deterministic)


def _train(data, latent_dim, epochs, batch_size, lr, weight_decay, seed, log_every, log):
    torch.manual_seed(seed)
    dtype = data.dtype
    model = ActionAutoencoder(data.shape[1], latent_dim).to(dtype)
    gen = torch.Generator().manual_seed(seed)
    opt = torch.optim.Adam(model.parameters(), lr=lr, weight_decay=weight_decay)
    losses = []
    n = data.shape[0]
    model.train()
    for epoch in range(epochs):
        order = torch.randperm(n, generator=gen)
        total = 0.0
        for start in range(0, n, batch_size):
            batch = data[order[start : start + batch_size]]
            a_hat, z = model(batch)
            loss = prior_loss(batch, a_hat, z)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += loss.item() * batch.shape[0]
        losses.append(total / n)
        if log_every and (epoch + 1) % log_every == 0:
            log(f"epoch {epoch + 1:6d}/{epochs}  loss {losses[-1]:.3e}")
    model.eval()
    with torch.no_grad():
        a_hat, z = model(data)
        final = {
            "loss": float(prior_loss(data, a_hat, z)),
            "mse": float(torch.mean((data - a_hat) ** 2)),
            "max_abs_latent": float(z.abs().max()),
        }
    return model, {"epoch_loss": losses, **final}


def save_prior(path, model: ActionAutoencoder, meta: dict) -> None:
    """Write the decoder and its description to ``path``, atomically (a temp
    file in the same folder replaced onto the target). ``meta`` should hold
    joint_names, demo_sha256, final loss / MSE and the PCA report."""
    if "joint_names" not in meta or len(meta["joint_names"]) != model.action_dim:
        raise LapWarpError(f"save_prior: meta needs 'joint_names' with {model.action_dim} names")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        **meta,
        "format_version": FORMAT_VERSION,
        "action_dim": model.action_dim,
        "latent_dim": model.latent_dim,
        "joint_names": list(meta["joint_names"]),
        "decoder_state_dict": {k: v.detach().cpu().clone() for k, v in model.decoder.state_dict().items()},
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def load_decoder(path, action_dim: int, joint_names=None, device="cpu") -> tuple[nn.Module, dict]:
    """The frozen decoder (float32, eval, no gradients) and its metadata.

    Raises ``LapWarpError`` if the file is missing or not a prior, or if its
    action size or joint names do not fit the robot (joints must be the same
    and in the same order: the decoder's outputs are per joint)."""
    path = Path(path)
    if not path.is_file():
        raise LapWarpError(
            f"prior decoder not found: {path} (make one with: python -m lap_warp.prior --demo <demo.npz> --out {path})"
        )
    try:
        meta = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        raise LapWarpError(
            f"could not read prior decoder {path}: not a torch file saved by lap_warp.prior ({e})"
        ) from None
    if not isinstance(meta, dict) or any(k not in meta for k in _META_KEYS):
        have = sorted(meta) if isinstance(meta, dict) else type(meta).__name__
        raise LapWarpError(f"prior decoder {path} is malformed: needs keys {list(_META_KEYS)}, has {have}")
    if meta["format_version"] != FORMAT_VERSION:
        raise LapWarpError(
            f"prior decoder {path} has format {meta['format_version']}, this code reads {FORMAT_VERSION}: refit it"
        )
    if int(meta["action_dim"]) != int(action_dim):
        raise LapWarpError(
            f"prior decoder {path} outputs {meta['action_dim']} actions but the robot has {action_dim}; "
            "fit a prior on a demo of this robot"
        )
    if joint_names is not None and list(meta["joint_names"]) != list(joint_names):
        diff = [f"{i}: {a} != {b}" for i, (a, b) in enumerate(zip(meta["joint_names"], joint_names)) if a != b]
        raise LapWarpError(
            f"prior decoder {path} was fitted for joints {list(meta['joint_names'])}, the robot's are "
            f"{list(joint_names)} (differ at {diff})"
        )
    decoder = ActionAutoencoder(int(meta["action_dim"]), int(meta["latent_dim"])).decoder
    try:
        decoder.load_state_dict(meta.pop("decoder_state_dict"))
    except RuntimeError as e:
        raise LapWarpError(
            f"prior decoder {path}: weights do not fit a decoder of latent size {meta['latent_dim']} ({e})"
        ) from None
    decoder = decoder.float().to(device).eval()
    decoder.requires_grad_(False)
    return decoder, meta
