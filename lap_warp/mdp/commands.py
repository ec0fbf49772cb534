"""Command terms: what the task asks of the robot, drawn per world.

A command term is a class ``cls(cfg, task, **params)`` (its parameters are
checked against that signature at start-up) with ``resample(mask)``, which
draws new commands for the worlds of ``mask``. The manager resamples every
term at each reset and, where a term's ``resampling_s`` is (low, high),
again after a time drawn uniformly from it, per world.
"""

from __future__ import annotations

import math

import torch

from lap_warp.errors import LapWarpError
from lap_warp.math_utils import quat_yaw, wrap_to_pi
from lap_warp.mdp.registry import TermTable

COMMANDS = TermTable("command")
term = COMMANDS.term


@term
class planar_velocity:  # noqa: N801  (a term: named like the functions)
    """A planar velocity of the base, world frame: ``speed`` (m/s) along ``direction``
    (rad), or along a direction drawn from the whole circle (``any_direction``)."""

    def __init__(self, cfg, task, speed: float = 0.0, direction: float = 0.0, any_direction: bool = False):
        self.task, self.speed, self.direction, self.any_direction = task, float(speed), float(direction), any_direction
        self.dir = torch.full((task.num_envs,), self.direction, device=task.device)  # [N] rad
        self.vel_w = torch.zeros(task.num_envs, 2, device=task.device)  # [N, 2] m/s
        self.scale = None  # a curriculum's fraction of the speed (a device scalar), or None: all of it

    def resample(self, mask: torch.Tensor) -> None:
        if self.any_direction:
            drawn = self.task._uniform(self.task.num_envs, math.pi)
            self.dir = torch.where(mask, drawn, self.dir)
        speed = self.speed if self.scale is None else self.speed * self.scale
        self.vel_w = speed * torch.stack((torch.cos(self.dir), torch.sin(self.dir)), -1)


class Countdown:
    """A time per world, drawn uniformly from [low, high] s where asked, counted down by the
    task's control step; ``tick`` says where it has run out."""

    def __init__(self, task, low: float, high: float):
        self.task, self.low, self.high = task, float(low), float(high)
        self.left = torch.zeros(task.num_envs, device=task.device)

    def draw(self, mask: torch.Tensor) -> None:
        t = self.task
        drawn = self.low + (self.high - self.low) * torch.rand(t.num_envs, generator=t.generator, device=t.device)
        self.left = torch.where(mask, drawn, self.left)

    def tick(self) -> torch.Tensor:
        self.left = self.left - self.task.control_dt
        return self.left <= 0.0


class CommandManager:
    """The task's command terms by name; ``velocity`` is the velocity term (``planar_velocity`` or
    ``body_velocity``), if any."""

    def __init__(self, task, terms: dict):
        self.task = task
        self.terms, self._timers = {}, {}
        for name, cfg in terms.items():
            where = f"commands.{name}"
            self.terms[name] = COMMANDS.make(cfg, task, where)
            if cfg.resampling_s is not None:
                low, high = cfg.resampling_s
                if not 0 < low <= high:
                    raise LapWarpError(f"{where}.resampling_s must be [low, high] with 0 < low <= high, got "
                                       f"{list(cfg.resampling_s)}")
                self._timers[name] = Countdown(task, low, high)
        self.velocity = next((t for t in self.terms.values() if isinstance(t, (planar_velocity, body_velocity))), None)

    def reset(self, mask: torch.Tensor) -> None:
        for name, command in self.terms.items():
            command.resample(mask)
            if name in self._timers:
                self._timers[name].draw(mask)

    def step(self) -> None:
        """After a control step: the terms whose time is up draw new commands."""
        for name, timer in self._timers.items():
            due = timer.tick()
            self.terms[name].resample(due)
            timer.draw(due)


@term
class phase_clock:  # noqa: N801
    """A gait clock of the task's own where no demonstration sets the phase (an expert's):
    ``cycle`` control steps a cycle, its phase (``task.phase``) drawn uniformly at each reset
    and advanced by one every step. A task with ``style.demo`` takes the demonstration's
    cycle instead, and refuses this term."""

    def __init__(self, cfg, task, cycle: int):
        if isinstance(cycle, bool) or not isinstance(cycle, int) or cycle < 2:
            raise LapWarpError(f"commands: phase_clock's cycle must be an integer >= 2 (control steps), got {cycle!r}")
        if task.demo is not None:
            raise LapWarpError("commands: a phase_clock with style.demo: the demonstration's cycle drives the phase")
        self.task, self.cycle = task, cycle

    def resample(self, mask: torch.Tensor) -> None:
        t = self.task
        drawn = torch.randint(0, self.cycle, (t.num_envs,), generator=t.generator, device=t.device)
        t.phase = torch.where(mask, drawn, t.phase)


def _range(name: str, value) -> tuple[float, float]:
    low, high = (float(v) for v in value)
    if not low <= high:
        raise LapWarpError(f"commands: body_velocity's {name} must be [low, high] with low <= high, got {list(value)}")
    return low, high


def _share(name: str, value: float) -> float:
    if not 0.0 <= value <= 1.0:
        raise LapWarpError(f"commands: body_velocity's {name} must be in [0, 1], got {value}")
    return float(value)


@term
class body_velocity:  # noqa: N801  (a term: named like the functions)
    """A velocity of the base in its own frame, ``command`` [N, 3]: forward ``vx`` and lateral
    ``vy`` (m/s), yaw rate ``wz`` (rad/s), each drawn uniformly from its range. A
    ``heading_share`` of the worlds track a heading drawn from ``heading_range`` (rad, world
    frame) instead of a drawn yaw rate: wz = clip(``heading_stiffness`` x heading error) within
    the yaw-rate range, from the base's yaw when the command is read. A ``standing_share`` of the
    worlds are commanded to stand (all zero). A curriculum's ``scale`` (a device scalar)
    shrinks every range by its factor; ``hold`` fixes one command everywhere. The heading
    worlds' command is made once per state of the simulation (``Sim.state_epoch``) and
    draw: a step's terms read one tensor, not one each."""

    def __init__(self, cfg, task, lin_vel_x: tuple[float, float] = (-1.0, 1.0),
                 lin_vel_y: tuple[float, float] = (-0.5, 0.5), ang_vel_z: tuple[float, float] = (-1.0, 1.0),
                 heading_share: float = 0.0, heading_range: tuple[float, float] = (-math.pi, math.pi),
                 heading_stiffness: float = 0.5, standing_share: float = 0.0):
        self.task = task
        ranges = [_range(n, v) for n, v in (("lin_vel_x", lin_vel_x), ("lin_vel_y", lin_vel_y),
                                            ("ang_vel_z", ang_vel_z))]
        self.low = torch.tensor([r[0] for r in ranges], device=task.device)  # [3]
        self.high = torch.tensor([r[1] for r in ranges], device=task.device)  # [3]
        self.heading_low, self.heading_high = _range("heading_range", heading_range)
        self.heading_share, self.standing_share = _share("heading_share", heading_share), _share(
            "standing_share", standing_share)
        if not heading_stiffness >= 0:
            raise LapWarpError(f"commands: body_velocity's heading_stiffness must be >= 0, got {heading_stiffness}")
        self.heading_stiffness = float(heading_stiffness)
        n, dev = task.num_envs, task.device
        self.drawn = torch.zeros(n, 3, device=dev)  # [N, 3] (vx, vy, wz) as drawn; standing worlds hold zeros
        self.heading = torch.zeros(n, device=dev)  # [N] rad, world frame: the heading-mode worlds' target
        self.is_heading = torch.zeros(n, dtype=torch.bool, device=dev)  # [N] the world tracks its heading
        self.is_standing = torch.zeros(n, dtype=torch.bool, device=dev)  # [N] the world is told to stand
        self.held = None  # [N, 3] the command of every world while held (``hold``), or None
        self._made = None  # (state epoch, yaw [N], command [N, 3]) of the heading worlds' last command
        self.scale = None  # a curriculum's fraction of the ranges (a device scalar), or None: all of them

    @property
    def scale(self):
        return self._scale

    @scale.setter
    def scale(self, value) -> None:
        self._scale, self._made = value, None

    def _rand(self, *shape) -> torch.Tensor:
        t = self.task
        return torch.rand(t.num_envs, *shape, generator=t.generator, device=t.device)

    def _limits(self) -> tuple[torch.Tensor, torch.Tensor]:
        if self.scale is None:
            return self.low, self.high
        return self.low * self.scale, self.high * self.scale

    def resample(self, mask: torch.Tensor) -> None:
        """New commands for the worlds of ``mask`` (none while held)."""
        if self.held is not None:
            return
        low, high = self._limits()
        drawn = low + (high - low) * self._rand(3)
        standing = self._rand() < self.standing_share
        heading_mode = (self._rand() < self.heading_share) & ~standing
        heading = self.heading_low + (self.heading_high - self.heading_low) * self._rand()
        drawn = torch.where(standing[:, None], 0.0, drawn)
        self.drawn = torch.where(mask[:, None], drawn, self.drawn)
        self.is_standing = torch.where(mask, standing, self.is_standing)
        self.is_heading = torch.where(mask, heading_mode, self.is_heading)
        self.heading = torch.where(mask, heading, self.heading)
        self._made = None

    def _epoch(self):
        """The simulation's state epoch, or None where the task has no simulation (nothing is kept)."""
        sim = getattr(self.task, "sim", None)
        return None if sim is None else sim.state_epoch

    def _made_now(self) -> tuple | None:
        made = self._made
        return made if made is not None and made[0] is not None and made[0] == self._epoch() else None

    @property
    def yaw(self) -> torch.Tensor:
        """[N] the base's yaw (rad, world frame)."""
        made = self._made_now()
        return made[1] if made is not None else quat_yaw(self.task.robot.base.quat_w)

    @property
    def command(self) -> torch.Tensor:
        """[N, 3] (vx, vy, wz) in the body frame; the heading-mode worlds' wz from their heading error now."""
        if self.held is not None:
            return self.held
        if self.heading_share == 0.0:
            return self.drawn
        made = self._made_now()
        if made is not None:
            return made[2]
        epoch, yaw = self._epoch(), quat_yaw(self.task.robot.base.quat_w)
        low, high = self._limits()
        wz = (self.heading_stiffness * wrap_to_pi(self.heading - yaw)).clamp(low[2], high[2])
        value = torch.cat((self.drawn[:, :2], torch.where(self.is_heading, wz, self.drawn[:, 2])[:, None]), -1)
        self._made = (epoch, yaw, value)
        return value

    @property
    def vel_w(self) -> torch.Tensor:
        """[N, 2] the commanded planar velocity turned into the world frame by the base's yaw (m/s)."""
        yaw, v = self.yaw, self.command[:, :2]
        cos, sin = torch.cos(yaw), torch.sin(yaw)
        return torch.stack((cos * v[:, 0] - sin * v[:, 1], sin * v[:, 0] + cos * v[:, 1]), -1)

    @property
    def dir(self) -> torch.Tensor:
        """[N] the heading the style reward turns its reference to: the base's own yaw, since the
        command is in the body frame (the style then judges the gait, not the heading)."""
        return self.yaw

    def hold(self, command) -> None:
        """Give every world ``command`` ([3] or [N, 3]: vx, vy, wz, body frame) and draw no
        more until ``release`` (an evaluation on a fixed command grid)."""
        t = self.task
        value = torch.as_tensor(command, dtype=torch.float32, device=t.device)
        if value.shape not in ((3,), (t.num_envs, 3)):
            raise LapWarpError(f"body_velocity.hold: a command is [3] or [{t.num_envs}, 3] (vx, vy, wz), "
                               f"got shape {list(value.shape)}")
        self.held = value.expand(t.num_envs, 3).clone()
        self._made = None

    def release(self) -> None:
        """Draw commands again, at once in every world, and on the term's intervals after."""
        self.held = None
        self.resample(torch.ones(self.task.num_envs, dtype=torch.bool, device=self.task.device))
