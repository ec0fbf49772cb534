"""Play a trained policy headless: export it, record a rollout, film it, summarise.

    python play.py --task a1_flat_latent --checkpoint latest --num_envs 16 --steps 1000 \\
        --out exports/a1_flat_latent
    python play.py --task a1_flat --checkpoint logs/a1_flat/<run> --engine mujoco

--checkpoint is a file, a run folder, or 'latest' (newest run of the task under
--log_root). Written into --out, each file atomically:
  policy.pt, policy.onnx   "policy" observation -> normalised torque command (torque / gear),
                           with the normaliser, the actor's mean, the latent decoder and the clips
  rollout.npz              per step and world: states, actions, torques, reward terms, flags
  rollout.mp4              world 0 (or --video_worlds tiles) from the model's "track" camera
  summary.json             per engine: the first episode of each world in the paper's metric (task and
                           style returns, fall and time-out shares; --steps at least the episode
                           length scores every world), per-step rewards, forward speed, falls
--engine mujoco also runs the exported policy in classic MuJoCo (rollout_mujoco.npz),
with a converged solver (MuJoCo's defaults, 100 / 50 iterations, unless
--mujoco_iterations / --mujoco_ls_iterations say otherwise).
Rendering uses MuJoCo's offscreen renderer: MUJOCO_GL as given, else EGL, else
OSMesa; where none loads, the video is skipped and the rest is still written.
Every argument, the output folder and the checkpoint are checked before
anything is written.
"""

from __future__ import annotations

import argparse
import copy
from pathlib import Path

from lap_warp.output.render import GL_PACKAGES, choose_gl_backend

GL = choose_gl_backend()  # before anything imports mujoco


import tasks  # noqa: E402, F401  (registers the built-in tasks)
from lap_warp.output.classic import reference_solver, run_classic, solver_settings  # noqa: E402
from lap_warp.cli import add_task_args, resolve_task_cfg, run_main  # noqa: E402
from lap_warp.errors import LapWarpError  # noqa: E402
from lap_warp.output.export import export_policy, load_onnx, load_torchscript  # noqa: E402
from lap_warp.output.render import render_video  # noqa: E402
from lap_warp.files import atomic_path, write_json  # noqa: E402
from lap_warp.learn.rl import apply_run_networks, check_checkpoint_task, find_checkpoint, load_runner  # noqa: E402
from lap_warp.output.rollout import check_out_dir, prepare_out_dir, run_rollout, save_record, summarize  # noqa: E402

def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_task_args(parser)
    parser.add_argument("--checkpoint", default="latest", metavar="CKPT",
                        help="checkpoint file, run folder, or 'latest' of this task (default: latest)")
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
    parser.add_argument("--no_video", action="store_true", help="skip rollout.mp4")
    parser.add_argument("--video_fps", type=float, default=50.0, help="frame rate; frames are every k-th control step")
    parser.add_argument("--video_worlds", type=int, default=1, help="worlds shown side by side")
    parser.add_argument("--video_size", type=int, nargs=2, default=(640, 480), metavar=("W", "H"), help="per world")
    return parser.parse_args(argv)


def check_arguments(args) -> dict:
    """Checks what needs no task; returns the classic engine's solver."""
    for name in ("steps", "mujoco_envs", "video_worlds"):
        if getattr(args, name) < 1:
            raise LapWarpError(f"--{name} must be >= 1, got {getattr(args, name)}")
    if args.video_fps <= 0 or min(args.video_size) < 16:
        raise LapWarpError("--video_fps must be > 0 and --video_size at least 16 x 16")
    return reference_solver(args.mujoco_iterations, args.mujoco_ls_iterations)


def record_warp(task, policy, args, out: Path, meta: dict) -> dict:
    record = run_rollout(task, policy, args.steps).arrays(meta | {"engine": "warp"})
    save_record(out / "rollout.npz", record)
    summary = summarize(record) | {"solver": solver_settings(task.sim.mjm)}
    if not args.no_video and GL.backend is None:
        summary["video"] = {"skipped": GL.reason}
        print(f"[lap-warp] video skipped: no OpenGL backend loads ({GL.reason}); for video: {GL_PACKAGES}")
    elif not args.no_video:
        stride = max(1, round(1.0 / (task.control_dt * args.video_fps)))
        worlds = min(args.video_worlds, task.num_envs)
        fps = 1.0 / (task.control_dt * stride)
        w, h = (2 * (s // 2) for s in args.video_size)  # the encoder wants even sizes
        with atomic_path(out / "rollout.mp4") as tmp:
            markers = record["target_xy"][::stride, :worlds] if "target_xy" in record else None
            frames = render_video(task.sim.mjm, record["qpos"][::stride, :worlds], tmp, fps, w, h, markers=markers)
        summary["video"] = {"frames": frames, "fps": fps, "worlds": worlds}
    return summary


def record_classic(task_class, cfg, device: str, args, solver: dict, out: Path, meta: dict) -> dict:
    """The exported policy in classic MuJoCo, a few worlds of a fresh task, with ``solver``."""
    cfg = copy.deepcopy(cfg)
    cfg.env.num_envs = args.mujoco_envs
    task = task_class(cfg, device)
    task.set_training_progress(1.0)
    if args.mujoco_policy == "onnx":
        policy = load_onnx(out / "policy.onnx")
    else:
        net = load_torchscript(out / "policy.pt")
        policy = lambda obs: net(obs.cpu())  # noqa: E731
    recorder, physics = run_classic(task, lambda obs: policy(obs).to(task.device), args.steps, solver)
    policy_file = "policy.onnx" if args.mujoco_policy == "onnx" else "policy.pt"
    record = recorder.arrays(meta | {"engine": "mujoco", "policy_file": policy_file})
    save_record(out / "rollout_mujoco.npz", record)
    # MuJoCo's warnings (an unstable state, say) are counts over every world and step.
    return summarize(record) | {"solver": solver_settings(physics.models[0]), "mujoco_warnings": physics.warnings()}


def main(argv=None) -> None:
    args = parse_args(argv)
    solver = check_arguments(args)
    task_name, task_class, cfg, device = resolve_task_cfg(args)
    out = check_out_dir(args.out or Path("exports") / task_name, args.overwrite)
    checkpoint = find_checkpoint(args.checkpoint, Path(args.log_root), task_name)
    check_checkpoint_task(checkpoint, task_name)
    apply_run_networks(cfg, checkpoint, args.set)

    print(f"[lap-warp] play {task_name}: {cfg.env.num_envs} envs on {device}, {args.steps} steps, {checkpoint}")
    task, runner = load_runner(task_class, cfg, device, checkpoint, task_name)
    task.set_training_progress(1.0)  # the policy as deployed: any training-time guidance is over
    prepare_out_dir(out, args.overwrite)  # every input is valid: the first write
    policy = runner.get_inference_policy(device)
    check = export_policy(policy, task, out)
    worst = max(check["torchscript_max_abs_error"], check["onnx_max_abs_error"])
    print(f"[lap-warp] wrote policy.pt and policy.onnx (largest difference to the torch pipeline {worst:.1e})")

    meta = {"task": task_name, "checkpoint": str(checkpoint)}
    summary = {"task": task_name, "checkpoint": str(checkpoint), "num_envs": cfg.env.num_envs, "steps": args.steps,
               "engine": args.engine, "device": device, "export_check": check}
    summary["warp"] = record_warp(task, policy, args, out, meta)
    if args.engine == "mujoco":
        summary["mujoco"] = record_classic(task_class, cfg, device, args, solver, out, meta)
    write_json(out / "summary.json", summary)
    for engine in ("warp", "mujoco"):
        if engine in summary:
            print(engine_line(engine, summary[engine]))
    print(f"[lap-warp] done: {out}")


def engine_line(engine: str, s: dict) -> str:
    """One engine's results, with the solver it ran and MuJoCo's warnings."""
    fmt = lambda v, spec=".3f": "-" if v is None else format(v, spec)  # noqa: E731  (no style term: None)
    solver = s["solver"]
    e = s["first_episodes"]
    if e.get("episodes"):
        walks = ", walks" if e["walks"] else ""
        if e.get("success_share") is not None:
            walks += f", success {100 * e['success_share']:.1f} %"
        running = f", {e['running']} still running" if e["running"] else ""
        scored = (f"first episodes: task return {fmt(e['task_return'], '.1f')}, style return "
                  f"{fmt(e['style_return'], '.1f')}, falls {100 * e['fall_share']:.1f} % of {e['episodes']}"
                  f"{running}{walks}; ")
    else:
        scored = f"first episodes: none ended in {s['steps']} steps; "
    line = (f"[lap-warp] {engine:>6}: {scored}task reward/step {fmt(s['task_reward_per_step'])}, style/step "
            f"{fmt(s['style_reward_per_step'])}, speed {s['forward_speed_mean']:.3f} m/s, falls {s['falls']}; "
            f"solver {solver['iterations']} / {solver['ls_iterations']} iterations, tolerance {solver['tolerance']:g}")
    if "mujoco_warnings" in s:
        warnings = ", ".join(f"{name} x{n}" for name, n in s["mujoco_warnings"].items())
        line += f"; MuJoCo warnings: {warnings or 'none'}"
    return line


if __name__ == "__main__":
    run_main(main)
