"""Video of recorded states with MuJoCo's offscreen renderer (``mujoco.Renderer``).

The OpenGL provider is chosen by ``MUJOCO_GL``, read once when ``mujoco`` is
first imported, so a front end calls ``choose_gl_backend`` before importing
anything that imports mujoco. Headless Linux:
  * EGL (``MUJOCO_GL=egl``): the NVIDIA driver's EGL on a GPU machine; on a
    CPU-only machine Mesa's EGL with its llvmpipe software rasteriser
    (Debian / Ubuntu packages libegl1, libegl-mesa0, libgl1-mesa-dri);
  * OSMesa (``MUJOCO_GL=osmesa``): software only (package libosmesa6).
PyOpenGL (a dependency of mujoco) does the binding in both cases.
"""

from __future__ import annotations

import ctypes.util
import os
from pathlib import Path

import numpy as np

from lap_warp.errors import LapWarpError

CAMERA = "track"
_PACKAGES = "apt install libegl1 libegl-mesa0 libgl1-mesa-dri (EGL) or libosmesa6 (OSMesa)"


def choose_gl_backend() -> str:
    """Set ``MUJOCO_GL`` unless the user did: EGL where an EGL library exists
    (GPU or Mesa), else OSMesa. Returns the choice."""
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not chosen:
        chosen = "egl" if ctypes.util.find_library("EGL") or not ctypes.util.find_library("OSMesa") else "osmesa"
        os.environ["MUJOCO_GL"] = chosen
    return chosen


def grid_frame(images: list[np.ndarray]) -> np.ndarray:
    """Tile same-sized images [H, W, 3] into a near-square grid (black padding)."""
    cols = int(np.ceil(np.sqrt(len(images))))
    rows = int(np.ceil(len(images) / cols))
    h, w, c = images[0].shape
    frame = np.zeros((rows * h, cols * w, c), dtype=np.uint8)
    for i, image in enumerate(images):
        r, k = divmod(i, cols)
        frame[r * h : (r + 1) * h, k * w : (k + 1) * w] = image
    return frame


def render_video(mjm, qpos: np.ndarray, path: Path, fps: float, width: int = 640, height: int = 480,
                 camera: str = CAMERA) -> int:
    """Write an mp4 of the states ``qpos`` [frames, worlds, nq] (one tile per
    world) seen from ``camera``; returns the number of frames."""
    import imageio.v2 as imageio
    import mujoco

    if mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
        raise LapWarpError(f"the model has no camera named '{camera}' to film from")
    # The offscreen buffer of the model bounds the image size.
    width = min(width, int(mjm.vis.global_.offwidth))
    height = min(height, int(mjm.vis.global_.offheight))
    data = mujoco.MjData(mjm)
    try:
        renderer = mujoco.Renderer(mjm, height, width)
    except Exception as e:  # no GL provider: missing libraries or MUJOCO_GL set too late
        raise LapWarpError(
            f"cannot render (MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r}): {e}. Headless machines need EGL or "
            f"OSMesa: {_PACKAGES}, and MUJOCO_GL=egl or osmesa set before Python starts; or pass --no_video"
        ) from None
    # macro_block_size 1: any image size, no silent resize
    writer = imageio.get_writer(str(path), format="FFMPEG", fps=fps, codec="libx264", quality=7, macro_block_size=1)
    try:
        with renderer:
            for frame_qpos in qpos:
                tiles = []
                for world_qpos in frame_qpos:
                    data.qpos[:] = world_qpos
                    mujoco.mj_forward(mjm, data)
                    renderer.update_scene(data, camera=camera)
                    tiles.append(renderer.render().copy())
                writer.append_data(grid_frame(tiles))
    finally:
        writer.close()
    return int(qpos.shape[0])
