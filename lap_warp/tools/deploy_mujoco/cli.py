"""The command line: ``python -m lap_warp.tools.deploy_mujoco`` or, copied beside an export,
``python deploy_mujoco EXPORT_DIR`` (the folder)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import __doc__ as DOC
from .report import write_outputs
from .runner import Deployment
from .state import DeployError


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="deploy_mujoco", description=DOC, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("export", nargs="?", default=".", help="folder holding policy.onnx and scene.xml (default: .)")
    p.add_argument("--policy", help="the ONNX file (default: EXPORT/policy.onnx)")
    p.add_argument("--scene", help="the model (default: EXPORT/scene.xml)")
    p.add_argument("--steps", type=int, default=1000, help="control steps")
    p.add_argument("--command", type=float, nargs="+", metavar="V", help="velocity command VX VY [YAW]")
    p.add_argument("--command_schedule", metavar="FILE", help="lines 'time_s vx vy [yaw]', times from 0")
    p.add_argument("--start", metavar="ROLLOUT", help="start every world at step 0 of this rollout.npz")
    p.add_argument("--target", type=float, nargs=2, metavar=("X", "Y"), help="a target on the floor (m, world)")
    p.add_argument("--latency", type=int, help="control steps between a command and the motors "
                                               "(default: the low end of the trained range)")
    p.add_argument("--iterations", type=int, help="solver iterations (default: MuJoCo's, 100)")
    p.add_argument("--ls_iterations", type=int, help="line-search iterations (default: MuJoCo's, 50)")
    p.add_argument("--skip_s", type=float, default=1.0, help="s of the start left out of the velocity figures")
    p.add_argument("--out", help="output folder (default: EXPORT/deploy)")
    p.add_argument("--overwrite", action="store_true", help="replace the files of an earlier run in --out")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        if args.steps < 1:
            raise DeployError(f"--steps must be >= 1, got {args.steps}")
        if not args.skip_s >= 0:
            raise DeployError(f"--skip_s must be >= 0, got {args.skip_s}")
        out = Path(args.out or Path(args.export) / "deploy")
        if out.exists() and (not out.is_dir() or (any(out.iterdir()) and not args.overwrite)):
            raise DeployError(f"--out {out} exists and is not an empty folder; pass --overwrite or choose another")
        dep = Deployment(args)
        print(f"[deploy] {dep.meta.get('task')}: {len(dep.datas)} world(s), {args.steps} steps, latency "
              f"{dep.latency}, solver {dep.model.opt.iterations} / {dep.model.opt.ls_iterations}")
        summary = write_outputs(dep, dep.run(args.steps), args, out)
    except DeployError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: nothing written", file=sys.stderr)
        return 130
    v = summary["velocity"]
    figures = ""
    if v and v["power_w"] is not None:
        rms = " ".join(f"{k} {x:.3f}" for k, x in v["track_rms"].items())
        cot = "" if v["cost_of_transport"] is None else f", CoT {v['cost_of_transport']:.2f}"
        figures = f"; tracking rms {rms}; {v['power_w']:.1f} W{cot}"
    print(f"[deploy] forward speed {summary['mujoco']['forward_speed_mean']:.3f} m/s{figures}; wrote {out}")
    return 0
