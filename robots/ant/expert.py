"""The ant's expert, as the paper made it: an open-loop feedforward controller.

Each hip follows ``sign * hip_amp * sin(2 pi f t + leg phase)`` and each
ankle ``centre + ankle_amp * sin(2 pi f t + leg phase + ankle phase)``, the
centre the middle of its range, through a PD law at 100 Hz
(``robots.open_loop``). A seeded random search over the amplitudes, gains
and every leg's hip sign and phases (in quarter turns) keeps the candidate
with the highest benchmark return over a 1000-step episode from the model's
pose (a fall ends it). Deterministic. One cycle of f = 20/11 Hz is 11 control steps at 20 Hz, the
paper's 11 transitions. The expert's own return is stored with the demo:
C7 is measured against it.

    python -m robots.ant.expert --out robots/ant/run_demo.npz --overwrite
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from lap_warp.cli_args import run_main
from robots import ant, open_loop

CYCLE_STEPS = 11
FREQ_HZ = 1.0 / (CYCLE_STEPS * ant.TIMESTEP * ant.FRAME_SKIP)
SETTLE_CYCLES = 6
# Per leg, in the joint order's pairs (hip_4/ankle_4, hip_1/ankle_1, hip_2/ankle_2, hip_3/ankle_3):
ANKLE_CENTRE = (math.radians(50), math.radians(50), -math.radians(50), -math.radians(50))  # mid-range, per leg
QUARTER = math.pi / 2
CANDIDATES, SHORTLIST, SCREEN_STEPS, SEED = 400, 10, 1000, 0


@dataclass(frozen=True)
class GaitParams:
    """Per leg, in the joint order's legs (hip_4/ankle_4, hip_1/ankle_1, hip_2/ankle_2, hip_3/ankle_3)."""

    hip_amp: float = 0.4  # rad
    ankle_amp: float = 0.3
    hip_signs: tuple[float, ...] = (1.0, 1.0, -1.0, 1.0)
    leg_phases: tuple[float, ...] = (math.pi, 0.0, math.pi, 0.0)  # diagonal pairs in anti-phase
    ankle_phases: tuple[float, ...] = (QUARTER,) * 4  # each ankle's lead on its hip (rad)
    kp_per_gear: float = 0.5  # kp = this x gear (N m / rad)
    kd_per_kp: float = 0.05  # s


def targets(p: GaitParams):
    """Joint targets in ``ant.JOINT_NAMES`` order as a function of time (s)."""
    def at(t: float) -> np.ndarray:
        w = 2 * math.pi * FREQ_HZ * t
        out = []
        for centre, sign, leg, ankle in zip(ANKLE_CENTRE, p.hip_signs, p.leg_phases, p.ankle_phases):
            out += [sign * p.hip_amp * math.sin(w + leg), centre + p.ankle_amp * math.sin(w + leg + ankle)]
        return np.array(out)
    return at


def episode_return(mjm, p: GaitParams) -> float:
    return open_loop.episode_return(mjm, ant, targets(p), p)


def search(mjm, base: GaitParams) -> tuple[GaitParams, float]:
    """Seeded random candidates scored over ``SCREEN_STEPS`` (their return less the healthy
    reward: progress, not survival), then the best few by the whole episode's return
    (with ``SCREEN_STEPS`` an episode, the second look only re-ranks the survivors)."""
    rng = np.random.default_rng(SEED)
    quarters = lambda: tuple(float(q) * QUARTER for q in rng.integers(0, 4, 4))  # noqa: E731
    scored = []
    for _ in range(CANDIDATES):
        p = replace(base, hip_amp=float(rng.uniform(0.2, 0.52)), ankle_amp=float(rng.uniform(0.1, 0.45)),
                    hip_signs=tuple(float(x) for x in rng.choice([-1.0, 1.0], 4)), ankle_phases=quarters(),
                    leg_phases=quarters(), kp_per_gear=float(rng.choice([0.5, 1.0, 2.0])))
        r = open_loop.rollout(mjm, ant, targets(p), *open_loop.pd_gains(mjm, p), SCREEN_STEPS)
        scored.append((r["return"] - ant.HEALTHY_REWARD * r["steps"], p))
    scored.sort(key=lambda item: -item[0])
    finalists = [base] + [p for _, p in scored[:SHORTLIST]]
    returns = [episode_return(mjm, p) for p in finalists]
    best = int(np.argmax(returns))
    return finalists[best], returns[best]


def make_demo(mjm, p: GaitParams, command: str, expert_return: float):
    return open_loop.make_demo(mjm, ant, targets(p), p, CYCLE_STEPS, SETTLE_CYCLES, expert_return,
                               {"command": command, "freq_hz": FREQ_HZ})


def main(argv=None) -> None:
    open_loop.expert_main(argv, "robots.ant.expert", __doc__, ant, GaitParams(), episode_return, search, make_demo)


if __name__ == "__main__":
    run_main(main)
