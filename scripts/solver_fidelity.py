"""How much the solver settings change the physics: the expert's open-loop
trot (robots/a1/trot_demo.npz was made with the defaults) run under other
iteration limits and tolerances, and its gait measured. An open-loop gait
has no feedback to hide a change in the contact forces.

    python scripts/solver_fidelity.py      # a few minutes on the CPU
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import warp as wp  # noqa: E402

from robots.a1 import expert  # noqa: E402
from robots import a1  # noqa: E402
from lap_warp.sim import SimCfg  # noqa: E402

SETTINGS = {  # name -> SimCfg overrides
    "defaults (10 / 20, tol 1e-8)": {},
    "iterations 50 / ls 50": {"iterations": 50, "ls_iterations": 50},
    "iterations 5 / ls 10": {"iterations": 5, "ls_iterations": 10},
    "iterations 3 / ls 6": {"iterations": 3, "ls_iterations": 6},
    "tolerance 1e-6": {"tolerance": 1e-6},
}
SHOWN = ("forward_speed_mps", "lateral_speed_mps", "yaw_rate_rad_s", "mean_height_m", "max_abs_roll", "max_abs_pitch")


def main() -> None:
    robot, params = a1, expert.TrotParams()
    print("| settings | " + " | ".join(SHOWN) + " |")
    print("|---|" + "---:|" * len(SHOWN))
    with wp.ScopedDevice("cpu"):
        for name, overrides in SETTINGS.items():
            cfg = SimCfg(decimation=1, **overrides)
            res = expert.simulate(robot, [params], record_cycles=expert.MEASURE_CYCLES, cfg=cfg)
            stats = expert.gait_stats(res, 0, params.freq_hz)
            print(f"| {name} | " + " | ".join(f"{stats[k]:.4f}" for k in SHOWN) + " |", flush=True)


if __name__ == "__main__":
    main()
