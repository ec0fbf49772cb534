"""Video of recorded states with MuJoCo's offscreen renderer (``mujoco.Renderer``).

The OpenGL provider is chosen by ``MUJOCO_GL``, read once when ``mujoco`` is
first imported, so a front end calls ``choose_gl_backend`` before importing
anything that imports mujoco. Headless Linux:
  * EGL (``MUJOCO_GL=egl``): the NVIDIA driver's EGL on a GPU machine; on a
    CPU-only machine Mesa's EGL with its llvmpipe software rasteriser
    (Debian / Ubuntu packages libegl1, libegl-mesa0, libgl1-mesa-dri);
  * OSMesa (``MUJOCO_GL=osmesa``): software only (package libosmesa6).
PyOpenGL (a dependency of mujoco) does the binding in both cases. Where the
chosen provider cannot be loaded, ``import mujoco`` itself may fail (some
PyOpenGL versions raise inside it when no EGL library exists), so the
provider is tried in a child process first, and where none loads rendering
is switched off (``MUJOCO_GL=disable``) and everything else still runs.
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lap_warp.errors import LapWarpError

CAMERA = "track"
GL_PACKAGES = "apt install libegl1 libegl-mesa0 libgl1-mesa-dri (EGL) or libosmesa6 (OSMesa)"
_DISABLED = ("disable", "disabled", "off", "false", "0")
# A context made current: what the offscreen renderer needs first.
_PROBE = "import mujoco; c = mujoco.GLContext(16, 16); c.make_current(); c.free()"


@dataclass(frozen=True)
class GlChoice:
    backend: str | None  # the MUJOCO_GL that loads, or None: no rendering
    reason: str = ""  # why there is none


def probe_gl_backend(backend: str, env: dict | None = None, timeout: float = 60.0) -> str:
    """Why ``MUJOCO_GL=backend`` cannot make an OpenGL context, tried in a child
    process (``env``: its environment, default this one's); '' if it can."""
    env = dict(os.environ if env is None else env) | {"MUJOCO_GL": backend}
    try:
        r = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return f"MUJOCO_GL={backend}: no OpenGL context within {timeout:.0f} s"
    if r.returncode == 0:
        return ""
    lines = [line.strip() for line in r.stderr.splitlines() if line.strip()]
    last = lines[-1] if lines else f"exit code {r.returncode}"
    return f"MUJOCO_GL={backend}: {last}"


def choose_gl_backend() -> GlChoice:
    """Set ``MUJOCO_GL`` before mujoco is imported: the user's choice if it
    loads, else EGL, else OSMesa; where none loads, ``disable`` (mujoco then
    imports without OpenGL) and the reason. Once mujoco is imported the choice
    is made: it is returned untried."""
    given = os.environ.get("MUJOCO_GL", "").strip().lower()
    if "mujoco" in sys.modules:
        return GlChoice(None if given in _DISABLED else given or "default")
    if given in _DISABLED:
        return GlChoice(None, f"MUJOCO_GL={given}")
    reasons = []
    for backend in [given] if given else ["egl", "osmesa"]:
        reason = probe_gl_backend(backend)
        if not reason:
            os.environ["MUJOCO_GL"] = backend
            return GlChoice(backend)
        reasons.append(reason)
    os.environ["MUJOCO_GL"] = "disable"
    return GlChoice(None, "; ".join(reasons))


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


MARKER_RADIUS = 0.1  # m: a target's disc on the floor (the rod task's success radius)
MARKER_RGBA = np.array([0.1, 0.8, 0.2, 0.6], dtype=np.float32)


def add_marker(scene, xy) -> None:
    """A flat green disc on the floor at ``xy`` in a rendered scene (not in the model)."""
    import mujoco

    if scene.ngeom >= scene.maxgeom:
        return
    mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_CYLINDER,
                        np.array([MARKER_RADIUS, MARKER_RADIUS, 0.003]), np.array([xy[0], xy[1], 0.003]),
                        np.eye(3).flatten(), MARKER_RGBA)
    scene.ngeom += 1


def render_video(mjm, qpos: np.ndarray, path: Path, fps: float, width: int = 640, height: int = 480,
                 camera: str = CAMERA, markers: np.ndarray | None = None, progress=None) -> int:
    """Write an mp4 of the states ``qpos`` [frames, worlds, nq] (one tile per
    world) seen from ``camera``, with a disc at each of ``markers`` [frames, worlds, 2]
    (floor positions, e.g. a target) if given; ``progress(done)`` follows the
    frames. Returns the number of frames."""
    import imageio.v2 as imageio
    import mujoco

    from lap_warp.sim.terrain import TERRAIN_GROUP  # here: it imports mujoco, which must follow MUJOCO_GL

    if mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
        raise LapWarpError(f"the model has no camera named '{camera}' to film from")
    # The offscreen buffer of the model bounds the image size.
    width = min(width, int(mjm.vis.global_.offwidth))
    height = min(height, int(mjm.vis.global_.offheight))
    data = mujoco.MjData(mjm)
    shown = mujoco.MjvOption()
    shown.geomgroup[TERRAIN_GROUP] = 1  # a terrain's height field: a group MuJoCo hides by default
    try:
        renderer = mujoco.Renderer(mjm, height, width)
    except Exception as e:  # no GL provider: missing libraries or MUJOCO_GL set too late
        raise LapWarpError(
            f"cannot render (MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r}): {e}. Headless machines need EGL or "
            f"OSMesa: {GL_PACKAGES}, and MUJOCO_GL=egl or osmesa set before Python starts; or pass --no_video"
        ) from None
    # macro_block_size 1: any image size, no silent resize
    writer = imageio.get_writer(str(path), format="FFMPEG", fps=fps, codec="libx264", quality=7, macro_block_size=1)
    try:
        with renderer:
            for f, frame_qpos in enumerate(qpos):
                tiles = []
                for n, world_qpos in enumerate(frame_qpos):
                    data.qpos[:] = world_qpos
                    mujoco.mj_forward(mjm, data)
                    renderer.update_scene(data, camera=camera, scene_option=shown)
                    if markers is not None:
                        add_marker(renderer.scene, markers[f, n])
                    tiles.append(renderer.render().copy())
                writer.append_data(grid_frame(tiles))
                if progress is not None:
                    progress(f + 1)
    finally:
        writer.close()
    return int(qpos.shape[0])
