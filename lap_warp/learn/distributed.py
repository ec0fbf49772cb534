"""Several GPUs of one host: which rank this process is, and what it owns.

``torchrun --nproc_per_node=N train.py --task ... --distributed`` starts N
processes; torchrun sets RANK, LOCAL_RANK and WORLD_SIZE. Each rank
simulates its own ``env.num_envs`` worlds on GPU ``cuda:<LOCAL_RANK>`` with
its own seed (``env.seed + RANK``, so the ranks don't draw the same start
states), rsl-rl averages the gradients over the ranks (NCCL), and rank 0
alone writes the run folder, logs and checkpoints.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from lap_warp.errors import LapWarpError


@dataclass(frozen=True)
class RankSetup:
    rank: int
    local_rank: int
    world_size: int
    device: str

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    def seed(self, base: int) -> int:
        """This rank's seed: the ranks must not draw the same start states."""
        return base + self.rank


def single_process(device: str) -> RankSetup:
    return RankSetup(rank=0, local_rank=0, world_size=1, device=device)


def rank_setup(device: str | None = None, environ=None) -> RankSetup:
    """This process's rank, GPU and seed, from torchrun's environment."""
    env = os.environ if environ is None else environ
    missing = [k for k in ("RANK", "LOCAL_RANK", "WORLD_SIZE") if k not in env]
    if missing:
        raise LapWarpError(
            f"--distributed needs torchrun's environment ({', '.join(missing)} not set): "
            "run `torchrun --nproc_per_node=<GPUs> train.py --task <task> --distributed`"
        )
    try:
        rank, local_rank, world_size = (int(env[k]) for k in ("RANK", "LOCAL_RANK", "WORLD_SIZE"))
    except ValueError:
        raise LapWarpError("RANK, LOCAL_RANK and WORLD_SIZE must be integers") from None
    if not 0 <= rank < world_size or not 0 <= local_rank < world_size:
        raise LapWarpError(f"rank {rank} / local rank {local_rank} outside a world of {world_size} processes")
    own = f"cuda:{local_rank}"
    if device is not None and device != own:
        raise LapWarpError(f"--distributed: rank {rank} runs on {own} (its LOCAL_RANK); drop --device or pass {own}")
    return RankSetup(rank=rank, local_rank=local_rank, world_size=world_size, device=own)
