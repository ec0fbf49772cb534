"""play.py's work once its arguments are parsed: load the policy, export it,
record a rollout in MuJoCo Warp (and, with ``--engine mujoco``, classic
MuJoCo), film it and summarise it in the paper's metric. play.py documents
the files written."""

from __future__ import annotations

import copy
import math
import shutil
from pathlib import Path

from lap_warp.cli_args import check_at_least
from lap_warp.errors import LapWarpError
from lap_warp.files import atomic_path, write_json
from lap_warp.learn.evaluation import fall_causes_text
from lap_warp.learn.rl import apply_run_networks, check_checkpoint_task, find_checkpoint, load_runner
from lap_warp.output.classic import reference_solver, run_classic, solver_settings
from lap_warp.output.commands import CommandSchedule
from lap_warp.output.export import export_policy, load_onnx, load_torchscript, torchscript_policy
from lap_warp.output.metadata import deploy_metadata, encode
from lap_warp.output.render import GL_PACKAGES, GlChoice, render_video
from lap_warp.output.rollout import (
    OUTPUT_DIRS,
    OUTPUT_FILES,
    Progress,
    check_out_dir,
    prepare_out_dir,
    run_rollout,
    save_record,
    summarize,
)
from lap_warp.output.scene_file import export_scene


def check_arguments(args) -> dict:
    """Checks what needs no task; returns the classic engine's solver."""
    check_at_least(steps=(args.steps, 1), mujoco_envs=(args.mujoco_envs, 1), video_worlds=(args.video_worlds, 1))
    if not 0 < args.video_fps < math.inf or min(args.video_size) < 16:  # "not 0 <" refuses a NaN as well
        raise LapWarpError(f"--video_fps must be > 0 and finite (got {args.video_fps}) and --video_size at least "
                           f"16 x 16 (got {args.video_size[0]} x {args.video_size[1]})")
    return reference_solver(args.mujoco_iterations, args.mujoco_ls_iterations)


def wrote(path: Path) -> None:
    size = path.stat().st_size
    shown = f"{size / 2**20:.1f} MiB" if size >= 2**20 else f"{size / 1024:.0f} KiB"
    print(f"[lap-warp] wrote {path} ({shown})", flush=True)


def record_warp(task, policy, args, out: Path, meta: dict, gl: GlChoice, command=None) -> dict:
    progress = Progress(f"warp rollout of {task.num_envs} worlds", args.steps)
    record = run_rollout(task, policy, args.steps, progress=progress, command=command).arrays(meta | {"engine": "warp"})
    save_record(out / "rollout.npz", record)
    wrote(out / "rollout.npz")
    summary = summarize(record) | {"solver": solver_settings(task.sim.mjm)}
    if not args.no_video and gl.backend is None:
        summary["video"] = {"skipped": gl.reason}
        print(f"[lap-warp] video skipped: no OpenGL backend loads ({gl.reason}); for video: {GL_PACKAGES}")
    elif not args.no_video:
        stride = max(1, round(1.0 / (task.control_dt * args.video_fps)))
        worlds = min(args.video_worlds, task.num_envs)
        fps = 1.0 / (task.control_dt * stride)
        w, h = (2 * (s // 2) for s in args.video_size)  # the encoder wants even sizes
        with atomic_path(out / "rollout.mp4") as tmp:
            markers = record["target_xy"][::stride, :worlds] if "target_xy" in record else None
            qpos = record["qpos"][::stride, :worlds]
            frames = render_video(task.sim.mjm, qpos, tmp, fps, w, h, markers=markers,
                                  progress=Progress(f"video of {worlds} world(s)", len(qpos), unit="frames"))
        wrote(out / "rollout.mp4")
        summary["video"] = {"frames": frames, "fps": fps, "worlds": worlds}
    return summary


def record_classic(task_class, cfg, device: str, args, solver: dict, out: Path, meta: dict, command=None) -> dict:
    """The exported policy in classic MuJoCo, a few worlds of a fresh task, with ``solver``."""
    cfg = copy.deepcopy(cfg)
    cfg.env.num_envs = args.mujoco_envs
    task = task_class(cfg, device)
    task.set_training_progress(1.0)
    if args.mujoco_policy == "onnx":
        policy = load_onnx(out / "policy.onnx", with_action=True)
    else:
        policy = torchscript_policy(load_torchscript(out / "policy.pt"))
    progress = Progress(f"mujoco rollout of {task.num_envs} worlds", args.steps)

    def on_device(obs):
        return tuple(None if t is None else t.to(task.device) for t in policy(obs))

    recorder, physics = run_classic(task, on_device, args.steps, solver, progress, command)
    policy_file = "policy.onnx" if args.mujoco_policy == "onnx" else "policy.pt"
    record = recorder.arrays(meta | {"engine": "mujoco", "policy_file": policy_file})
    save_record(out / "rollout_mujoco.npz", record)
    wrote(out / "rollout_mujoco.npz")
    # MuJoCo's warnings (an unstable state, say) are counts over every world and step.
    return summarize(record) | {"solver": solver_settings(physics.models[0]), "mujoco_warnings": physics.warnings()}


def play(args, gl: GlChoice, solver: dict, task_name: str, task_class: type, cfg, device: str, notices=()) -> None:
    """Everything play.py does once its arguments are parsed and its task resolved;
    ``gl`` is the OpenGL provider chosen before mujoco was imported, ``solver``
    the classic engine's (``check_arguments``), ``notices`` printed once every input passed."""
    notices = list(notices)
    out = check_out_dir(args.out or Path("exports") / task_name, args.overwrite)
    checkpoint = find_checkpoint(args.checkpoint, Path(args.log_root), task_name, finished_only=True,
                                 notify=notices.append)
    check_checkpoint_task(checkpoint, task_name)
    apply_run_networks(cfg, checkpoint, args.set)
    for notice in notices:
        print(notice)

    engines = "MuJoCo Warp, then classic MuJoCo" if args.engine == "mujoco" else "MuJoCo Warp"
    print(f"[lap-warp] play {task_name}: {cfg.env.num_envs} envs on {device}, {args.steps} steps in {engines}, "
          f"{checkpoint}")
    task, runner = load_runner(task_class, cfg, device, checkpoint, task_name)
    task.set_training_progress(1.0)  # the policy as deployed: any training-time guidance is over
    command = CommandSchedule.from_args(args, task, task_name)
    made = not out.exists()
    prepare_out_dir(out, args.overwrite)  # every input is valid: the first write
    try:
        summary = export_and_record(args, gl, solver, task_name, task_class, cfg, device, checkpoint, task, runner, out,
                                    command)
    except BaseException:
        # A half export (policy files and no summary.json) would pass for a whole one: none is left.
        for name in OUTPUT_FILES:
            (out / name).unlink(missing_ok=True)
        for name in OUTPUT_DIRS:
            shutil.rmtree(out / name, ignore_errors=True)
        if made and not any(out.iterdir()):
            out.rmdir()
        raise
    for engine in ("warp", "mujoco"):
        if engine in summary:
            print(engine_line(engine, summary[engine]))
    written = ", ".join(name for name in OUTPUT_FILES if (out / name).exists())
    print(f"[lap-warp] done: {out} ({written})")


def export_and_record(args, gl, solver, task_name, task_class, cfg, device, checkpoint, task, runner, out,
                      command=None) -> dict:
    """Every file of the export, summary.json last; returns the summary."""
    policy = runner.get_inference_policy(device)
    scene = export_scene(task, out)
    check = export_policy(policy, task, out, encode(deploy_metadata(task, task_name, scene["sha256"])))
    worst = max(check["torchscript_max_abs_error"], check["onnx_max_abs_error"])
    print(f"[lap-warp] wrote {out / 'scene.xml'}, policy.pt and policy.onnx with their metadata (largest "
          f"difference to the torch pipeline {worst:.1e})", flush=True)

    meta = {"task": task_name, "checkpoint": str(checkpoint)}
    summary = {"task": task_name, "checkpoint": str(checkpoint), "num_envs": cfg.env.num_envs, "steps": args.steps,
               "engine": args.engine, "device": device, "export_check": check, "scene": scene}
    if command is not None:  # (time_s, command...) rows
        summary["command_schedule"] = [[float(t), *map(float, v)] for t, v in zip(command.times, command.values)]
    summary["warp"] = record_warp(task, policy, args, out, meta, gl, command)
    if args.engine == "mujoco":
        summary["mujoco"] = record_classic(task_class, cfg, device, args, solver, out, meta, command)
    write_json(out / "summary.json", summary)
    wrote(out / "summary.json")
    return summary


def engine_line(engine: str, s: dict) -> str:
    """One engine's results, with the solver it ran and MuJoCo's warnings."""
    fmt = lambda v, spec=".3f": "-" if v is None else format(v, spec)  # noqa: E731  (no style term: None)
    solver = s["solver"]
    e = s["first_episodes"]
    if e.get("episodes"):
        walks = ", walks" if e["walks"] else ""
        if e.get("success_share") is not None:
            walks += f", success {100 * e['success_share']:.1f} %"
        if e.get("reached_share") is not None:
            walks += f", reached {100 * e['reached_share']:.1f} %"
        running = f", {e['running']} still running" if e["running"] else ""
        scored = (f"first episodes: task return {fmt(e['task_return'], '.1f')}, style return "
                  f"{fmt(e['style_return'], '.1f')}, falls {100 * e['fall_share']:.1f} % of {e['episodes']}"
                  f"{fall_causes_text(e)}"
                  f"{running}{walks}; ")
    else:
        scored = f"first episodes: none ended in {s['steps']} steps; "
    line = (f"[lap-warp] {engine:>6}: {scored}task reward/step {fmt(s['task_reward_per_step'])}, style/step "
            f"{fmt(s['style_reward_per_step'])}, speed {s['forward_speed_mean']:.3f} m/s, falls {s['falls']}; "
            + (f"tracking rms vx {fmt(r['vx'])} vy {fmt(r['vy'])} m/s wz {fmt(r['wz'])} rad/s; "
               if (r := (s.get("velocity") or {}).get("track_rms")) else "")
            + f"solver {solver['iterations']} / {solver['ls_iterations']} iterations, tolerance {solver['tolerance']:g}")
    if "mujoco_warnings" in s:
        warnings = ", ".join(f"{name} x{n}" for name, n in s["mujoco_warnings"].items())
        line += f"; MuJoCo warnings: {warnings or 'none'}"
    return line
