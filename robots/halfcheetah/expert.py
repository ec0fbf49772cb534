"""The half-cheetah's expert, as the paper made it: an open-loop feedforward controller.

Each joint follows ``amplitude * sin(2 pi f t + phase)`` (rad, about the
model's pose) through a PD law at 100 Hz (``robots.open_loop``). A fixed
grid over the amplitudes, the phases of the shins and feet and the back /
front offset keeps the gait with the highest benchmark return over a
1000-step episode from the model's pose (no start noise). One cycle of
f = 4 Hz is 5 control steps at 20 Hz, the paper's 5 transitions. The
expert's own return is stored with the demo: C7 is measured against it.

    python -m robots.halfcheetah.expert --out robots/halfcheetah/run_demo.npz --overwrite
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from lap_warp.cli_args import run_main
from robots import halfcheetah as hc
from robots import open_loop

FREQ_HZ = 4.0  # one cycle: 5 control steps of 0.05 s
SETTLE_CYCLES = 8  # cycles run before the recorded one


@dataclass(frozen=True)
class GaitParams:
    thigh_amp: float = 0.5  # rad
    shin_amp: float = 0.5
    foot_amp: float = 0.3
    shin_phase: float = math.pi / 2  # ahead of the thigh (rad)
    foot_phase: float = math.pi
    front_offset: float = math.pi  # the front leg's phase behind the back leg's
    kp_per_gear: float = 1.0  # kp = this x gear (N m / rad): a 1 rad error saturates the motor
    kd_per_kp: float = 0.05  # s


def targets(p: GaitParams):
    """Joint targets (bthigh, bshin, bfoot, fthigh, fshin, ffoot) as a function of time (s)."""
    def at(t: float) -> np.ndarray:
        w = 2 * math.pi * FREQ_HZ * t
        leg = lambda offset: [p.thigh_amp * math.sin(w + offset), p.shin_amp * math.sin(w + offset + p.shin_phase),  # noqa: E731
                              p.foot_amp * math.sin(w + offset + p.foot_phase)]
        return np.array(leg(0.0) + leg(p.front_offset))
    return at


def episode_return(mjm, p: GaitParams) -> float:
    return open_loop.episode_return(mjm, hc, targets(p), p)


def search(mjm, base: GaitParams) -> tuple[GaitParams, float]:
    """The best gait of a fixed grid around ``base`` by its benchmark return over an episode."""
    best, best_return = base, episode_return(mjm, base)
    for amp in (0.3, 0.5, 0.7):
        for shin_phase in (0.0, math.pi / 2, math.pi, 3 * math.pi / 2):
            for front_offset in (math.pi / 2, math.pi, 3 * math.pi / 2):
                for foot_phase in (0.0, math.pi):
                    p = replace(base, thigh_amp=amp, shin_amp=amp, shin_phase=shin_phase,
                                front_offset=front_offset, foot_phase=foot_phase)
                    r = episode_return(mjm, p)
                    if r > best_return:
                        best, best_return = p, r
    return best, best_return


def make_demo(mjm, p: GaitParams, command: str, expert_return: float):
    cycle = round(1.0 / (FREQ_HZ * hc.TIMESTEP * hc.FRAME_SKIP))
    return open_loop.make_demo(mjm, hc, targets(p), p, cycle, SETTLE_CYCLES, expert_return,
                               {"command": command, "freq_hz": FREQ_HZ})


def main(argv=None) -> None:
    open_loop.expert_main(argv, "robots.halfcheetah.expert", __doc__, hc, GaitParams(), episode_return, search, make_demo)


if __name__ == "__main__":
    run_main(main)
