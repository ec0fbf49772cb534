"""The humanoid's demonstration: one gait cycle of the running expert trained here.

The paper trained its humanoid expert with a deep-RL method and cut a cycle
of 22 transitions from it. Here the expert is a policy of this project's own
trainer on the benchmark's reward plus a two-foot contact schedule on a
22-step clock (``humanoid_expert``), so that its gait has that period:

    python train.py --task humanoid_expert
    python -m robots.humanoid.expert --checkpoint logs/humanoid_expert/<run> --out robots/humanoid/run_demo.npz --overwrite

The expert must run 1000 steps in every world with no fall, at 1 m/s or more
over the second half; the demo is the fastest world's first whole gait cycle
(67 Hz) after ``--settle`` steps, with the expert's benchmark return, the
line claim C7 is measured against (``robots.policy_expert``).
"""

from __future__ import annotations

from lap_warp.cli_args import run_main
from robots import policy_expert

SPEC = policy_expert.ExpertSpec(
    task="humanoid_expert", robot="humanoid", module="robots.humanoid.expert", min_speed=1.0,
    kind="one gait cycle of the humanoid_expert policy (torque control), commands in [-1, 1]")


def main(argv=None) -> None:
    policy_expert.main(argv, __doc__, SPEC)


if __name__ == "__main__":
    run_main(main)
