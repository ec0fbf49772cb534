"""Domain randomisation as event terms, drawn per world.

Each term is an event of ``lap_warp.mdp.events`` (``EventTermCfg(func, mode, ...)``):
called with a mask of worlds, it draws new values for those worlds and
writes them where the physics reads them. The model's physical parameters
(friction, masses, centres of mass, servo gains) get one value per world
through ``Sim.per_world``; the action path's (latency, motor strength) live in
the term and act on the command at every step (``actuate``). Every draw is a
torch op on the task's device: nothing waits on the host.

A term with ``draws()`` ([N, k], its current values) shows them to the
``randomization_params`` observation, for a critic that knows the world it
judges.
"""

from __future__ import annotations

import mujoco
import torch

from lap_warp.errors import LapWarpError
from lap_warp.mdp.events import EVENTS
from lap_warp.mdp.observations import OBSERVATIONS

term = EVENTS.term


def _range(name: str, value, positive: bool = False) -> tuple[float, float]:
    """(low, high) of a parameter, checked: low <= high (and low > 0 where ``positive``)."""
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError):
        raise LapWarpError(f"events: {name} must be [low, high], got {value}") from None
    if not low <= high or (positive and not low > 0):
        raise LapWarpError(f"events: {name} must be [low, high] with {'0 < ' if positive else ''}low <= high, "
                           f"got {[low, high]}")
    return low, high


def _uniform(task, low, high, shape) -> torch.Tensor:
    """Uniform in [low, high) per element, from the task's generator, on its device."""
    return low + (high - low) * torch.rand(shape, generator=task.generator, device=task.device)


def _write(field: torch.Tensor, index: tuple, values: torch.Tensor, mask: torch.Tensor) -> None:
    """``field[index] = values`` in the worlds of ``mask`` (dimension 0), the others untouched (the
    writes of another term to the same field stay where this one draws nothing)."""
    current = field[index]
    field[index] = torch.where(mask.view(-1, *([1] * (current.dim() - 1))), values, current)


def _trunks(task) -> list[int]:
    """The body ids of the task's robots' bases (trunks), one per robot."""
    return [int(r.trunk_id) for r in task.robots.values()]


def _planes(mjm) -> list[int]:
    return [g for g in range(mjm.ngeom) if mjm.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE]


# ------------------------------------------------------------------ friction
@term
class ground_friction:  # noqa: N801  (a term: named like the functions)
    """The floor's sliding friction scaled, per world, by a factor drawn uniformly from
    ``scale_range`` (the floor: the model's plane geoms). MuJoCo gives a contact the
    larger of its two geoms' coefficients, so the floor's sets the feet's contacts
    wherever it is the larger."""

    def __init__(self, cfg, task, scale_range: tuple[float, float] = (0.5, 1.25)):
        self.task = task
        self.low, self.high = _range("ground_friction's scale_range", scale_range, positive=True)
        planes = _planes(task.sim.mjm)
        if not planes:
            raise LapWarpError("events: ground_friction found no floor (no plane geom in the model)")
        self.geoms = torch.tensor(planes, device=task.device)
        self.friction = task.sim.per_world("geom_friction")  # [N, ngeom, 3]
        self.base = torch.tensor(task.sim.mjm.geom_friction[planes, 0], dtype=torch.float32, device=task.device)
        self.scale = torch.ones(task.num_envs, device=task.device)

    def __call__(self, mask: torch.Tensor) -> None:
        drawn = _uniform(self.task, self.low, self.high, self.task.num_envs)
        self.scale = torch.where(mask, drawn, self.scale)
        _write(self.friction, (slice(None), self.geoms, 0), self.base * self.scale[:, None], mask)

    def draws(self) -> torch.Tensor:
        return self.scale[:, None]


@term
class contact_friction:  # noqa: N801
    """One sliding friction coefficient per world, drawn uniformly from ``friction_range``
    and given to the feet and the floor alike, so that every foot contact has exactly
    it (MuJoCo takes the larger of the two geoms' coefficients: ``foot_friction`` alone
    changes nothing where the floor's is the larger)."""

    def __init__(self, cfg, task, friction_range: tuple[float, float] = (0.5, 1.25)):
        self.task = task
        self.low, self.high = _range("contact_friction's friction_range", friction_range, positive=True)
        planes = _planes(task.sim.mjm)
        if not planes or not task.foot_geom_ids:
            raise LapWarpError("events: contact_friction needs the robot's foot_geoms and a floor (a plane geom)")
        self.geoms = torch.tensor(task.foot_geom_ids + planes, device=task.device)
        self.friction = task.sim.per_world("geom_friction")
        self.value = torch.ones(task.num_envs, device=task.device)

    def __call__(self, mask: torch.Tensor) -> None:
        drawn = _uniform(self.task, self.low, self.high, self.task.num_envs)
        self.value = torch.where(mask, drawn, self.value)
        _write(self.friction, (slice(None), self.geoms, 0), self.value[:, None].expand(-1, len(self.geoms)), mask)

    def draws(self) -> torch.Tensor:
        return self.value[:, None]


# -------------------------------------------------------------- mass and COM
@term
class base_mass:  # noqa: N801
    """A mass added to each robot's base, drawn per world uniformly from ``added_range`` (kg),
    as a point mass at the base's centre of mass: its inertia about that centre is kept.
    The derived constants (subtree masses, inverse weights) are recomputed after each draw."""

    def __init__(self, cfg, task, added_range: tuple[float, float] = (-1.0, 1.0)):
        self.task = task
        self.low, self.high = _range("base_mass's added_range", added_range)
        bodies = _trunks(task)
        mass0 = task.sim.mjm.body_mass[bodies]
        if float(mass0.min()) + self.low <= 0.0:
            raise LapWarpError(f"events: base_mass's added_range {[self.low, self.high]} kg would leave a base of "
                               f"{float(mass0.min()):.3f} kg with no mass")
        self.bodies = torch.tensor(bodies, device=task.device)
        self.mass = task.sim.per_world("body_mass")  # [N, nbody]
        self.mass0 = torch.tensor(mass0, dtype=torch.float32, device=task.device)
        self.added = torch.zeros(task.num_envs, len(bodies), device=task.device)

    def __call__(self, mask: torch.Tensor) -> None:
        drawn = _uniform(self.task, self.low, self.high, self.added.shape)
        self.added = torch.where(mask[:, None], drawn, self.added)
        _write(self.mass, (slice(None), self.bodies), self.mass0 + self.added, mask)
        self.task.sim.recompute_constants()

    def draws(self) -> torch.Tensor:
        return self.added


@term
class base_com:  # noqa: N801
    """Each robot's base's centre of mass moved in the base's frame by an offset drawn per
    world uniformly from ``offset_range`` ([low, high] m along x, y and z); the base's mass
    moves with it rigidly (its inertia about its centre is kept). The derived constants
    are recomputed after each draw."""

    def __init__(self, cfg, task, offset_range=((-0.025, 0.025), (-0.025, 0.025), (-0.03, 0.03))):
        self.task = task
        if len(offset_range) != 3:
            raise LapWarpError(f"events: base_com's offset_range is [low, high] along x, y and z, got {offset_range}")
        low, high = zip(*(_range(f"base_com's offset_range along {axis}", r) for axis, r in zip("xyz", offset_range)))
        self.low = torch.tensor(low, device=task.device)
        self.high = torch.tensor(high, device=task.device)
        bodies = _trunks(task)
        self.bodies = torch.tensor(bodies, device=task.device)
        self.ipos = task.sim.per_world("body_ipos")  # [N, nbody, 3]
        self.ipos0 = torch.tensor(task.sim.mjm.body_ipos[bodies], dtype=torch.float32, device=task.device)
        self.offset = torch.zeros(task.num_envs, len(bodies), 3, device=task.device)

    def __call__(self, mask: torch.Tensor) -> None:
        drawn = _uniform(self.task, self.low, self.high, self.offset.shape)
        self.offset = torch.where(mask[:, None, None], drawn, self.offset)
        _write(self.ipos, (slice(None), self.bodies), self.ipos0 + self.offset, mask)
        self.task.sim.recompute_constants()

    def draws(self) -> torch.Tensor:
        return self.offset.flatten(1)


# ---------------------------------------------------------------- actuation
@term
class motor_strength:  # noqa: N801
    """Each motor's torque scaled by a factor drawn per world and joint uniformly from
    ``scale_range``: the command a torque task sends (torque / gear) is multiplied by it
    before the physics, which then clips it to the motor's limit as before."""

    def __init__(self, cfg, task, scale_range: tuple[float, float] = (0.9, 1.1)):
        if task.cfg.actions.type == "position":
            raise LapWarpError("events: motor_strength scales torque commands; a position task's torques come from "
                               "its PD servos: randomise their gains with pd_gains")
        self.task = task
        self.low, self.high = _range("motor_strength's scale_range", scale_range, positive=True)
        self.scale = torch.ones(task.num_envs, task.num_joints, device=task.device)

    def __call__(self, mask: torch.Tensor) -> None:
        drawn = _uniform(self.task, self.low, self.high, self.scale.shape)
        self.scale = torch.where(mask[:, None], drawn, self.scale)

    def actuate(self, command: torch.Tensor) -> torch.Tensor:
        return command * self.scale

    def draws(self) -> torch.Tensor:
        return self.scale


@term
class pd_gains:  # noqa: N801
    """The PD servos' gains of a position task (``actions.type: position``) scaled per world
    and joint: kp by a factor drawn uniformly from ``kp_scale_range``, kd by one from
    ``kd_scale_range``, written into the actuators' gain and bias parameters."""

    def __init__(self, cfg, task, kp_scale_range: tuple[float, float] = (0.9, 1.1),
                 kd_scale_range: tuple[float, float] = (0.9, 1.1)):
        if task.cfg.actions.type != "position":
            raise LapWarpError(f"events: pd_gains randomises the PD servos of a position task (actions.type: "
                               f"position), not of actions.type: {task.cfg.actions.type}")
        self.task = task
        self.kp_range = _range("pd_gains's kp_scale_range", kp_scale_range, positive=True)
        self.kd_range = _range("pd_gains's kd_scale_range", kd_scale_range, positive=True)
        mjm, dev = task.sim.mjm, task.device
        # Every actuator is one of the robots' joints' servo (pd_servos): force = kp ctrl - kp q - kd qd.
        self.gain = task.sim.per_world("actuator_gainprm")  # [N, nu, 10]
        self.bias = task.sim.per_world("actuator_biasprm")  # [N, nu, 10]
        self.kp0 = torch.tensor(mjm.actuator_gainprm[:, 0], dtype=torch.float32, device=dev)
        self.kd0 = torch.tensor(-mjm.actuator_biasprm[:, 2], dtype=torch.float32, device=dev)
        self.kp_scale = torch.ones(task.num_envs, mjm.nu, device=dev)
        self.kd_scale = torch.ones(task.num_envs, mjm.nu, device=dev)

    def __call__(self, mask: torch.Tensor) -> None:
        m = mask[:, None]
        self.kp_scale = torch.where(m, _uniform(self.task, *self.kp_range, self.kp_scale.shape), self.kp_scale)
        self.kd_scale = torch.where(m, _uniform(self.task, *self.kd_range, self.kd_scale.shape), self.kd_scale)
        kp = self.kp0 * self.kp_scale
        _write(self.gain, (slice(None), slice(None), 0), kp, mask)
        _write(self.bias, (slice(None), slice(None), 1), -kp, mask)
        _write(self.bias, (slice(None), slice(None), 2), -self.kd0 * self.kd_scale, mask)

    def draws(self) -> torch.Tensor:
        return torch.cat((self.kp_scale, self.kd_scale), dim=-1)


@term
class action_latency:  # noqa: N801
    """The command reaches the actuators ``k`` control steps after the policy sent it, with
    ``k`` drawn per world at each reset uniformly from the integers of ``steps_range``.
    A world holds the first command of its episode for its first ``k`` steps."""

    def __init__(self, cfg, task, steps_range: tuple[int, int] = (0, 2)):
        if cfg.mode != "reset":
            raise LapWarpError(f"events: action_latency draws its delay and clears its buffer at resets: "
                               f"its mode must be 'reset', got '{cfg.mode}'")
        low, high = steps_range
        if int(low) != low or int(high) != high or not 0 <= low <= high:
            raise LapWarpError(f"events: action_latency's steps_range must be whole control steps [low, high] "
                               f"with 0 <= low <= high, got {list(steps_range)}")
        self.task, self.low, self.high = task, int(low), int(high)
        n, dev = task.num_envs, task.device
        self.history = torch.zeros(n, self.high + 1, task.num_joints, device=dev)  # [N, k + 1, nu], newest first
        self.delay = torch.zeros(n, dtype=torch.long, device=dev)  # [N] control steps
        self.fresh = torch.ones(n, dtype=torch.bool, device=dev)  # the world's next command is its episode's first
        self.rows = torch.arange(n, device=dev)

    def __call__(self, mask: torch.Tensor) -> None:
        t = self.task
        drawn = torch.randint(self.low, self.high + 1, (t.num_envs,), generator=t.generator, device=t.device)
        self.delay = torch.where(mask, drawn, self.delay)
        self.fresh = self.fresh | mask

    def actuate(self, command: torch.Tensor) -> torch.Tensor:
        shifted = torch.cat((command[:, None], self.history[:, :-1]), dim=1)
        self.history = torch.where(self.fresh[:, None, None], command[:, None].expand_as(shifted), shifted)
        self.fresh = torch.zeros_like(self.fresh)
        return self.history[self.rows, self.delay]

    def draws(self) -> torch.Tensor:
        return self.delay[:, None].float()


# -------------------------------------------------------------- observation
@OBSERVATIONS.term
def randomization_params(task, robot) -> torch.Tensor:
    """The task's randomised parameters per world, for a privileged critic: each event term's
    current draws (``draws()``) side by side, in the order of the config (friction scale or
    value, added base mass in kg, COM offset in m, motor strength, PD gain scales, latency in
    control steps) [N, k]; no such term: [N, 0]."""
    parts = [event.draws() for event in task.events.terms.values() if hasattr(event, "draws")]
    if not parts:
        return torch.zeros(task.num_envs, 0, device=task.device)
    return torch.cat(parts, dim=-1)
