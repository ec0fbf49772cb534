"""Triangle meshes of a MuJoCo model's geoms, for a viewer that draws them itself (the web viewer).

The geoms MuJoCo's own viewer shows by default (groups 0 to 2) with some opacity are
drawn, and every height field whatever its group (the terrain's is in the height scan's
group). A moving body's geoms of one colour are merged into one mesh in the body's
frame, so that a frame moves it by the body's pose alone (``sim.xpos_w``,
``sim.xquat_w``). The world body's geoms are static: a height field becomes one mesh in
the world frame, a plane a grid (``Plane``).

Primitives come from trimesh (a dependency of viser): boxes, spheres, ellipsoids,
capsules and cylinders in MuJoCo's sizes (half-lengths, radii); meshes from the model's
own vertices and faces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

VISIBLE_GROUPS = (0, 1, 2)  # the groups mujoco's viewer shows by default
PLANE_SIZE = 40.0  # m: the side drawn of a plane MuJoCo takes as infinite (size 0)
MAX_HFIELD_VERTICES = 250_000  # a finer field is drawn at every k-th sample (a page has to take it)


@dataclass
class BodyMesh:
    """The geoms of one colour of one body, merged, in the body's frame."""

    body: int
    vertices: np.ndarray  # [V, 3] float32
    faces: np.ndarray  # [F, 3] uint32
    rgb: tuple[int, int, int]
    opacity: float


@dataclass
class Plane:
    """A plane of the world body: a grid of ``size`` x ``size`` m at ``pos`` turned by ``quat``."""

    pos: np.ndarray  # [3]
    quat: np.ndarray  # [4] (w, x, y, z)
    size: tuple[float, float]
    rgb: tuple[int, int, int]


def geom_rgba(mjm: mujoco.MjModel, geom: int) -> np.ndarray:
    """The colour MuJoCo draws a geom in: its material's, where it has one."""
    mat = int(mjm.geom_matid[geom])
    return np.array(mjm.mat_rgba[mat] if mat >= 0 else mjm.geom_rgba[geom], dtype=np.float64)


def drawn(mjm: mujoco.MjModel, geom: int) -> bool:
    if int(mjm.geom_type[geom]) == mujoco.mjtGeom.mjGEOM_HFIELD:
        return True
    return int(mjm.geom_group[geom]) in VISIBLE_GROUPS and geom_rgba(mjm, geom)[3] > 0


def primitive(mjm: mujoco.MjModel, geom: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices [V, 3], faces [F, 3]) of a geom in its own frame; None for planes, height fields
    and types not drawn."""
    import trimesh

    kind, size = int(mjm.geom_type[geom]), np.asarray(mjm.geom_size[geom], dtype=np.float64)
    g = mujoco.mjtGeom
    if kind == g.mjGEOM_BOX:
        m = trimesh.creation.box(extents=2 * size)
    elif kind == g.mjGEOM_SPHERE:
        m = trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    elif kind == g.mjGEOM_ELLIPSOID:
        m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        m.vertices = m.vertices * size
    elif kind == g.mjGEOM_CAPSULE:  # radius, half-length of the cylinder between the caps
        m = trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=[16, 16])
    elif kind == g.mjGEOM_CYLINDER:  # radius, half-height
        m = trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=24)
    elif kind == g.mjGEOM_MESH:
        mesh = int(mjm.geom_dataid[geom])
        v0, nv = int(mjm.mesh_vertadr[mesh]), int(mjm.mesh_vertnum[mesh])
        f0, nf = int(mjm.mesh_faceadr[mesh]), int(mjm.mesh_facenum[mesh])
        return np.array(mjm.mesh_vert[v0:v0 + nv], dtype=np.float32), np.array(mjm.mesh_face[f0:f0 + nf],
                                                                                 dtype=np.uint32)
    else:
        return None
    return np.asarray(m.vertices, dtype=np.float32), np.asarray(m.faces, dtype=np.uint32)


def rotate(quat: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors ``v`` [..., 3] turned by the unit quaternion ``quat`` (w, x, y, z)."""
    w, u = float(quat[0]), np.asarray(quat[1:], dtype=np.float64)
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def body_meshes(mjm: mujoco.MjModel) -> list[BodyMesh]:
    """The drawn geoms of every moving body (not the world body), merged by body and colour."""
    groups: dict[tuple[int, tuple], tuple[list, list, int]] = {}
    for geom in range(mjm.ngeom):
        body = int(mjm.geom_bodyid[geom])
        if body == 0 or not drawn(mjm, geom):
            continue
        shape = primitive(mjm, geom)
        if shape is None:
            continue
        vertices, faces = shape
        vertices = rotate(mjm.geom_quat[geom], vertices.astype(np.float64)) + mjm.geom_pos[geom]
        rgba = geom_rgba(mjm, geom)
        key = (body, tuple(np.round(rgba, 3)))
        verts, tris, count = groups.setdefault(key, ([], [], 0))
        verts.append(vertices)
        tris.append(faces + count)
        groups[key] = (verts, tris, count + len(vertices))
    meshes = []
    for (body, rgba), (verts, tris, _) in groups.items():
        meshes.append(BodyMesh(body, np.concatenate(verts).astype(np.float32), np.concatenate(tris).astype(np.uint32),
                               _rgb(rgba), float(rgba[3])))
    return meshes


def hfield_mesh(mjm: mujoco.MjModel, geom: int, max_vertices: int = MAX_HFIELD_VERTICES
                ) -> tuple[np.ndarray, np.ndarray]:
    """The top surface of a height-field geom in the world frame (a static geom's pose):
    (vertices [V, 3], faces [F, 3]), every k-th sample where the field has more than
    ``max_vertices``. MuJoCo's field: ``nrow`` samples along y, ``ncol`` along x over
    [-size_x, size_x] x [-size_y, size_y], heights ``data x size_z`` (data in [0, 1])."""
    field = int(mjm.geom_dataid[geom])
    nrow, ncol = int(mjm.hfield_nrow[field]), int(mjm.hfield_ncol[field])
    sx, sy, sz, _ = (float(v) for v in mjm.hfield_size[field])
    adr = int(mjm.hfield_adr[field])
    heights = np.asarray(mjm.hfield_data[adr:adr + nrow * ncol], dtype=np.float64).reshape(nrow, ncol) * sz
    stride = max(1, math.ceil(math.sqrt(nrow * ncol / max_vertices)))
    rows = _samples(nrow, stride)
    cols = _samples(ncol, stride)
    y = -sy + 2 * sy * rows / (nrow - 1)
    x = -sx + 2 * sx * cols / (ncol - 1)
    gx, gy = np.meshgrid(x, y)
    local = np.stack((gx, gy, heights[np.ix_(rows, cols)]), -1).reshape(-1, 3)
    world = rotate(mjm.geom_quat[geom], local) + mjm.geom_pos[geom]
    r, c = len(rows), len(cols)
    index = np.arange(r * c).reshape(r, c)
    a, b, d, e = index[:-1, :-1], index[:-1, 1:], index[1:, :-1], index[1:, 1:]
    faces = np.concatenate((np.stack((a, b, e), -1).reshape(-1, 3), np.stack((a, e, d), -1).reshape(-1, 3)))
    return world.astype(np.float32), faces.astype(np.uint32)


def _samples(count: int, stride: int) -> np.ndarray:
    """Every ``stride``-th of ``count`` sample indices, the last one always among them (the field's edge)."""
    index = np.arange(0, count, stride)
    return index if index[-1] == count - 1 else np.append(index, count - 1)


def static_shapes(mjm: mujoco.MjModel) -> tuple[list[tuple[np.ndarray, np.ndarray, tuple, float]], list[Plane]]:
    """The world body's drawn geoms in the world frame: meshes (vertices, faces, rgb, opacity),
    height fields among them, and planes."""
    meshes, planes = [], []
    for geom in range(mjm.ngeom):
        if int(mjm.geom_bodyid[geom]) != 0 or not drawn(mjm, geom):
            continue
        kind, rgba = int(mjm.geom_type[geom]), geom_rgba(mjm, geom)
        if kind == mujoco.mjtGeom.mjGEOM_PLANE:
            size = tuple(2 * float(s) if s > 0 else PLANE_SIZE for s in mjm.geom_size[geom][:2])
            planes.append(Plane(np.array(mjm.geom_pos[geom]), np.array(mjm.geom_quat[geom]), size, _rgb(rgba)))
            continue
        if kind == mujoco.mjtGeom.mjGEOM_HFIELD:
            vertices, faces = hfield_mesh(mjm, geom)
            meshes.append((vertices, faces, _rgb(rgba), float(rgba[3])))
            continue
        shape = primitive(mjm, geom)
        if shape is not None:
            vertices = rotate(mjm.geom_quat[geom], shape[0].astype(np.float64)) + mjm.geom_pos[geom]
            meshes.append((vertices.astype(np.float32), shape[1], _rgb(rgba), float(rgba[3])))
    return meshes, planes


def has_height_field(mjm: mujoco.MjModel) -> bool:
    return bool(np.any(mjm.geom_type == mujoco.mjtGeom.mjGEOM_HFIELD))


def _rgb(rgba) -> tuple[int, int, int]:
    return tuple(int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgba[:3])
