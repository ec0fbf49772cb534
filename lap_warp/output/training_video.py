"""Films of the policy during training (train.py ``--video_every K``).

After every K-th iteration a few worlds of their own (seeded as the
evaluation's: ``env.seed + eval.seed_offset``) run the policy for
``--video_seconds`` from their resets. Their states stay on the device
until the clip ends and then come to the host in one copy; a background
thread renders them with MuJoCo's offscreen renderer, so the training loop
waits only for the clip's steps. Written into ``<run>/videos/``, each file
atomically:
  scene.xml, scene_assets/   the model filmed (once, when the run starts)
  iter_<it>.npz              qpos [frames, worlds, nq], fps, iteration: the states, first
  iter_<it>.mp4, .gif        the film (the GIF, smaller, for TensorBoard)
``it`` is rsl-rl's iteration index, as in model_<it>.pt. The logger is
offered each mp4 at the next iteration's log (``lap_warp.learn.loggers``),
the last ones when training ends.

Where no OpenGL provider loads (the GPU machine's image has no EGL),
``--video_every`` is refused before training unless ``--video_later`` asks
for the states only; ``python -m lap_warp.tools.render RUN`` films them on a
machine that renders. A stopped run keeps the states of any film not yet
rendered.
"""

from __future__ import annotations

import copy
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lap_warp.errors import LapWarpError
from lap_warp.files import atomic_path
from lap_warp.learn.loggers import VIDEO_DIR
from lap_warp.output.render import GL_PACKAGES, choose_gl_backend, render_video

FPS = 30.0
SIZE = (320, 240)  # per world
GIF_SCALE = 2  # TensorBoard's GIF: half the size, half the frame rate


@dataclass(frozen=True)
class VideoPlan:
    every: int
    seconds: float
    worlds: int
    render: bool  # False: the states only (--video_later)


def video_plan(args) -> VideoPlan | None:
    """train.py's video flags, checked, with the OpenGL provider chosen; called before
    anything imports mujoco (``MUJOCO_GL`` is read once). Refuses ``--video_every``
    in one line where nothing renders, unless ``--video_later``."""
    if not args.video_every:
        return None
    render = not args.video_later
    if render:
        gl = choose_gl_backend()
        if gl.backend is None:
            raise LapWarpError(
                f"--video_every: no OpenGL provider renders here ({gl.reason}); add --video_later to record the "
                f"states and film them on a machine that renders with python -m lap_warp.tools.render RUN, or "
                f"install one: {GL_PACKAGES}")
    return VideoPlan(args.video_every, args.video_seconds, args.video_worlds, render)


def states_path(folder: Path, iteration: int) -> Path:
    return Path(folder) / f"iter_{iteration:04d}.npz"


def film_states(mjm, states: Path, size=SIZE) -> Path:
    """Render ``iter_<it>.npz`` into ``iter_<it>.mp4`` and its GIF; returns the mp4."""
    with np.load(states) as data:
        qpos, fps = data["qpos"], float(data["fps"])
    video = states.with_suffix(".mp4")
    w, h = (2 * (s // 2) for s in size)  # the encoder wants even sizes
    with atomic_path(video) as tmp:
        render_video(mjm, qpos, tmp, fps, w, h)
    write_gif(video, fps)
    return video


def write_gif(video: Path, fps: float) -> None:
    import imageio.v2 as imageio
    from PIL import Image

    reader = imageio.get_reader(str(video))
    try:
        frames = [Image.fromarray(f[::GIF_SCALE, ::GIF_SCALE])
                  for i, f in enumerate(reader.iter_data()) if i % GIF_SCALE == 0]
    finally:
        reader.close()
    with atomic_path(video.with_suffix(".gif")) as tmp:
        frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:], loop=0,
                       duration=int(1000 * GIF_SCALE / fps))


class TrainingVideos:
    """The films of one run: ``__call__(it, runner)`` after each iteration, ``start(log_dir)``
    once its folder exists, ``finish()`` when it ends."""

    def __init__(self, plan: VideoPlan, task_class, cfg, device: str):
        self.plan = plan
        film_cfg = copy.deepcopy(cfg)
        film_cfg.env.num_envs = plan.worlds
        self.seed = cfg.env.seed + cfg.eval.seed_offset
        film_cfg.env.seed = self.seed
        self.task = task_class(film_cfg, device)
        dt = self.task.control_dt
        self.stride = max(1, round(1.0 / (dt * FPS)))
        self.fps = 1.0 / (dt * self.stride)
        self.steps = max(1, round(plan.seconds / dt))
        self.folder: Path | None = None
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="lap-warp-video") if plan.render else None
        self._jobs = []
        self._lock = threading.Lock()
        self.failed = ""  # why a film did not render (its states stay)

    def start(self, log_dir: Path) -> None:
        from lap_warp.output.scene_file import export_scene

        self.folder = Path(log_dir) / VIDEO_DIR
        self.folder.mkdir(parents=True, exist_ok=True)
        export_scene(self.task, self.folder)  # what lap_warp.tools.render films the states with

    def due(self, it: int) -> bool:
        return (it + 1) % self.plan.every == 0

    def __call__(self, it: int, runner) -> Path | None:
        if not self.due(it) or self.folder is None:
            return None
        qpos = self.record(runner.alg.get_policy(), runner.progress)
        states = states_path(self.folder, it)
        with atomic_path(states) as tmp:
            with open(tmp, "wb") as f:
                np.savez_compressed(f, qpos=qpos, fps=np.float64(self.fps), iteration=np.int64(it))
        if self._pool is not None:
            self._jobs.append(self._pool.submit(self._film, states))
        return states

    def record(self, policy, progress: float = 1.0):
        """qpos [frames, worlds, nq] of one clip from the worlds' resets, on the host."""
        import torch

        task = self.task
        task.set_training_progress(progress)  # the policy acts as it does in training there
        task.generator.manual_seed(self.seed)
        obs = task.reset_all(keep_place=False)
        frames = []
        with torch.no_grad():
            for t in range(self.steps):
                if t % self.stride == 0:
                    frames.append(task.sim.qpos.clone())  # stays on the device: no host sync per step
                obs, _, _, _ = task.step(policy(obs))
        return torch.stack(frames).cpu().numpy()  # one copy to the host

    def _film(self, states: Path) -> None:
        try:
            film_states(self.task.sim.mjm, states)
        except Exception as e:  # the run goes on; the states stay for lap_warp.tools.render
            e = str(e) or type(e).__name__
            with self._lock:
                self.failed = self.failed or f"{states.name}: {e}"
            print(f"[lap-warp] video {states.with_suffix('.mp4').name} not rendered ({e}); its states stay in "
                  f"{states} for python -m lap_warp.tools.render", flush=True)

    def made(self) -> list[Path]:
        """The films written so far, oldest first."""
        return [] if self.folder is None else sorted(self.folder.glob("iter_*.mp4"))

    def finish(self, pending: bool = True) -> None:
        """Wait for the films being rendered (``pending``: the queued ones too; else they are
        dropped, their states kept). Idempotent."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=not pending)
