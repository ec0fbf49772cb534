"""Sim-to-sim: the exported policy driving classic MuJoCo (the C engine, CPU, float64).

Nothing of the task is rewritten for classic MuJoCo. A task instance with a
few worlds keeps doing everything it does in training (observations, phase,
commands, reward terms, terminations, resets and their statistics); only its
physics step is handed to ``ClassicPhysics``, which steps one ``mujoco.MjData``
per world and writes the resulting state into the task's state views. The
task's own Warp model then only evaluates resets (a forward pass).

Classic MuJoCo is the reference here, so it runs a converged solver: MuJoCo's
own defaults (``mujoco.MjOption()``: 100 iterations, 50 line-search ones,
tolerance 1e-8) unless a setting is given. The training solver stops short
of convergence, and the C engine's unconverged answer is not Warp's: at
5 / 10 iterations a policy that walks in Warp falls in classic MuJoCo.

Per control step (``LeggedTask.step`` with the classic physics):
  1. the exported network maps the "policy" observation to the command and the
     raw action; the task takes the raw action as the policy's (``last_action``
     and the action rate read it) and the command as its action term's output
     (an export without the raw action: the command stands for both);
  2. the command goes through the task's events (latency, motor strength) to ``ctrl``,
     in the task's own code, so the classic worlds get the same delayed, scaled command;
  3. each world's model takes its Warp world's randomised fields (``Sim.per_world_fields``:
     friction, base mass and centre of mass, PD gains), with ``mj_setConst`` after a mass or
     COM change; each world where an episode starts takes the task's start state, and any
     other world the velocity change an event made since the last step (a push);
     ``decimation`` calls of ``mujoco.mj_step`` with that ``ctrl``;
  4. qpos, qvel, time and the derived quantities the task may read
     (xpos, xquat, cvel, subtree_com, sensordata, qfrc_actuator) go back to the
     task, and the contacts' geom pairs into Warp's contact pool (what the
     contact terms read: ``undesired_contacts``, ``body_contact``); where it
     refreshes body kinematics (hinged bases), classic MuJoCo computes them.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import torch

from lap_warp.errors import LapWarpError
from lap_warp.mdp.actions import ActionTerm
from lap_warp.output.rollout import OBS_GROUP, run_rollout
from lap_warp.sim.per_world import INERTIAL_FIELDS

# Task state views that mirror classic MjData fields of the same meaning.
_DERIVED = (("xpos_w", "xpos"), ("xquat_w", "xquat"), ("cvel", "cvel"), ("subtree_com", "subtree_com"),
            ("sensordata", "sensordata"), ("qfrc_actuator", "qfrc_actuator"))


def reference_solver(iterations: int | None = None, ls_iterations: int | None = None) -> dict:
    """The classic engine's solver: MuJoCo's defaults where not given."""
    default = mujoco.MjOption()
    solver = {
        "iterations": default.iterations if iterations is None else iterations,
        "ls_iterations": default.ls_iterations if ls_iterations is None else ls_iterations,
        "tolerance": float(default.tolerance),
    }
    for name in ("iterations", "ls_iterations"):
        if solver[name] < 1:
            raise LapWarpError(f"--mujoco_{name} must be >= 1, got {solver[name]}")
    return solver


def solver_settings(mjm: mujoco.MjModel) -> dict:
    """The solver options a model runs with, as the summaries report them."""
    o = mjm.opt
    return {"iterations": int(o.iterations), "ls_iterations": int(o.ls_iterations), "tolerance": float(o.tolerance),
            "cone": mujoco.mjtCone(o.cone).name.removeprefix("mjCONE_").lower(), "impratio": float(o.impratio)}


class ExportedCommand(ActionTerm):
    """The action term of a task driven by an exported network: its output is the command
    the network gave for the step (``give``), whatever the raw action it is handed."""

    def __init__(self, action_dim: int, raw_dim: int):
        super().__init__()
        self.action_dim, self.raw_dim = action_dim, raw_dim
        self.command = None

    def give(self, command: torch.Tensor) -> None:
        self.command = command

    def forward(self, raw: torch.Tensor) -> torch.Tensor:
        return raw if self.command is None else self.command


class ClassicPhysics:
    """Classic MuJoCo in place of a task's Warp physics step (one MjData per world),
    with the solver of ``reference_solver`` (``solver``: its arguments)."""

    def __init__(self, task, solver: dict | None = None):
        self.task = task
        sim = task.sim
        solver = solver or reference_solver()
        # One model per world: the randomised fields (domain randomisation) live in the model.
        self.models = [copy.deepcopy(sim.mjm) for _ in range(task.num_envs)]
        self._scratch = mujoco.MjData(sim.mjm)  # mj_setConst's workspace: it moves the state to qpos0
        self._copied: dict[str, np.ndarray] = {}  # each randomised field's per-world values last copied
        self._qvel_written = None  # the velocities last written to the task: a later change is an event's
        for m in self.models:  # the physics options (timestep, cone, impratio) stay the task's
            m.opt.iterations = solver["iterations"]
            m.opt.ls_iterations = solver["ls_iterations"]
            m.opt.tolerance = solver["tolerance"]
        self.datas = [mujoco.MjData(m) for m in self.models]
        # MuJoCo's warning counters (unstable state, solver trouble...), kept across resets.
        self._warnings = np.zeros(mujoco.mjtWarning.mjNWARNING.value, dtype=np.int64)
        self.decimation = sim.cfg.decimation
        # The exported network already outputs the command, clipped to ctrlrange: it goes to ctrl as it is.
        task.action_term = ExportedCommand(task.num_joints, task.num_actions)
        sim.use_physics(self)  # the task's steps now run classic MuJoCo
        # Hinged bases read body kinematics, which the task refreshes after each step and reset:
        # from classic MuJoCo's state too, so that every observation is the classic engine's.
        sim.refresh_bodies = self._refresh_bodies
        self._stepped = False

    def step(self) -> None:
        sim = self.task.sim
        ctrl = sim.ctrl.detach().cpu().numpy().astype(np.float64)
        self._take_randomised_fields()
        starts = self._take_start_states()
        self._take_velocity_changes(~starts)
        force = np.zeros((len(self.datas), sim.mjm.nu))
        for k, (m, d) in enumerate(zip(self.models, self.datas)):
            d.ctrl[:] = ctrl[k]
            for _ in range(self.decimation):
                mujoco.mj_step(m, d)
                force[k] += d.actuator_force
        if sim.track_force:  # as the Warp backend: the step's mean actuator force
            sim.force_mean.copy_(torch.from_numpy(force / self.decimation).to(sim.force_mean.dtype))
        self._write_back()
        self._stepped = True

    def _refresh_bodies(self) -> None:
        """The task's refresh of body kinematics: right after a step, of the state stepped to
        (its episode counters are not yet advanced, so no world starts now); else, after
        a reset, with the start states of the worlds reset."""
        if not self._stepped:
            self.refresh(self.task)
            return
        self._stepped = False
        for m, d in zip(self.models, self.datas):
            mujoco.mj_forward(m, d)
        self._write_back(derived_only=True)

    def refresh(self, task) -> None:
        """Derived quantities of the current state (a forward pass per world)."""
        self._stepped = False
        self._take_randomised_fields()
        self._take_start_states()
        for m, d in zip(self.models, self.datas):
            mujoco.mj_forward(m, d)
        self._write_back(derived_only=True)

    def _take_randomised_fields(self) -> None:
        """Each world's model takes the values its Warp world holds of every randomised field
        where they changed; an entry the draws left alone keeps the model's float64 value (Warp
        holds float32). After a mass or COM change, mj_setConst derives the constants again."""
        base = self.task.sim.mjm
        for name, view in self.task.sim.per_world_fields.items():
            values = view.detach().cpu().numpy()
            if name in self._copied and np.array_equal(values, self._copied[name]):
                continue
            self._copied[name] = values.copy()
            original = np.asarray(getattr(base, name))
            drawn = values.reshape((len(self.models),) + original.shape) != original.astype(values.dtype)
            for k, m in enumerate(self.models):
                field = getattr(m, name)
                new = np.where(drawn[k], values[k].reshape(original.shape), original)
                if np.array_equal(field, new):
                    continue
                field[...] = new
                if name in INERTIAL_FIELDS:
                    mujoco.mj_setConst(m, self._scratch)

    def _take_velocity_changes(self, worlds: np.ndarray) -> None:
        """``worlds`` [N] bool take the change of the task's velocities since they were last written
        (an event's: a push), added to their float64 state."""
        if self._qvel_written is None:
            return
        change = self.task.sim.qvel.detach().cpu().numpy().astype(np.float64) - self._qvel_written
        for k in np.flatnonzero(worlds & (change != 0).any(-1)):
            self.datas[k].qvel[:] += change[k]

    def _take_start_states(self) -> np.ndarray:
        """Worlds whose episode starts now (reset by the task) take the task's state; returns them [N] bool."""
        starts = (self.task.episode_steps == 0).cpu().numpy()
        if not starts.any():
            return starts
        sim = self.task.sim
        qpos, qvel = sim.qpos.cpu().numpy(), sim.qvel.cpu().numpy()
        for k in np.flatnonzero(starts):
            m, d = self.models[k], self.datas[k]
            self._warnings += self._counts(d)
            mujoco.mj_resetData(m, d)  # clears its warning counters
            d.qpos[:] = qpos[k]
            d.qvel[:] = qvel[k]
            mujoco.mj_forward(m, d)
        return starts

    @staticmethod
    def _counts(d: mujoco.MjData) -> np.ndarray:
        return np.array([d.warning[i].number for i in range(mujoco.mjtWarning.mjNWARNING.value)], dtype=np.int64)

    def warnings(self) -> dict[str, int]:
        """How often each MuJoCo warning was raised in any world, by name (e.g. 'BADQACC')."""
        counts = self._warnings + sum(self._counts(d) for d in self.datas)
        return {mujoco.mjtWarning(i).name.removeprefix("mjWARN_"): int(n) for i, n in enumerate(counts) if n}

    def _write_back(self, derived_only: bool = False) -> None:
        sim = self.task.sim

        def put(view: torch.Tensor, field: str) -> None:
            values = np.stack([np.asarray(getattr(d, field)) for d in self.datas])
            view.copy_(torch.from_numpy(values.reshape(view.shape)).to(view.dtype))

        if not derived_only:
            put(sim.qpos, "qpos")
            put(sim.qvel, "qvel")
            self._qvel_written = sim.qvel.detach().cpu().numpy().astype(np.float64)
            sim.time.copy_(torch.tensor([d.time for d in self.datas], dtype=sim.time.dtype))
        for view_name, field in _DERIVED:
            view = getattr(sim, view_name)
            if view.numel():
                put(view, field)
        self._write_contacts()

    def _write_contacts(self) -> None:
        """Each world's contacts (geom pair, world) into Warp's pool, as many as the pool holds, and
        its count: the contact terms read them there (a trunk's contact ends a rough task's episode)."""
        import warp as wp

        sim = self.task.sim
        pool = sim.data.contact
        geom, world = wp.to_torch(pool.geom), wp.to_torch(pool.worldid)
        pairs = [np.asarray(d.contact.geom[: d.ncon]).reshape(-1, 2) for d in self.datas]
        worlds = np.concatenate([np.full(len(p), k) for k, p in enumerate(pairs)]).astype(np.int32)
        pairs = np.concatenate(pairs).astype(np.int32)
        n = min(len(pairs), geom.shape[0])
        geom[:n] = torch.from_numpy(pairs[:n]).to(geom.device)
        world[:n] = torch.from_numpy(worlds[:n]).to(world.device)
        sim.nacon.fill_(n)


def run_classic(task, policy_fn, steps: int, solver: dict | None = None, progress=None, command=None):
    """Roll ``task`` out in classic MuJoCo driven by ``policy_fn(obs [B, obs_dim]) -> (command,
    raw action or None)`` (the exported network); returns the recorder and the physics (its
    solver and warnings). ``task`` must be on the CPU; ``progress`` and ``command`` as
    ``run_rollout``'s. The record's ``raw_action`` is the network's where it gives one."""
    physics = ClassicPhysics(task, solver)
    task.reset_all()
    term = task.action_term
    with_action = []

    def act(obs):
        command_, action = policy_fn(obs[OBS_GROUP])
        with_action.append(action is not None)
        term.give(command_)
        return command_ if action is None else action  # without the raw action, the command stands for it

    recorder = run_rollout(task, act, steps, refresh=physics.refresh, progress=progress, command=command)
    if not all(with_action):
        recorder.steps.pop("raw_action", None)  # the exported network's output is the command itself
    return recorder, physics
