"""Play a trained policy headless: export it, record a rollout, film it, summarise.

    python play.py --task a1_flat_latent --checkpoint latest --num_envs 16 --steps 1000 \\
        --out exports/a1_flat_latent
    python play.py --task a1_flat --checkpoint logs/a1_flat/<run> --engine mujoco

--checkpoint is a file, a run folder, or 'latest' (the newest checkpoint of the task's
newest run under --log_root that finished; it says which). Written into --out, each
file atomically (an export that fails half-way is removed):
  policy.pt, policy.onnx   "policy" observation -> normalised torque command (torque / gear),
                           with the normaliser, the actor's mean, the latent decoder and the clips;
                           their metadata (joint order, pose, gains, observation layout, ...)
  scene.xml                the model simulated (a composed scene too), MjSpec's XML at full precision
  rollout.npz              per step and world: states, actions, torques, reward terms, flags
  rollout.mp4              world 0 (or --video_worlds tiles) from the model's "track" camera
  summary.json             per engine: the first episode of each world in the paper's metric (task and
                           style returns, fall and time-out shares; --steps at least the episode
                           length scores every world), per-step rewards, forward speed, falls
--engine mujoco also runs the exported policy in classic MuJoCo (rollout_mujoco.npz),
with a converged solver (MuJoCo's defaults, 100 / 50 iterations, unless
--mujoco_iterations / --mujoco_ls_iterations say otherwise).
--command VX VY [YAW] or --command_schedule FILE sets the velocity command of a
task whose policy reads one (refused where it reads none): world frame for the paper's
tasks, body frame with a yaw rate for the velocity tasks.
lap_warp/tools/deploy_mujoco/ runs policy.onnx and scene.xml with nothing else.
--viewer native runs the policy live in MuJoCo's desktop viewer instead, steered
from the keyboard (docs/play-export.md); without a display it stops in one line.
Rendering uses MuJoCo's offscreen renderer: MUJOCO_GL as given, else EGL, else
OSMesa; where none loads, the video is skipped and the rest is still written.
Every argument, the output folder and the checkpoint are checked before
anything is written.

--viewer web writes nothing: it serves a page (viser, the 'viewer' extra) on --host
(127.0.0.1 unless widened) and --port that shows the policy acting live and steers it:
command sliders and keys, pause, step, reset, speed, world, plots of the rewards.
'latest' there is the newest run, finished or not; a run folder (or 'latest') is
followed, and each newer checkpoint training writes into it is loaded. --command VX VY
[WZ] (body frame) is the command it starts with.
"""

from __future__ import annotations

import argparse

from lap_warp.cli_args import add_task_args, run_main


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_task_args(parser)
    parser.add_argument("--checkpoint", default="latest", metavar="CKPT",
                        help="checkpoint file, run folder, or 'latest': the newest finished run of this task "
                             "(default: latest)")
    parser.add_argument("--log_root", default="logs", help="folder holding logs/<task>/<run>")
    parser.add_argument("--steps", type=int, default=1000, help="control steps to record")
    parser.add_argument("--out", help="output folder (default: exports/<task>)")
    parser.add_argument("--overwrite", action="store_true", help="write into a non-empty --out")
    parser.add_argument("--engine", choices=("warp", "mujoco"), default="warp",
                        help="mujoco: also drive classic MuJoCo with the exported policy")
    parser.add_argument("--mujoco_envs", type=int, default=2, help="worlds of the classic MuJoCo rollout")
    parser.add_argument("--mujoco_iterations", type=int,
                        help="solver iterations of classic MuJoCo (default: MuJoCo's own, 100)")
    parser.add_argument("--mujoco_ls_iterations", type=int,
                        help="line-search iterations of classic MuJoCo (default: MuJoCo's own, 50)")
    parser.add_argument("--mujoco_policy", choices=("torchscript", "onnx"), default="torchscript",
                        help="exported file that drives classic MuJoCo")
    parser.add_argument("--command", type=float, nargs="+", metavar="V",
                        help="velocity command VX VY [YAW] (m/s, rad/s; the frame the task's command has) held "
                             "for the whole rollout, for tasks whose policy reads one")
    parser.add_argument("--command_schedule", metavar="FILE",
                        help="commands over time: lines 'time_s vx vy [yaw]', times from 0 (# comments)")
    parser.add_argument("--no_video", action="store_true", help="skip rollout.mp4")
    parser.add_argument("--video_fps", type=float, default=50.0, help="frame rate; frames are every k-th control step")
    parser.add_argument("--video_worlds", type=int, default=1, help="worlds shown side by side")
    parser.add_argument("--video_size", type=int, nargs=2, default=(640, 480), metavar=("W", "H"), help="per world")
    parser.add_argument("--viewer", choices=("native", "web"),
                        help="watch and steer the policy live instead of exporting; native: MuJoCo's desktop viewer "
                             "(needs a display); web: a live page in the browser (docs/play-export.md)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address the web viewer binds (default 127.0.0.1; 0.0.0.0 opens it to the network)")
    parser.add_argument("--port", type=int, default=8080, help="web viewer's port (default 8080; taken: the next free)")
    return parser.parse_args(argv)


def main(argv=None) -> None:
    args = parse_args(argv)  # --help and a malformed argument answer before the slow imports
    if args.viewer == "native":
        from lap_warp.output.viewer import check_display

        check_display()  # no display: one line, before anything is imported or written
        return play_live(args)
    if args.viewer == "web":  # draws in the browser: no OpenGL here
        from lap_warp.output.web_viewer import check_viewer_args, serve

        check_viewer_args(args)  # a missing viser is one line, before the slow imports
        from lap_warp.cli import resolve_task_cfg, select_task

        select_task(args)
        notices = []
        serve(args, *resolve_task_cfg(args, notify=notices.append), notices)
        return
    from lap_warp.output.render import choose_gl_backend

    gl = choose_gl_backend()  # before anything imports mujoco (a module of --import may)
    from lap_warp.cli import resolve_task_cfg, select_task

    select_task(args)  # --list and a bad task name answer before the slow imports
    from lap_warp.output.playback import check_arguments, play

    solver = check_arguments(args)
    notices = []  # printed once the output folder and the checkpoint pass too
    play(args, gl, solver, *resolve_task_cfg(args, notify=notices.append), notices)


def play_live(args) -> None:
    from lap_warp.cli import resolve_task_cfg, select_task

    select_task(args)
    from lap_warp.output.viewer import play_native

    notices = []
    play_native(args, *resolve_task_cfg(args, notify=notices.append), notices)


if __name__ == "__main__":
    run_main(main)
