"""Batched MuJoCo Warp simulation of N worlds of one MJCF model.

The task reads and writes the simulation only through zero-copy torch views
(``Sim.qpos``, ``Sim.ctrl``, ...): writes land in the Warp arrays in place.
The ``decimation`` physics sub-steps of one control step are captured once
and replayed (a CUDA graph on a GPU, Warp's recorded launches on the CPU); on
a GPU torch and Warp share one stream, so nothing in a step waits on the host.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import mujoco
import mujoco_warp as mjw
import numpy as np
import torch
import warp as wp

from lap_warp.config import at_least, check_values, positive
from lap_warp.errors import LapWarpError
from lap_warp.sim.capacity import check_memory, contact_bound
from lap_warp.sim.per_world import DERIVED_CONSTANTS, INERTIAL_FIELDS, batch_per_world
from lap_warp.sim.scene import read_model
from lap_warp.sim.warp_runtime import init_warp

# Overflow bits that mean a capacity set at start-up was too small. mujoco_warp
# sets the constraint bits in the world that overflowed (its rows are per world),
# the contact bits in every world (contacts come from one pool shared by all).
_CAPACITY_BITS = {
    int(mjw.OverflowType.NEFC): "constraint rows per world (sim.njmax)",
    int(mjw.OverflowType.NJMAX_NNZ): "constraint Jacobian non-zeros (sim.njmax)",
    int(mjw.OverflowType.BROADPHASE): "contact candidates (sim.nconmax)",
    int(mjw.OverflowType.NARROWPHASE): "contacts (sim.nconmax)",
}
WORLD_CAPACITY_BITS = int(mjw.OverflowType.NEFC) | int(mjw.OverflowType.NJMAX_NNZ)
POOL_CAPACITY_BITS = int(mjw.OverflowType.BROADPHASE) | int(mjw.OverflowType.NARROWPHASE)
# The solver stopped at sim.iterations / sim.ls_iterations before converging (not an error).
SOLVER_LIMIT_BITS = int(mjw.OverflowType.ITERATIONS) | int(mjw.OverflowType.LS_ITERATIONS)
# More of a height field's prisms touched one geom than a pair collects (mjMAXCONPAIR): the
# pair still keeps four contacts, from the prisms it did collect (not an error; a field too
# fine for its geoms, the terrain's horizontal_scale, shows here).
HFIELD_LIMIT_BIT = int(mjw.OverflowType.HFIELD)


@dataclass
class SimCfg:
    """Physics settings; the model file gives the rest."""

    timestep: float = 0.002  # physics sub-step (s)
    decimation: int = 5  # sub-steps per control step: 0.002 x 5 = 100 Hz control
    cone: Literal["elliptic", "pyramidal"] = "elliptic"
    impratio: float = 100.0
    # Five solver iterations and ten line-search ones: on a GPU every world waits for the slowest
    # world's solver, and these cost 25 % less physics time than 10 / 20 with learning inside the
    # seed spread (docs/benchmarks.md). A step then stops short of convergence (qpos about 1e-3
    # from classic MuJoCo's after one step); iterations=10 ls_iterations=20 converge.
    iterations: int = 5  # solver iterations
    ls_iterations: int = 10  # line-search iterations
    tolerance: float = 1e-8  # solver convergence tolerance (MuJoCo's default)
    nconmax: int | None = None  # contacts per world; None: sized from the model
    njmax: int | None = None  # constraint rows per world; None: sized from the model
    capacity_headroom: float = 1.25  # factor on the sizes derived from the model
    # Capture the sub-steps once and replay them: a CUDA graph on a GPU, Warp's recorded
    # launch stream on the CPU (both replace Python-side launches, kernel by kernel).
    cuda_graph: bool = True
    # Also the kinematics passes outside the sub-steps (a reset's, the hinged bodies' refresh),
    # each one graph: on the host they are launched kernel by kernel otherwise.
    graph_passes: bool = True
    # What a reset recomputes for the worlds it sets. "kinematics": body poses (cheap;
    # contact-dependent quantities such as touch sensors refresh at the next physics
    # step). "full": a whole forward pass, which costs about one more physics sub-step
    # per control step, since at thousands of worlds some world resets at nearly every step.
    reset_refresh: Literal["kinematics", "full"] = "kinematics"


# What each SimCfg value may be (checked by Sim and, before anything is built, by the front ends).
SIM_RULES = {
    "timestep": positive(),
    "decimation": at_least(1),
    "impratio": positive(),
    "iterations": at_least(1),
    "ls_iterations": at_least(1),
    "tolerance": at_least(0.0),
    "nconmax": at_least(1),  # None (sized from the model) passes
    "njmax": at_least(1),
    "capacity_headroom": at_least(1.0),
}


def check_sim_cfg(cfg: SimCfg, prefix: str = "sim.") -> None:
    check_values(cfg, SIM_RULES, prefix)


def motor_torque_limits(mjm: mujoco.MjModel, ids: list[int]) -> list[float]:
    """The largest joint torque (N m) each actuator can apply: its force range
    where limited (a PD servo's), else gear x its ctrl limit (a motor's), else inf."""
    limits = []
    for a in ids:
        gear = abs(float(mjm.actuator_gear[a, 0]))
        if mjm.actuator_forcelimited[a]:
            limits.append(gear * float(abs(mjm.actuator_forcerange[a]).max()))
        elif mjm.actuator_ctrllimited[a] and mjm.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE:
            limits.append(gear * float(abs(mjm.actuator_ctrlrange[a]).max()))
        else:
            limits.append(float("inf"))
    return limits


@wp.kernel
def _mean_force(force: wp.array2d(dtype=float), mean: wp.array2d(dtype=float), weight: float, first: int):
    world, actuator = wp.tid()
    part = weight * force[world, actuator]
    if first:
        mean[world, actuator] = part
    else:
        mean[world, actuator] = mean[world, actuator] + part


class Replay:
    """``fn`` (Warp launches only) captured at the first call and replayed:
    a CUDA graph on a CUDA device, Warp's recorded launch stream on the CPU.
    One replay replaces dozens of Python-side kernel launches; with
    ``graphed`` False ``fn`` runs as it is."""

    def __init__(self, device, fn, graphed: bool):
        self.device, self.fn = device, fn
        self.graphed = graphed
        self.graph = None

    def __call__(self) -> None:
        with wp.ScopedDevice(self.device):
            if not self.graphed:
                self.fn()
                return
            if self.graph is None:
                try:
                    with wp.ScopedCapture() as capture:
                        self.fn()
                except Exception as err:  # a pass that cannot be captured still runs, eagerly
                    self.graphed = False
                    print(f"[sim] graph capture of {getattr(self.fn, '__name__', self.fn)} failed "
                          f"({type(err).__name__}: {err}); running it eagerly", file=sys.stderr)
                    self.fn()
                    return
                self.graph = capture.graph
            wp.capture_launch(self.graph)


class WarpPhysics:
    """The default backend: ``decimation`` MuJoCo Warp steps, replayed as one
    graph (captured at the first call). With
    ``Sim.track_force`` a small kernel after each sub-step averages the
    actuator forces over the control step, inside the same graph."""

    def __init__(self, sim: Sim):
        self.sim = sim
        self.step = Replay(sim.wp_device, self._substeps, sim.cfg.cuda_graph)

    def _substeps(self) -> None:
        sim = self.sim
        n = sim.cfg.decimation
        for i in range(n):
            mjw.step(sim.model, sim.data)
            if sim.track_force:
                wp.launch(_mean_force, dim=(sim.num_worlds, sim.mjm.nu),
                          inputs=[sim.data.actuator_force, sim.force_mean_wp, 1.0 / n, int(i == 0)])


class Sim:
    """N worlds of one model on one Warp device.

    Attributes (torch views of the Warp data, shapes with N = num_worlds):
      qpos [N, nq], qvel [N, nv], ctrl [N, nu], act [N, na], qacc_warmstart [N, nv],
      xpos_w [N, nbody, 3], xquat_w [N, nbody, 4] (w, x, y, z),
      cvel [N, nbody, 6] (com-based, rot:lin), subtree_com [N, nbody, 3], sensordata [N, nsensordata],
      qfrc_actuator [N, nv], actuator_force [N, nu] (of the last sub-step), time [N].
    """

    def __init__(
        self,
        model: str | Path | mujoco.MjModel,
        num_worlds: int,
        device: str,
        cfg: SimCfg | None = None,
        per_world_friction: bool = False,
        track_force: bool = False,
    ):
        self.cfg = cfg = cfg or SimCfg()
        if num_worlds < 1:
            raise LapWarpError(f"num_worlds must be >= 1, got {num_worlds}")
        check_sim_cfg(cfg)
        init_warp()
        self.mjm = self.load(model)
        self._apply_options(self.mjm, cfg)
        self.num_worlds = num_worlds
        self.device = device
        self.wp_device = wp.get_device(device)
        self.torch_device = torch.device(device)

        bound_con, bound_rows = contact_bound(self.mjm)
        self.nconmax = cfg.nconmax or max(8, int(np.ceil(bound_con * cfg.capacity_headroom)))
        self.njmax = cfg.njmax or max(16, int(np.ceil(bound_rows * cfg.capacity_headroom)))
        check_memory(self.mjm, num_worlds, self.nconmax, self.njmax, device)

        with wp.ScopedDevice(self.wp_device):
            # Fields given one value per world (domain randomisation) are batched by world.
            batch = {"geom_friction": num_worlds} if per_world_friction else None
            self.model = mjw.put_model(self.mjm, batch_sizes=batch)
            self.geom_friction = wp.to_torch(self.model.geom_friction)  # [1 or N, ngeom, 3]
            # Overflows are reported by check_capacity with the setting to raise, not printed by kernels.
            self.model.opt.warn_overflow = 0
            self.data = mjw.make_data(self.mjm, nworld=num_worlds, nconmax=self.nconmax, njmax=self.njmax)
            self._make_views()
        # The actuator forces averaged over each control step's sub-steps (``force_mean``
        # [N, nu], actuation space: times the gear it is the joint torque), where a
        # force changes within the step (a PD law at the physics rate).
        self.track_force = track_force
        with wp.ScopedDevice(self.wp_device):
            self.force_mean_wp = wp.zeros((num_worlds, max(self.mjm.nu, 1)), dtype=float)
        self.force_mean = wp.to_torch(self.force_mean_wp)[:, : self.mjm.nu]
        self.physics = WarpPhysics(self)  # the backend one control step runs on (``use_physics``)
        # Counts the changes of state (a step, a reset, a kinematics or forward pass), on the host:
        # what is derived from the state once per state (a heading command's yaw rate) is keyed on it.
        self.state_epoch = 0
        self._per_world_views: dict[str, torch.Tensor] = {}
        self._make_passes()
        # Default state of every world: the model's first keyframe, or qpos0.
        mjd = mujoco.MjData(self.mjm)
        if self.mjm.nkey > 0:
            mujoco.mj_resetDataKeyframe(self.mjm, mjd, 0)
        self.default_qpos = torch.tensor(mjd.qpos, dtype=torch.float32, device=self.torch_device)
        self.default_qvel = torch.zeros(self.mjm.nv, dtype=torch.float32, device=self.torch_device)

    # ----------------------------------------------------------------- set-up
    @staticmethod
    def load(model) -> mujoco.MjModel:
        """An MjModel from a model file (or the model itself), with one-line errors."""
        if isinstance(model, mujoco.MjModel):
            return model
        return read_model(model, mujoco.MjModel.from_xml_path)

    @staticmethod
    def _apply_options(mjm: mujoco.MjModel, cfg: SimCfg) -> None:
        mjm.opt.timestep = cfg.timestep
        mjm.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if cfg.cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
        mjm.opt.impratio = cfg.impratio
        mjm.opt.iterations = cfg.iterations
        mjm.opt.ls_iterations = cfg.ls_iterations
        mjm.opt.tolerance = cfg.tolerance

    def _make_views(self) -> None:
        d = self.data
        t = wp.to_torch
        self.qpos = t(d.qpos)
        self.qvel = t(d.qvel)
        self.ctrl = t(d.ctrl)
        self.act = t(d.act)
        self.qacc_warmstart = t(d.qacc_warmstart)
        self.xpos_w = t(d.xpos)
        self.xquat_w = t(d.xquat)
        self.cvel = t(d.cvel)
        self.subtree_com = t(d.subtree_com)
        self.sensordata = t(d.sensordata)
        self.qfrc_actuator = t(d.qfrc_actuator)
        self.actuator_force = t(d.actuator_force)
        self.time = t(d.time)
        self.nefc = t(d.nefc)
        self.nacon = t(d.nacon)
        self.overflow = t(d.overflow)
        self.solver_niter = t(d.solver_niter)  # [N] solver iterations of the last sub-step

    # ------------------------------------------------------------------ names
    def body_id(self, name: str) -> int:
        return self._id(mujoco.mjtObj.mjOBJ_BODY, name, "body")

    def sensor_slice(self, name: str) -> slice:
        i = self._id(mujoco.mjtObj.mjOBJ_SENSOR, name, "sensor")
        adr = int(self.mjm.sensor_adr[i])
        return slice(adr, adr + int(self.mjm.sensor_dim[i]))

    def joint_qpos_ids(self, names) -> list[int]:
        return [int(self.mjm.jnt_qposadr[self._id(mujoco.mjtObj.mjOBJ_JOINT, n, "joint")]) for n in names]

    def joint_dof_ids(self, names) -> list[int]:
        return [int(self.mjm.jnt_dofadr[self._id(mujoco.mjtObj.mjOBJ_JOINT, n, "joint")]) for n in names]

    def names(self, obj: mujoco.mjtObj, count: int) -> list[str]:
        return [mujoco.mj_id2name(self.mjm, obj, i) for i in range(count)]

    def _id(self, obj, name: str, kind: str) -> int:
        i = mujoco.mj_name2id(self.mjm, obj, name)
        if i < 0:
            raise LapWarpError(f"model has no {kind} named '{name}'")
        return i

    # ---------------------------------------------------------------- physics
    def step(self) -> None:
        """One control step: ``decimation`` physics sub-steps with the current ctrl."""
        self.physics.step()
        self.state_epoch += 1

    def use_physics(self, physics) -> object:
        """Run the control steps on ``physics`` (anything with ``step()``: classic
        MuJoCo for sim-to-sim, a timer around the Warp backend); returns the one
        it replaces."""
        previous, self.physics = self.physics, physics
        return previous

    def forward(self) -> None:
        """Recompute every derived quantity from qpos / qvel (all worlds; a
        world whose state did not change gets the same values again)."""
        self._forward()
        self.state_epoch += 1

    def kinematics(self) -> None:
        """Recompute body poses from qpos (all worlds): no collision, no solver."""
        self._kinematics()
        self.state_epoch += 1

    def refresh_bodies(self) -> None:
        """Recompute body poses and velocities (xpos, xquat, subtree_com, cvel)
        from qpos / qvel (all worlds): after a step they hold the state the last
        sub-step started from. No collision, no solver."""
        self._refresh_bodies()
        self.state_epoch += 1

    def _make_passes(self) -> None:
        m, d, graphed = self.model, self.data, self.cfg.graph_passes and self.cfg.cuda_graph

        def forward():
            mjw.forward(m, d)

        def kinematics():
            mjw.fwd_kinematics(m, d)

        def refresh_bodies():
            mjw.kinematics(m, d)
            mjw.com_pos(m, d)
            mjw.com_vel(m, d)

        def set_const():  # the constants that depend on the bodies' inertia (no qpos0 change: no KIN0)
            mjw.set_const(self.model, d, groups=mjw.SetConstGroup.FIXED | mjw.SetConstGroup.INERT0)
        self._forward = Replay(self.wp_device, forward, graphed)
        self._kinematics = Replay(self.wp_device, kinematics, graphed)
        self._refresh_bodies = Replay(self.wp_device, refresh_bodies, graphed)
        self._set_const = Replay(self.wp_device, set_const, graphed)
        self._replays = (self.physics.step, self._forward, self._kinematics, self._refresh_bodies, self._set_const)

    def reset(self, mask: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        """Set the worlds where ``mask`` [N] is true to (qpos [N, nq], qvel [N, nv]).

        Controls, actuator states, warm starts and time of those worlds are
        cleared; the other worlds are left as they are. Runs on the device
        (no host sync), then ``sim.reset_refresh`` says what is recomputed:
        body poses, or every derived quantity (a forward pass).
        """
        m = mask.view(-1, 1)
        self.qpos.copy_(torch.where(m, qpos, self.qpos))
        self.qvel.copy_(torch.where(m, qvel, self.qvel))
        self.ctrl.masked_fill_(m, 0.0)
        self.qacc_warmstart.masked_fill_(m, 0.0)
        if self.act.shape[1]:
            self.act.masked_fill_(m, 0.0)
        self.time.masked_fill_(mask, 0.0)
        self.state_epoch += 1
        # A world's overflow flags describe it since its reset; a pool overflow stays for check_capacity.
        self.overflow.copy_(torch.where(mask, self.overflow & POOL_CAPACITY_BITS, self.overflow))
        if self.cfg.reset_refresh == "full":
            self.forward()
        else:
            self.kinematics()

    def set_geom_friction(self, geom_ids: torch.Tensor, sliding: torch.Tensor) -> None:
        """Per-world sliding friction [N, len(geom_ids)] of the given geoms (ids a
        tensor on the device, in a step; needs ``per_world_friction=True``)."""
        if self.geom_friction.shape[0] != self.num_worlds:
            raise LapWarpError("friction randomisation needs the simulation built with per_world_friction=True")
        self.geom_friction[:, geom_ids, 0] = sliding

    def per_world(self, name: str) -> torch.Tensor:
        """A torch view [N, ...] of model field ``name`` (``body_mass``, ``actuator_gainprm``, ...) with
        one value per world, which writes into the model. The field gets its world dimension at the
        first call (an inertial field brings the constants ``recompute_constants`` derives); the
        passes captured before it are captured again at their next call, since a captured pass
        keeps the arrays it was captured with."""
        if name not in self._per_world_views:
            names = (name, *DERIVED_CONSTANTS) if name in INERTIAL_FIELDS else (name,)
            before = [getattr(self.model, n) for n in names]
            for n in names:
                batch_per_world(self.model, n, self.num_worlds)
            if any(getattr(self.model, n) is not old for n, old in zip(names, before)):
                for replay in self._replays:
                    replay.graph = None
            self._per_world_views[name] = wp.to_torch(getattr(self.model, name))
            if name == "geom_friction":
                self.geom_friction = self._per_world_views[name]
        return self._per_world_views[name]

    @property
    def per_world_fields(self) -> dict[str, torch.Tensor]:
        """The model fields given one value per world so far (``per_world``), by name: their views."""
        return dict(self._per_world_views)

    def recompute_constants(self) -> None:
        """After body masses, centres of mass or inertias change: MuJoCo Warp's ``set_const`` for the
        constants derived from them (subtree masses, inverse weights in qpos0, actuator_acc0), in
        every world; one replayed pass on the device. It evaluates the model at qpos0 and then
        recomputes the bodies' poses and the mass matrix at the current state."""
        self._set_const()

    # ---------------------------------------------------------------- checks
    def world_overflow(self) -> torch.Tensor:
        """[N] bool: the world ran out of constraint rows (sim.njmax) since its
        reset, so its last steps dropped constraints (on the device, no sync)."""
        return (self.overflow & WORLD_CAPACITY_BITS) != 0

    def check_capacity(self, worlds: bool = True) -> None:
        """Raise if the contact pool overflowed, or (``worlds``) any world its
        constraint rows, since start-up or that world's reset (reads one small
        array from the device). A task that resets the worlds of
        ``world_overflow`` passes ``worlds=False``."""
        flags = int(np.bitwise_or.reduce(self.overflow.cpu().numpy())) if self.num_worlds else 0
        flags &= POOL_CAPACITY_BITS | (WORLD_CAPACITY_BITS if worlds else 0)
        hit = [what for bit, what in _CAPACITY_BITS.items() if flags & bit]
        if hit:
            raise LapWarpError(
                "simulation capacity exceeded: "
                + "; ".join(hit)
                + f". Current sim.nconmax={self.nconmax}, sim.njmax={self.njmax} per world: raise them, "
                "e.g. --set sim.njmax=<larger> sim.nconmax=<larger>"
            )

    def stats(self) -> dict:
        """Contacts and constraint rows now, against the capacities (host sync)."""
        nefc = self.nefc.float()
        return {
            # Worlds whose solver hit its iteration limits since their reset.
            "solver_limit_share": float(((self.overflow & SOLVER_LIMIT_BITS) != 0).float().mean().item()),
            # On a GPU the solver loop runs until the last world converges: the max sets the cost.
            "solver_iterations_mean": float(self.solver_niter.float().mean().item()),
            "solver_iterations_max": int(self.solver_niter.max().item()),
            "hfield_limit_share": float(((self.overflow & HFIELD_LIMIT_BIT) != 0).float().mean().item()),
            "contacts_per_world": float(self.nacon[0].item()) / self.num_worlds,
            "nconmax": self.nconmax,
            "rows_per_world_mean": float(nefc.mean().item()),
            "rows_per_world_max": int(nefc.max().item()),
            "njmax": self.njmax,
        }

    def config(self) -> dict:
        return dataclasses.asdict(self.cfg) | {"nconmax": self.nconmax, "njmax": self.njmax}
