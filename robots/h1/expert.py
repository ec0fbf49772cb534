"""The H1 demonstration: one gait cycle of the walking expert trained here.

No H1 expert can be downloaded, and an open-loop gait does not keep a
humanoid up, so the expert is a policy of this project's own trainer:

    python train.py --task h1_expert                      # joint targets through PD, gait rewards
    python -m robots.h1.expert --checkpoint logs/h1_expert/<run> --out robots/h1/walk_demo.npz --overwrite

The expert must walk 1000 steps in every world with no fall, at the target
speed +- ``--speed_tolerance`` over the second half; the demo is its first
whole gait cycle (100 Hz) after ``--settle`` steps, in the world closest to
the target (``robots.policy_expert``).
"""

from __future__ import annotations

from lap_warp.cli_args import run_main
from robots import policy_expert
from robots.policy_expert import cut_cycle, phase_index, walk_check  # noqa: F401  (the recorder's steps)

SPEC = policy_expert.ExpertSpec(
    task="h1_expert", robot="h1", module="robots.h1.expert",
    kind="one gait cycle of the h1_expert policy (joint targets through PD), torques normalised")


def main(argv=None) -> None:
    policy_expert.main(argv, __doc__, SPEC)


if __name__ == "__main__":
    run_main(main)
