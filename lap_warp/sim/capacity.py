"""The sizes one world of a model needs: upper bounds on its contacts and
constraint rows (the capacities ``Sim`` allocates when the config leaves them
to the model), and its physics data's memory against what the device has."""

from __future__ import annotations

import os

import mujoco
import numpy as np
import torch

from lap_warp.errors import LapWarpError

# Most contacts one geom of each type makes with a plane (generous: mujoco's
# plane-box and plane-cylinder routines return at most 4 each).
_PLANE_CONTACTS = {
    mujoco.mjtGeom.mjGEOM_SPHERE: 1,
    mujoco.mjtGeom.mjGEOM_ELLIPSOID: 1,
    mujoco.mjtGeom.mjGEOM_CAPSULE: 2,
    mujoco.mjtGeom.mjGEOM_CYLINDER: 4,
    mujoco.mjtGeom.mjGEOM_BOX: 4,
}
# Most contacts between two geoms that are not planes: one where a sphere takes
# part, two between capsules, eight where a box or anything else does (box-box).
_ROUND = (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_ELLIPSOID)


# MuJoCo Warp keeps at most four contacts of a height-field pair (the deepest prism's and
# three spread round it), whatever the number of the field's prisms that touch the geom.
_HFIELD_CONTACTS = 4


def _pair_contacts(type1: int, type2: int) -> int:
    if mujoco.mjtGeom.mjGEOM_HFIELD in (type1, type2):
        return _HFIELD_CONTACTS
    if type1 in _ROUND or type2 in _ROUND:
        return 1
    if type1 == type2 == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return 2
    return 8


def world_bytes(mjm: mujoco.MjModel, nconmax: int, njmax: int) -> int:
    """An upper estimate of MuJoCo Warp's data for one world, in bytes: what
    ``make_data`` allocates per world, counted from the sizes. It counts the
    constraint rows (the dense Jacobian, njmax x nv, and some 24 values a row),
    the contacts (some 64 values each), the mass matrix and its factors (8 x nv^2),
    and per body, geom, dof, coordinate, actuator and sensor value the arrays
    that hold them, with padding; 4 bytes a value. Measured on the A1 and the H1,
    it is about 1.5 times what make_data takes (tests/test_config_values.py). It
    leaves out the task's own torch buffers and the learner's storage, a few
    kilobytes a world."""
    values = ((njmax + 16) * (mjm.nv + 4 + 24) + nconmax * 64 + 8 * mjm.nv * mjm.nv + 100 * mjm.nbody
              + 40 * mjm.ngeom + 48 * mjm.nv + 8 * mjm.nq + 16 * mjm.nu + 2 * mjm.nsensordata + 2048)
    return 4 * values


def free_memory(device: str) -> tuple[int, str]:
    """(bytes free, where): the GPU's free memory on CUDA, the RAM available on the CPU."""
    if device.startswith("cuda"):
        free, _ = torch.cuda.mem_get_info(torch.device(device))
        return int(free), f"free on {device}"
    try:
        with open("/proc/meminfo") as f:
            info = dict(line.split(":", 1) for line in f)
        return int(info["MemAvailable"].split()[0]) * 1024, "of RAM available"
    except (OSError, KeyError, ValueError):
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"), "of RAM free"


def check_memory(mjm: mujoco.MjModel, num_worlds: int, nconmax: int, njmax: int, device: str) -> None:
    """Refuse, in one line, worlds whose physics data would not fit the device's memory."""
    per_world = world_bytes(mjm, nconmax, njmax)
    need = num_worlds * per_world
    free, where = free_memory(device)
    if need > free:
        raise LapWarpError(
            f"{num_worlds} worlds need about {need / 2**30:.1f} GiB of physics data ({per_world / 1024:.0f} KiB "
            f"a world: {nconmax} contacts, {njmax} constraint rows, {mjm.nv} dofs), more than the "
            f"{free / 2**30:.1f} GiB {where}: use fewer worlds (--num_envs, env.num_envs, eval.num_envs)"
        )


def contact_bound(mjm: mujoco.MjModel) -> tuple[int, int]:
    """Upper bounds (contacts, constraint rows) per world: every pair of geoms
    that may collide touching at once, against the floor and each other (the
    pairs MuJoCo's filters let through: contype / conaffinity, not on one
    body, not parent and child, not excluded; plus the explicit pairs)."""
    elliptic = mjm.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    filter_parent = not mjm.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT
    weld, parent = mjm.body_weldid, mjm.body_parentid
    excluded = {frozenset((int(a), int(b))) for a, b in zip(mjm.exclude_signature >> 16,
                                                            mjm.exclude_signature & 0xFFFF)}

    def rows(condim: int) -> int:
        return condim if elliptic or condim == 1 else 2 * (condim - 1)

    def pair_condim(g1: int, g2: int) -> int:
        if mjm.geom_priority[g1] == mjm.geom_priority[g2]:
            return max(int(mjm.geom_condim[g1]), int(mjm.geom_condim[g2]))
        return int(mjm.geom_condim[g1] if mjm.geom_priority[g1] > mjm.geom_priority[g2] else mjm.geom_condim[g2])

    ncon = nrows = 0
    for g1 in range(mjm.ngeom):
        for g2 in range(g1 + 1, mjm.ngeom):
            b1, b2 = int(weld[mjm.geom_bodyid[g1]]), int(weld[mjm.geom_bodyid[g2]])
            if b1 == b2:
                continue
            if filter_parent and b1 != 0 and b2 != 0 and (weld[parent[b1]] == b2 or weld[parent[b2]] == b1):
                continue
            if frozenset((int(mjm.geom_bodyid[g1]), int(mjm.geom_bodyid[g2]))) in excluded:
                continue
            if not ((mjm.geom_contype[g1] & mjm.geom_conaffinity[g2]) or (mjm.geom_contype[g2] & mjm.geom_conaffinity[g1])):
                continue
            t1, t2 = int(mjm.geom_type[g1]), int(mjm.geom_type[g2])
            if mujoco.mjtGeom.mjGEOM_PLANE in (t1, t2):
                other = t2 if t1 == mujoco.mjtGeom.mjGEOM_PLANE else t1
                n = 0 if other == mujoco.mjtGeom.mjGEOM_PLANE else _PLANE_CONTACTS.get(other, 8)
            else:
                n = _pair_contacts(t1, t2)
            ncon += n
            nrows += n * rows(pair_condim(g1, g2))
    for k in range(mjm.npair):  # explicit pairs, whatever the filters say
        n = _pair_contacts(int(mjm.geom_type[mjm.pair_geom1[k]]), int(mjm.geom_type[mjm.pair_geom2[k]]))
        ncon += n
        nrows += n * rows(int(mjm.pair_dim[k]))
    # Non-contact rows: dof friction loss, joint limits (one side at a time), equalities.
    nrows += int(np.count_nonzero(mjm.dof_frictionloss > 0))
    nrows += int(np.count_nonzero(mjm.jnt_limited))
    nrows += 6 * mjm.neq
    return ncon, nrows
