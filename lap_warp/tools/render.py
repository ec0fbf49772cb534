"""Film the states a training run recorded (train.py --video_every K --video_later),
on a machine that renders:

    python -m lap_warp.tools.render logs/a1_velocity/<run>            # the films not made yet
    python -m lap_warp.tools.render logs/a1_velocity/<run> --overwrite # all of them again

Reads <run>/videos/scene.xml and each iter_<it>.npz, writes iter_<it>.mp4 and .gif
beside them (lap_warp.output.training_video). It needs no task, Warp or GPU:
classic MuJoCo's offscreen renderer (MUJOCO_GL as given, else EGL, else OSMesa).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lap_warp.cli_args import run_main
from lap_warp.errors import LapWarpError


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", help="a training run's folder (holding videos/)")
    parser.add_argument("--overwrite", action="store_true", help="film again the states that have a film")
    parser.add_argument("--size", type=int, nargs=2, default=None, metavar=("W", "H"),
                        help="per world (default 320 x 240)")
    return parser.parse_args(argv)


def main(argv=None) -> list[Path]:
    args = parse_args(argv)
    from lap_warp.output.render import GL_PACKAGES, choose_gl_backend

    folder = Path(args.run) / "videos"
    scene = folder / "scene.xml"
    if not scene.is_file():
        raise LapWarpError(f"{scene} not found: give a run folder of train.py --video_every")
    states = sorted(folder.glob("iter_*.npz"))
    todo = [s for s in states if args.overwrite or not s.with_suffix(".mp4").is_file()]
    if args.size is not None and min(args.size) < 16:
        raise LapWarpError(f"--size must be at least 16 x 16, got {args.size[0]} x {args.size[1]}")
    if not todo:
        print(f"[lap-warp] nothing to film in {folder}: {len(states)} state file(s), each filmed (--overwrite "
              "films them again)")
        return []
    gl = choose_gl_backend()  # before mujoco is imported
    if gl.backend is None:
        raise LapWarpError(f"no OpenGL provider renders here ({gl.reason}): {GL_PACKAGES}")
    import mujoco

    from lap_warp.output.training_video import SIZE, film_states

    mjm = mujoco.MjModel.from_xml_path(str(scene))
    made = []
    for path in todo:
        made.append(film_states(mjm, path, tuple(args.size) if args.size else SIZE))
        print(f"[lap-warp] wrote {made[-1]}", flush=True)
    return made


if __name__ == "__main__":
    run_main(main)
