"""The golden steps: what the tasks do, recorded before a refactor and
reproduced after it bit for bit (tests/test_golden.py).

40 control steps of one task per task class, 8 worlds on the CPU, the task's seed, and
fixed random actions in [-1, 1] (strong enough that worlds fall and reset
inside the 40 steps, so the resets and their random draws are covered).
Recorded per step: the policy and critic observations, each reward term, the
reward, the dones and time-outs, and the ctrl written to the simulation.

    python -m tests.golden_steps                 # rewrites tests/data/golden_steps.npz
    python -m tests.golden_steps --out NOW.npz   # what the code does now (the test compares the two)

It runs as a process of its own so that torch's CPU kernels are the same on
every x86 machine: its vectorised kernels (AVX2, AVX-512) and MKL's differ
in the last bit by processor, and the latent decoder's ctrl feeds such a bit
into the physics, where 40 steps grow it. The settings are read when torch
starts, hence the environment, set before torch is imported.
"""

from __future__ import annotations

import os

if __name__ == "__main__":
    os.environ.update(ATEN_CPU_CAPABILITY="default", MKL_CBWR="COMPATIBLE", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")

import argparse  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402

# One task per task class (and per action type of the A1's): every class's step is covered.
TASKS = (
    "a1_flat", "a1_flat_latent_style", "a1_flat_position_latent", "a1_flat_resrl_style", "a1_anydir",
    "h1_walk_latent_style", "h1_expert", "a1x2_rod_latent_style", "humanoid_latent_style", "halfcheetah_latent",
)
# Tasks whose worlds neither fall nor time out in 40 steps end their episodes sooner, so their resets are covered.
SHORT_EPISODES = {"a1_flat_position_latent": 25, "halfcheetah_latent": 25}
NUM_ENVS, STEPS, ACTION_SEED = 8, 40, 1234
GOLDEN = Path(__file__).resolve().parent / "data" / "golden_steps.npz"


def record(name: str) -> dict[str, np.ndarray]:
    from tests.conftest import make_task

    overrides = {"env": {"episode_length": SHORT_EPISODES[name]}} if name in SHORT_EPISODES else {}
    task = make_task(name, num_envs=NUM_ENVS, **overrides)
    actions = torch.rand((STEPS, NUM_ENVS, task.num_actions), generator=torch.Generator().manual_seed(ACTION_SEED))
    actions = actions * 2.0 - 1.0
    obs = task.get_observations()
    steps: dict[str, list] = {"policy": [obs["policy"]], "critic": [obs["critic"]]}
    with torch.no_grad():
        for t in range(STEPS):
            obs, reward, done, extras = task.step(actions[t])
            values = {"policy": obs["policy"], "critic": obs["critic"], "reward": reward, "done": done,
                      "time_out": extras["time_outs"], "ctrl": task.sim.ctrl}
            values |= {f"reward_{k}": v for k, v in task.rewards.last_values.items()}
            for key, value in values.items():
                steps.setdefault(key, []).append(value.detach().clone())
    return {f"{name}/{key}": torch.stack(v).cpu().numpy() for key, v in steps.items()}


def record_all() -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for name in TASKS:
        out |= record(name)
    return out


if __name__ == "__main__":
    from lap_warp.files import atomic_path

    parser = argparse.ArgumentParser()
    parser.add_argument("--out", type=Path, default=GOLDEN)
    out = parser.parse_args().out
    torch.backends.mkldnn.enabled = False  # one BLAS (MKL, in its processor-independent mode) for every matmul
    assert torch.backends.cpu.get_cpu_capability() == "DEFAULT", torch.backends.cpu.get_cpu_capability()
    with atomic_path(out) as tmp:
        np.savez_compressed(tmp, **record_all())
    print(f"wrote {out}")
