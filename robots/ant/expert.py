"""The ant's expert, as the paper made it: an open-loop feedforward controller.

Diagonal leg pairs (front-left with back, front-right with right-back) move
in anti-phase: each hip follows ``sign * hip_amp * sin(2 pi f t + leg phase)``
and each ankle ``centre + ankle_amp * sin(... + ankle_phase)``, the centre
the middle of its range, through a PD law at 100 Hz (``robots.open_loop``).
A fixed grid over the amplitudes, the ankles' phase and each hip's sign keeps the gait with the highest benchmark return over a 1000-step
episode from the model's pose (a fall ends it). One cycle of f = 20/11 Hz is
11 control steps at 20 Hz, the paper's 11 transitions. The expert's own
return is stored with the demo: C7 is measured against it.

    python -m robots.ant.expert --out robots/ant/run_demo.npz
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from robots import ant
from robots import open_loop

CYCLE_STEPS = 11
FREQ_HZ = 1.0 / (CYCLE_STEPS * ant.TIMESTEP * ant.FRAME_SKIP)
SETTLE_CYCLES = 6
# Per leg, in the joint order's pairs (hip_4/ankle_4, hip_1/ankle_1, hip_2/ankle_2, hip_3/ankle_3):
ANKLE_CENTRE = (math.radians(50), math.radians(50), -math.radians(50), -math.radians(50))
LEG_PHASE = (math.pi, 0.0, math.pi, 0.0)  # legs 1 and 3 one diagonal pair, 2 and 4 the other


@dataclass(frozen=True)
class GaitParams:
    hip_amp: float = 0.4  # rad
    ankle_amp: float = 0.3
    ankle_phase: float = math.pi / 2  # ahead of the hip (rad)
    hip_signs: tuple[float, ...] = (1.0, 1.0, -1.0, 1.0)  # each leg's hip direction, in the joint order's legs
    kp_per_gear: float = 0.5  # kp = this x gear (N m / rad)
    kd_per_kp: float = 0.05  # s


def targets(p: GaitParams):
    """Joint targets in ``ant.JOINT_NAMES`` order as a function of time (s)."""
    def at(t: float) -> np.ndarray:
        w = 2 * math.pi * FREQ_HZ * t
        out = []
        for centre, phase, sign in zip(ANKLE_CENTRE, LEG_PHASE, p.hip_signs):
            out += [sign * p.hip_amp * math.sin(w + phase), centre + p.ankle_amp * math.sin(w + phase + p.ankle_phase)]
        return np.array(out)
    return at


def gains(mjm, p: GaitParams) -> tuple[np.ndarray, np.ndarray]:
    kp = p.kp_per_gear * mjm.actuator_gear[:, 0]
    return kp, p.kd_per_kp * kp


def episode_return(mjm, p: GaitParams) -> float:
    return open_loop.rollout(mjm, ant, targets(p), *gains(mjm, p), ant.EPISODE_LENGTH)["return"]


def search(mjm, base: GaitParams) -> tuple[GaitParams, float]:
    """The best gait of a fixed grid around ``base`` by its benchmark return over an episode."""
    best, best_return = base, episode_return(mjm, base)
    grid = itertools.product((0.4, 0.5), (0.2, 0.35), (math.pi / 2, 3 * math.pi / 2),
                             itertools.product((1.0, -1.0), repeat=4))
    for hip_amp, ankle_amp, ankle_phase, hip_signs in grid:
        p = replace(base, hip_amp=hip_amp, ankle_amp=ankle_amp, ankle_phase=ankle_phase, hip_signs=hip_signs)
        r = episode_return(mjm, p)
        if r > best_return:
            best, best_return = p, r
    return best, best_return


def make_demo(mjm, p: GaitParams, command: str, expert_return: float):
    return open_loop.make_demo(mjm, ant, targets(p), *gains(mjm, p), CYCLE_STEPS, SETTLE_CYCLES, {
        "robot": "ant", "command": command, "params": asdict(p), "freq_hz": FREQ_HZ,
        "expert_return": expert_return,
        "expert_return_episode": "benchmark reward summed over a 1000-step episode from the model's pose"})


def main(argv=None) -> int:
    return open_loop.expert_main(argv, __doc__, ant, "robots.ant.expert", GaitParams(), episode_return, search, make_demo)


if __name__ == "__main__":
    from lap_warp.cli import run_main

    run_main(main)
