"""Foot-contact diagrams of recorded rollouts: stance or swing of each foot over time.

    python -m lap_warp.tools.gait_diagram out_x1/rollout.npz out_x3/rollout.npz --labels x1 x3 --out gait.png

Reads ``play.py``'s ``rollout.npz`` (``foot_force``, ``foot_names``,
``control_dt``); a foot is in stance while its normal contact force exceeds
``--threshold`` N. One panel per rollout (world ``--world``, ``--seconds``
from ``--start``), and for a quadruped the share of steps at which each pair
of feet agrees (both in stance or both in swing): diagonal pairs in step is
a trot, same-side pairs a pace, front and rear pairs a bound; no pair in
step, a gallop or a walk.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from lap_warp.errors import LapWarpError
from lap_warp.files import check_output_file

# The A1's feet by leg (foot geom names end with the leg's code).
PAIRS = {"diagonal": (("FR", "RL"), ("FL", "RR")), "lateral": (("FR", "RR"), ("FL", "RL")),
         "front/rear": (("FR", "FL"), ("RR", "RL"))}


def load_contacts(path: Path, world: int, start_s: float, seconds: float, threshold: float):
    """(stance [T, F] bool, foot names, control dt) of one world's window of a rollout."""
    try:
        record = np.load(path)
    except (OSError, ValueError) as e:
        raise LapWarpError(f"cannot read rollout {path}: {e}") from None
    missing = [k for k in ("foot_force", "foot_names", "control_dt") if k not in record]
    if missing:
        raise LapWarpError(f"{path} has no {', '.join(missing)} (recorded by an older play.py: play the policy again)")
    force, dt = record["foot_force"], float(record["control_dt"])
    if not 0 <= world < force.shape[1]:
        raise LapWarpError(f"--world {world}: {path} has worlds 0 to {force.shape[1] - 1}")
    first, count = int(round(start_s / dt)), int(round(seconds / dt))
    if first + count > force.shape[0]:
        raise LapWarpError(f"{path} has {force.shape[0] * dt:.2f} s; the window ends at {start_s + seconds:.2f} s")
    return force[first:first + count, world] > threshold, [str(n) for n in record["foot_names"]], dt


def pair_agreement(stance: np.ndarray, names: list[str]) -> dict[str, float]:
    """For a quadruped's feet (names starting with FR, FL, RR, RL): per kind of pair, the share
    of steps at which both pairs' feet agree; empty for other robots."""
    legs = {name.split("/")[-1][:2].upper(): i for i, name in enumerate(names)}  # "a/FR_foot" -> "FR"
    if len(names) != 4 or set(legs) != {"FR", "FL", "RR", "RL"}:
        return {}
    return {kind: float(np.mean([(stance[:, legs[a]] == stance[:, legs[b]]).mean() for a, b in pairs]))
            for kind, pairs in PAIRS.items()}


def describe(agree: dict[str, float]) -> str:
    return "pairs in step: " + ", ".join(f"{k} {v:.0%}" for k, v in agree.items()) if agree else ""


def plot(panels: list[tuple[str, np.ndarray, list[str], float]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 0.5 + 0.45 * sum(len(p[2]) for p in panels) + 0.6 * len(panels)),
                             squeeze=False)
    for ax, (label, stance, names, dt) in zip(axes[:, 0], panels):
        for row, foot in enumerate(stance.T):
            edges = np.flatnonzero(np.diff(np.concatenate(([0], foot.astype(int), [0]))))
            spans = [(s * dt, (e - s) * dt) for s, e in zip(edges[::2], edges[1::2])]
            ax.broken_barh(spans, (row - 0.4, 0.8), color="tab:blue")
        agree = pair_agreement(stance, names)
        title = label + (f"  |  {describe(agree)}" if agree else "")
        ax.set(yticks=range(len(names)), yticklabels=names, xlim=(0, len(stance) * dt), title=title)
        ax.set_xlabel("time (s); bars: stance")
        ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("rollouts", nargs="+", type=Path, help="rollout.npz files written by play.py")
    parser.add_argument("--labels", nargs="+", help="one title per rollout (default: its folder's name)")
    parser.add_argument("--out", type=Path, required=True, help="PNG of the diagram")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    parser.add_argument("--world", type=int, default=0)
    parser.add_argument("--start", type=float, default=1.0, help="s into the rollout (past the start-up)")
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--threshold", type=float, default=1.0, help="contact force (N) above which a foot stands")
    args = parser.parse_args(argv)
    labels = args.labels or [p.parent.name for p in args.rollouts]
    if len(labels) != len(args.rollouts):
        raise LapWarpError(f"--labels: {len(labels)} labels for {len(args.rollouts)} rollouts")
    if args.seconds <= 0 or args.start < 0:
        raise LapWarpError("--seconds must be > 0 and --start >= 0")
    if args.out.suffix.lower() != ".png":
        raise LapWarpError(f"--out {args.out}: a .png file")
    check_output_file(args.out, "--out", args.overwrite)
    panels = [(label, *load_contacts(p, args.world, args.start, args.seconds, args.threshold))
              for label, p in zip(labels, args.rollouts)]
    plot(panels, args.out)
    for label, stance, names, _ in panels:
        agree = pair_agreement(stance, names)
        shares = ", ".join(f"{n} {s:.0%}" for n, s in zip(names, stance.mean(0)))
        print(f"{label}: stance share {shares}" + (f"; {describe(agree)}" if agree else ""))
    print(f"diagram: {args.out}")
    return args.out


if __name__ == "__main__":
    from lap_warp.cli_args import run_main

    run_main(main)
