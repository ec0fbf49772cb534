"""Videos during training, the loggers, and the native viewer's refusals and keys (CPU)."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import tensorboard_events
from tests.test_play import _without_egl

ROOT = Path(__file__).resolve().parent.parent
FAST = ["--task", "a1_flat", "--max_iterations", "2", "--device", "cpu", "--num_envs", "4",
        "--set", "runner.num_steps_per_env=4", "runner.hidden_dims=[32, 32]", "eval.num_envs=0"]
FILM = ["--video_every", "1", "--video_seconds", "0.4", "--video_worlds", "2"]


def run(args, env=None, front_end="train.py"):
    return subprocess.run([sys.executable, *([str(ROOT / front_end)] if front_end else []), *args],
                          capture_output=True, text=True, cwd=ROOT, timeout=600, env=env)


def one_run(log_root: Path) -> Path:
    (run_dir,) = (log_root / "a1_flat").iterdir()
    return run_dir


def frames_of(video: Path) -> list[np.ndarray]:
    import imageio.v2 as imageio

    reader = imageio.get_reader(str(video))
    try:
        return list(reader.iter_data())
    finally:
        reader.close()


def test_videos_are_filmed_in_the_background_and_logged_to_tensorboard(tmp_path):
    r = run([*FAST, *FILM, "--log_root", str(tmp_path)])
    assert r.returncode == 0, r.stderr[-3000:]
    videos = one_run(tmp_path) / "videos"
    assert (videos / "scene.xml").is_file()
    for it in (0, 1):
        with np.load(videos / f"iter_{it:04d}.npz") as states:
            qpos, fps = states["qpos"], float(states["fps"])
        # 0.4 s at 100 Hz control, every 3rd step (33.3 fps): 14 frames of 2 worlds of the A1's 19 qpos
        assert qpos.shape == (14, 2, 19) and fps == pytest.approx(100 / 3)
        assert np.abs(qpos[-1] - qpos[0]).max() > 1e-3  # the worlds move: the clip is of the policy acting
        frames = frames_of(videos / f"iter_{it:04d}.mp4")
        assert len(frames) == 14 and frames[0].shape == (240, 640, 3)  # the two worlds side by side
        assert (videos / f"iter_{it:04d}.gif").is_file()
    assert not list(videos.glob(".*"))  # no temporary file left
    events = tensorboard_events(one_run(tmp_path), images=0, tensors=0)
    # both films at their own iterations, the last one logged when training ended
    assert [image.step for image in events.Images("video")] == [0, 1]
    config = events.Tensors("config/task/text_summary")[0].tensor_proto.string_val[0].decode()
    assert "num_envs: 4" in config and "planar_velocity_tracking" in config

    # Filmed again from the states alone, by the tool, to the same frames.
    (videos / "iter_0001.mp4").unlink()
    r = run(["-m", "lap_warp.tools.render", str(one_run(tmp_path))], front_end=None)
    assert r.returncode == 0 and "iter_0001.mp4" in r.stdout and "iter_0000" not in r.stdout, r.stderr[-2000:]
    again = frames_of(videos / "iter_0001.mp4")
    assert len(again) == 14 and np.abs(again[-1].astype(int) - frames[-1]).mean() < 2.0


def test_without_opengl_the_flag_is_refused_and_the_states_can_be_filmed_later(tmp_path):
    no_gl = _without_egl(tmp_path) | {"MUJOCO_GL": "egl"}  # as on the GPU machine: no EGL library
    r = run([*FAST, *FILM, "--log_root", str(tmp_path)], env=no_gl)
    assert r.returncode == 2 and not (tmp_path / "a1_flat").exists(), r.stderr[-2000:]
    (line,) = r.stderr.strip().splitlines()
    assert "--video_every" in line and "MUJOCO_GL=egl" in line and "lap_warp.tools.render" in line
    assert "--video_later" in line

    r = run([*FAST, *FILM, "--video_later", "--log_root", str(tmp_path)], env=no_gl)
    assert r.returncode == 0, r.stderr[-3000:]
    videos = one_run(tmp_path) / "videos"
    assert sorted(p.name for p in videos.glob("iter_*")) == ["iter_0000.npz", "iter_0001.npz"]
    r = run(["-m", "lap_warp.tools.render", str(one_run(tmp_path))], env=no_gl, front_end=None)
    assert r.returncode == 2 and "MUJOCO_GL=egl" in r.stderr and not list(videos.glob("*.mp4"))
    r = run(["-m", "lap_warp.tools.render", str(one_run(tmp_path))], front_end=None)  # a machine that renders
    assert r.returncode == 0, r.stderr[-2000:]
    assert [len(frames_of(videos / f"iter_{it:04d}.mp4")) for it in (0, 1)] == [14, 14]


def wandb_records(path: Path):
    """The records of an offline W&B run file (LevelDB's log format: 32 KiB blocks of
    chunks, each a 7-byte header (crc32, length, type: 1 full, 2 first, 3 middle, 4 last))."""
    from wandb.proto import wandb_internal_pb2 as pb

    data, pos, block, chunks = path.read_bytes(), 7, 32768, b""  # after W&B's 7-byte file header
    while pos + 7 <= len(data):
        left = block - pos % block
        _, length, kind = struct.unpack("<IHB", data[pos:pos + 7]) if left >= 7 else (0, 0, 0)
        if length == 0 and kind == 0:  # a block's zero padding
            pos += left
            continue
        chunks += data[pos + 7:pos + 7 + length]
        pos += 7 + length
        if kind in (1, 4):
            record = pb.Record()
            record.ParseFromString(chunks)
            chunks = b""
            yield record


def test_wandb_offline_run_holds_the_config_the_metrics_and_the_videos(tmp_path):
    pytest.importorskip("wandb")
    env = os.environ | {"WANDB_MODE": "offline", "WANDB_SILENT": "true", "MUJOCO_GL": "egl"}
    env.pop("WANDB_DIR", None)
    r = run([*FAST, *FILM, "--logger", "wandb", "--log_root", str(tmp_path)], env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    (run_file,) = one_run(tmp_path).glob("wandb/offline-run-*/run-*.wandb")  # inside the run folder
    config, history = {}, []
    for record in wandb_records(run_file):
        kind = record.WhichOneof("record_type")
        if kind == "config":
            config |= {u.key: json.loads(u.value_json) for u in record.config.update}
        elif kind == "history":
            history.append({i.key or "/".join(i.nested_key): i.value_json for i in record.history.item})
    assert config["task"]["env"]["num_envs"] == 4 and config["runner"]["num_steps_per_env"] == 4
    assert config["task"]["rewards"]["task"]["func"] == "planar_velocity_tracking"
    steps = [json.loads(h["_step"]) for h in history if "Loss/surrogate" in h]
    assert steps == [0, 1]
    videos = {key: json.loads(value) for h in history for key, value in h.items()
              if key.startswith("video/") and key.endswith("/path")}
    # each film once, W&B's own copies never logged again
    assert sorted(videos) == ["video/iter_0000/path", "video/iter_0001/path"] and len(set(videos.values())) == 2
    saved = {f.path for record in wandb_records(run_file) if record.WhichOneof("record_type") == "files"
             for f in record.files.files}
    assert {"model_0.pt", "model_1.pt"} <= saved  # the checkpoints


def test_a_missing_wandb_is_one_line_naming_the_extra(monkeypatch):
    import importlib.util

    from lap_warp.errors import LapWarpError
    from lap_warp.learn.train_args import check_counts, parse_args

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "wandb" else real(name, *a))
    with pytest.raises(LapWarpError, match=r"\[wandb\]"):
        check_counts(parse_args(["--task", "a1_flat", "--logger", "wandb"]))
    check_counts(parse_args(["--task", "a1_flat"]))  # TensorBoard needs no extra


@pytest.mark.parametrize("bad", [["--video_every", "0"], ["--video_seconds", "nan", "--video_every", "2"],
                                 ["--video_later"], ["--video_every", "1", "--video_worlds", "0"]])
def test_bad_video_flags_are_refused(bad):
    from lap_warp.errors import LapWarpError
    from lap_warp.learn.train_args import check_counts, parse_args

    with pytest.raises(LapWarpError, match="--video"):
        check_counts(parse_args(["--task", "a1_flat", *bad]))


# ---------------------------------------------------------------- the native viewer
def test_the_native_viewer_without_a_display_is_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    bare = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    for env, why in ((bare, "no display"), (bare | {"DISPLAY": ":93"}, "no OpenGL context on display ':93'")):
        r = run(["--task", "a1_flat", "--viewer", "native", "--out", str(out), "--log_root", str(tmp_path)],
                env=env, front_end="play.py")
        assert r.returncode == 2 and r.stdout == "", r.stderr
        (line,) = r.stderr.strip().splitlines()
        assert line.startswith("error: --viewer native: ") and why in line, line
    assert list(tmp_path.iterdir()) == []


def test_viewer_keys_change_the_command_within_its_ranges():
    from lap_warp.output.viewer import KEY_DOWN, KEY_LEFT, KEY_RIGHT, KEY_SPACE, KEY_UP, Controls, apply_key

    low, high = np.array([-1.0, -0.5, -1.0]), np.array([1.0, 0.5, 1.0])
    zero = np.zeros(3)
    expect = {KEY_UP: [0.1, 0, 0], ord("W"): [0.1, 0, 0], KEY_DOWN: [-0.1, 0, 0], ord("S"): [-0.1, 0, 0],
              KEY_LEFT: [0, 0.1, 0], ord("A"): [0, 0.1, 0], KEY_RIGHT: [0, -0.1, 0], ord("D"): [0, -0.1, 0],
              ord("Q"): [0, 0, 0.2], ord("E"): [0, 0, -0.2]}
    for key, want in expect.items():
        command, paused = apply_key(key, zero, False, low, high)
        assert np.allclose(command, want) and not paused, chr(key) if key < 256 else key
    assert apply_key(KEY_SPACE, zero, False)[1] and not apply_key(KEY_SPACE, zero, True)[1]
    assert np.array_equal(apply_key(ord("X"), [0.3, 0, 0], False)[0], [0.3, 0, 0])  # not a command key
    command = zero
    for _ in range(8):
        command, _ = apply_key(KEY_LEFT, command, False, low, high)
    assert command[1] == 0.5  # held at the range's edge
    controls = Controls(low, high)
    assert np.array_equal(controls.take_command(), zero) and controls.take_command() is None  # given once
    controls.on_key(ord("W"))
    controls.on_key(KEY_SPACE)
    assert np.allclose(controls.take_command(), [0.1, 0, 0]) and controls.paused


def test_the_native_viewer_steps_the_policy_live_and_gives_the_task_the_keys_command(tmp_path, monkeypatch):
    """The viewer's loop with MuJoCo's window replaced (no display here): keys pressed in the
    window reach the task's command term, and the window shows the simulated world 0."""
    import argparse

    import mujoco.viewer

    import lap_warp.learn.velocity_eval as velocity_eval
    from lap_warp.config import to_dict
    from lap_warp.learn.rl import RslRlVecEnv, Runner, runner_dict
    from lap_warp.output.viewer import KEY_UP, play_native
    from lap_warp.registry import get_task

    entry = get_task("a1_velocity")
    cfg = entry.make_cfg()
    cfg.env.num_envs, cfg.runner.hidden_dims = 2, (16,)
    runner = Runner(RslRlVecEnv(entry.task_class(cfg, "cpu"), to_dict(cfg)), runner_dict(cfg.runner), device="cpu")
    runner.task_name = "a1_velocity"
    runner.save(str(tmp_path / "model_0.pt"))

    terms, shown = [], []
    find_term = velocity_eval.held_command_term
    monkeypatch.setattr(velocity_eval, "held_command_term", lambda task: terms.append((task, find_term(task))) or
                        terms[-1][1])

    class Window:  # mujoco.viewer.launch_passive's handle, for 6 frames
        def __init__(self, mjm, data, key_callback):
            self.data, self.press = data, key_callback

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def is_running(self):
            return len(shown) < 6

        def sync(self):
            if not shown:
                for key in (KEY_UP, KEY_UP, ord("A"), ord("E")):
                    self.press(key)
            shown.append(self.data.qpos.copy())

    monkeypatch.setattr(mujoco.viewer, "launch_passive", Window)
    args = argparse.Namespace(checkpoint=str(tmp_path / "model_0.pt"), log_root=str(tmp_path), set=[])
    play_native(args, "a1_velocity", entry.task_class, cfg, "cpu")
    (task, term), = terms
    assert np.allclose(term.held.cpu().numpy(), [[0.2, 0.1, -0.2]] * 2)  # every world gets the keys' command
    assert np.allclose(term.command.cpu().numpy(), [[0.2, 0.1, -0.2]] * 2)  # and the policy reads it now
    assert np.abs(shown[-1] - shown[1]).max() > 1e-4  # the robot moves in the window
    assert np.allclose(shown[-1], task.sim.qpos[0].cpu().numpy())  # world 0, as simulated
