"""The base task: one floating-base robot in N batched worlds.

One control step, in order (``LeggedTask.step``):
  1. stateful reward terms read the state the step starts from (``before_step``)
  2. action term: its declared inputs, then raw policy output -> normalised command -> ``ctrl``
  3. ``Sim.step``: ``decimation`` physics sub-steps (one replayed graph)
  4. state read from the zero-copy views (trunk pose, joint angles, ...)
  5. terminations (falls, diverged worlds) and time-outs
  6. reward terms: sum of weight x term, per-term episode sums
  7. command terms whose resampling time is up draw anew; interval events whose time is up
  8. reset of finished worlds (masked, on the device): curricula, reset events (the start state
     first: ``lap_warp.mdp.start_state``), commands (the phase clock's among them), the reward terms' state
  9. observations -> TensorDict {"policy", "critic"}
All of it is torch on the task's device; nothing waits on the host except a
capacity check every ``env.capacity_check_interval`` steps.
The phase advances by one after the physics (step 4), through the
demonstration's cycle (``style.demo``) or the ``phase_clock`` command's.
A concrete task is a config (tasks/a1_flat.py). A subclass may override the
public hooks: ``build_scene``, ``terrain_scene``, ``reset_worlds``, ``check_terminations``,
``episode_outcomes`` and ``recorded_state``, and add ``@reward_term``
methods; start states of its own are an event term (``lap_warp.mdp.start_state``).
"""

from __future__ import annotations

import math

import mujoco
import torch
from tensordict import TensorDict

from lap_warp.config import check_moved
from lap_warp.errors import LapWarpError
from lap_warp.mdp.actions import ActionGroup, input_terms, make_action_term, pd_servos, progress_terms
from lap_warp.mdp.commands import CommandManager, phase_clock
from lap_warp.mdp.curricula import CurriculumManager
from lap_warp.mdp.events import EventManager, uses_friction
from lap_warp.mdp.managers import ObservationGroup, Terminations
from lap_warp.mdp.reward_manager import RewardManager
from lap_warp.paths import resolve_path
from lap_warp.sim import Sim
from lap_warp.sim.robot import Robot, actuator_ids, joined_root, root_standing_height
from lap_warp.sim.scene import attach, compile_scene, floor_scene, load_spec
from lap_warp.sim.streams import use_warp_stream
from lap_warp.sim.terrain import generate, terrain_spec
from lap_warp.task_cfg import TaskCfg

# Episode statistics logged as totals (the others as means per ended episode).
_COUNT_KEYS = ("Episode/count", "Episode/nonfinite_reset", "Episode/capacity_reset")
# The episode statistics every task logs, in the order _record_episodes stacks them.
_EPISODE_KEYS = ("Episode/count", "Episode/length", "Episode/fall", "Episode/time_out", "Episode/nonfinite_reset",
                 "Episode/capacity_reset")


class LeggedTask:
    """Batched episodes of legged robots on flat ground: one (``cfg.robot``), or
    several in one world (``cfg.robots``), acting through one policy."""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "_reset" in vars(cls):  # the hook's name before 0.2.0: it would never be called
            raise LapWarpError(f"{cls.__name__} overrides _reset, which is now the public hook reset_worlds "
                               "(same arguments): rename it")
        if "sample_start_states" in vars(cls):  # a hook before 0.3.0: it would never be called
            raise LapWarpError(f"{cls.__name__} overrides sample_start_states, which 0.3.0 replaced by the start "
                               "state's event term (events.start_state, lap_warp.mdp.start_state): give the task "
                               "an event term of its own instead")

    def __init__(self, cfg: TaskCfg, device: str = "cpu"):
        check_moved(cfg)
        self.cfg = cfg
        self.device = torch.device(device)
        self.num_envs = cfg.env.num_envs
        self.max_episode_length = cfg.env.episode_length
        use_warp_stream(device)
        position = cfg.actions.type == "position"
        # The robots by name, with the prefix their names have in the model.
        self.robot_cfgs = {n: (rc, f"{n}/") for n, rc in cfg.robots.items()} or {cfg.robot.name: (cfg.robot, "")}
        self.terrain = None  # the generated grid of cfg.terrain (lap_warp.sim.terrain.Terrain), if any
        mjm = self._build_model()
        if position:  # the PD law runs in MuJoCo at every sub-step
            for rc, prefix in self.robot_cfgs.values():
                pd_servos(mjm, actuator_ids(mjm, [prefix + j for j in rc.joint_names]), cfg.actions.kp, cfg.actions.kd)
        self.sim = Sim(
            mjm,
            self.num_envs,
            device,
            cfg.sim,
            per_world_friction=uses_friction(cfg.events),
            track_force=position,
        )
        self.control_dt = cfg.sim.timestep * cfg.sim.decimation
        self.generator = torch.Generator(device=self.device).manual_seed(cfg.env.seed)
        self._setup_robot()
        self._setup_reference()
        terms = [make_action_term(cfg.actions, r.num_joints, r.cfg.joint_names, self.device, resolve_path,
                                  standing_joint_pos=r.standing_joint_pos, reference=self.demo,
                                  torque_limit=r.torque_limit)
                 for r in self.robots.values()]
        # One robot: its term; several: one term each, side by side in the raw action.
        self.action_term = terms[0] if len(terms) == 1 else ActionGroup(
            terms, [r.actuator_ids.tolist() for r in self.robots.values()]).to(self.device)
        self.num_actions = self.action_term.raw_dim
        # The action terms that read the task's state (ActionTerm.inputs), each with its robot.
        self._input_terms = [(m, r) for t, r in zip(terms, self.robots.values()) for m in input_terms(t)]

        n, dev = self.num_envs, self.device
        # episode_length_buf drives time-outs (rsl-rl may randomise it at the start);
        # episode_steps counts the steps really taken, for the statistics.
        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=dev)
        self.episode_steps = torch.zeros(n, dtype=torch.long, device=dev)
        self.phase = torch.zeros(n, dtype=torch.long, device=dev)
        self.keep_place = True  # where the start state puts a world in the plane: where it is (reset_all says)
        self.commands = CommandManager(self, cfg.commands)
        clocks = [c for c in self.commands.terms.values() if isinstance(c, phase_clock)]
        if len(clocks) > 1:
            raise LapWarpError("commands: more than one phase_clock term; the task has one phase")
        if clocks:
            self.cycle_length = clocks[0].cycle
        self.events = EventManager(self, cfg.events)
        if not self.events.restarts_worlds:
            raise LapWarpError("events: no reset event writes the start state, so the worlds would never start "
                               "again: keep the start_state term (start_state_event() | the other events)")
        self.raw_action = torch.zeros(n, self.num_actions, device=dev)
        self.applied_action = torch.zeros(n, self.num_joints, device=dev)
        self.actuated = self.applied_action  # [N, J] what went to ctrl: after the latency and motor strength
        self.terminated = torch.zeros(n, dtype=torch.bool, device=dev)
        self.time_out = torch.zeros(n, dtype=torch.bool, device=dev)
        self.nonfinite = torch.zeros(n, dtype=torch.bool, device=dev)
        self.capacity_overflow = torch.zeros(n, dtype=torch.bool, device=dev)

        self.rewards = RewardManager(self, cfg.rewards, cfg.monitor)
        self.curriculum = CurriculumManager(self, cfg.curriculum)  # after the commands and rewards it reads
        self.obs_policy = ObservationGroup(self, "policy", cfg.observations.policy)
        self.obs_privileged = ObservationGroup(self, "privileged", cfg.observations.privileged)
        self.terminations = Terminations(self, cfg.terminations)
        if self.cycle_length == 1 and (self.obs_policy.uses("phase") or self.obs_privileged.uses("phase")):
            raise LapWarpError("the phase observation needs a gait cycle: style.demo (a demonstration file) "
                               "or a phase_clock command (commands.phase)")
        if "style" in self.rewards.terms and self.demo is None:
            raise LapWarpError("the 'style' reward term needs style.demo (a demonstration file)")
        self._log_totals: torch.Tensor | None = None  # [keys] sums over the ended episodes since the last log
        self._log_keys: list[str] | None = None  # their names, in order (made at the first step)
        self._steps = 0

        self.reset_all()

    # ----------------------------------------------------------------- set-up
    def _build_model(self):
        """The model: the robot's own file, the robot on ``cfg.terrain`` (``terrain_scene``), or
        the scene of ``build_scene``. ``Sim`` sizes the contact and row capacities from it (four
        contacts a height-field pair)."""
        if self.cfg.robots:
            if self.cfg.terrain is not None:
                raise LapWarpError("terrain: a task of several robots (robots) builds its own scene; "
                                   "terrain is for a one-robot task (robot)")
            return compile_scene(self.build_scene())
        if self.cfg.terrain is None:
            return Sim.load(resolve_path(self.cfg.robot.model))
        self.terrain = generate(self.cfg.terrain)
        return self.terrain_scene().compile()  # its keyframes kept, as the robot file's own model keeps them

    def terrain_scene(self) -> mujoco.MjSpec:
        """A one-robot task's model on its terrain: the robot's file without its floor, on the
        height field of ``self.terrain``, only its feet (``robot.foot_geoms``) and trunk
        touching it (``lap_warp.sim.terrain.terrain_spec``). The export writes this spec."""
        rc = self.cfg.robot
        return terrain_spec(load_spec(resolve_path(rc.model)), self.terrain, geoms=rc.foot_geoms,
                            bodies=[rc.trunk_body])

    def build_scene(self) -> mujoco.MjSpec:
        """The world of a task of several robots (``cfg.robots``): a floor and
        every robot's model attached at its spawn position, its names prefixed
        ``<name>/``. A task that joins its robots to a scene body (the rod)
        overrides this; the robots' names must keep their prefixes."""
        (first, _), *_ = self.robot_cfgs.values()
        scene = floor_scene(load_spec(resolve_path(first.model)))
        for rc, prefix in self.robot_cfgs.values():
            attach(scene, resolve_path(rc.model), rc.trunk_body, prefix, rc.spawn_pos)
        return scene

    def _setup_robot(self) -> None:
        mjm = self.sim.mjm
        self.robots = {n: Robot(self.sim, rc, prefix) for n, (rc, prefix) in self.robot_cfgs.items()}
        self.robot = next(iter(self.robots.values()))  # the first: the base_* shortcuts read it
        self.num_joints = sum(r.num_joints for r in self.robots.values())
        if mjm.nu != self.num_joints:
            raise LapWarpError(f"model has {mjm.nu} actuators but the robots' joint_names list {self.num_joints} joints")
        if len(self.robots) == 1:  # several robots: the action group puts each command in its place
            rc = self.robot.cfg
            actuated = [mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_JOINT, int(mjm.actuator_trnid[i, 0]))
                        for i in range(mjm.nu)]
            named = [self.robot.prefix + j for j in rc.joint_names]
            if actuated != named:
                raise LapWarpError(f"actuator order {actuated} differs from robot.joint_names {named}")
        # Robots that hang from one free body (the rod) start where it puts them.
        self.joined_root = joined_root(self.sim, self.robots.values())
        hinged = [r for r in self.robots.values() if r.base.kind == "hinged"]
        self._root_height = root_standing_height(self.sim, self.joined_root, hinged[0]) if hinged else 0.0
        self._needs_refresh = any(r.base.needs_refresh for r in self.robots.values())
        # The free bodies whose planar position a reset keeps.
        self.start_bases = [r.base for r in self.robots.values() if r.base.kind == "free"]
        self.start_bases += [self.joined_root] if self.joined_root is not None else []
        self.foot_geom_ids = [g for r in self.robots.values() for g in r.foot_geom_ids]
        self._foot_geom_index = torch.tensor(self.foot_geom_ids, dtype=torch.long, device=self.device)
        self._base_friction = torch.tensor(mjm.geom_friction[:, 0], dtype=torch.float32, device=self.device)

    def _setup_reference(self) -> None:
        """The demonstration that drives the phase, the style reward and demo resets."""
        self.demo = None
        self.cycle_length = 1  # no phase, unless the demo or a phase_clock command gives it a cycle
        if self.cfg.style.demo:
            from lap_warp.mdp.reference import load_reference

            self.demo = load_reference(resolve_path(self.cfg.style.demo), self)
            self.cycle_length = self.demo.length

    # ------------------------------------------------------------------ state
    @property
    def base_pos_w(self) -> torch.Tensor:  # [N, 3]
        return self.robot.base.pos_w

    @property
    def base_quat_w(self) -> torch.Tensor:  # [N, 4] (w, x, y, z)
        return self.robot.base.quat_w

    @property
    def base_lin_vel_w(self) -> torch.Tensor:  # [N, 3]
        return self.robot.base.lin_vel_w

    @property
    def base_ang_vel_b(self) -> torch.Tensor:  # [N, 3]
        return self.robot.base.ang_vel_b

    @property
    def joint_pos(self) -> torch.Tensor:  # [N, J]
        return self.robot.joint_pos

    @property
    def joint_vel(self) -> torch.Tensor:  # [N, J]
        return self.robot.joint_vel

    @property
    def command_vel_w(self) -> torch.Tensor:  # [N, 2] the commanded planar velocity (m/s, world frame)
        return self._velocity_command().vel_w

    @command_vel_w.setter
    def command_vel_w(self, value: torch.Tensor) -> None:
        self._velocity_command().vel_w = value

    @property
    def command_dir(self) -> torch.Tensor:  # [N] its direction (rad)
        return self._velocity_command().dir

    @command_dir.setter
    def command_dir(self, value: torch.Tensor) -> None:
        self._velocity_command().dir = value

    def _velocity_command(self):
        if self.commands.velocity is None:
            raise LapWarpError("the task has no planar velocity command (commands: a planar_velocity term)")
        return self.commands.velocity

    @property
    def foot_forces(self) -> torch.Tensor:  # [N, feet]: normal contact force of each foot (N)
        return self.robot.foot_forces

    # ------------------------------------------------------------------- step
    def step(self, raw_action: torch.Tensor):
        """Advance every world by one control step; returns (obs, reward, done, extras)."""
        self.raw_action = raw_action
        self.rewards.before_step()  # the terms that read the state the step starts from
        for term, robot in self._input_terms:  # the state acted on
            inputs = {"phase": self.phase, "joint_pos": robot.joint_pos, "joint_vel": robot.joint_vel}
            term.set_inputs(**{name: inputs[name] for name in term.inputs})
        self.applied_action = self.action_term(raw_action)
        self.actuated = self.events.actuate(self.applied_action)  # through latency, motor strength
        self.sim.ctrl.copy_(self.actuated)
        self.sim.step()
        self._refresh_bodies()

        self.episode_length_buf += 1
        self.episode_steps += 1
        self.phase = (self.phase + 1) % self.cycle_length
        self.nonfinite = ~(torch.isfinite(self.sim.qpos).all(1) & torch.isfinite(self.sim.qvel).all(1))
        # A world that ran out of constraint rows has dropped some: its state is not to be trusted.
        self.capacity_overflow = self.sim.world_overflow()
        invalid = self.nonfinite | self.capacity_overflow
        self.terminated = self.check_terminations() | invalid
        self.time_out = ((self.episode_length_buf >= self.max_episode_length) | self.terminations.time_out) \
            & ~self.terminated
        reward = self.rewards.compute(valid=~invalid)
        done = self.terminated | self.time_out
        self._record_episodes(done)
        self.commands.step()  # after the rewards, which judge the command the policy acted on
        self.events.step()
        self.reset_worlds(done)
        self._refresh_bodies()
        obs = self.compute_observations()

        self._steps += 1
        if self._steps % self.cfg.env.capacity_check_interval == 0:
            self.sim.check_capacity(worlds=False)  # overflowed worlds are reset above
        return obs, reward, done, {"time_outs": self.time_out}

    def set_training_progress(self, fraction: float) -> dict[str, float]:
        """Tell the action terms that follow training (a decaying guidance) where it is,
        as a fraction of its budget; returns their states (e.g. ``{"guidance": 0.4}``)."""
        states = {}
        for term in progress_terms(self.action_term):
            term.set_progress(fraction)
            states["guidance"] = term.guidance
        return states

    def use_body_kinematics(self) -> None:
        """Keep the body kinematics (``sim.xpos_w``, ``sim.subtree_com``) current after every
        step and reset, for terms that read them (a centre of mass's velocity)."""
        self._needs_refresh = True
        self.sim.refresh_bodies()

    def _refresh_bodies(self) -> None:
        """Hinged bases read body kinematics, which a physics step or a reset leaves behind."""
        if self._needs_refresh:
            self.sim.refresh_bodies()

    def check_terminations(self) -> torch.Tensor:
        """Falls: any of the config's termination terms (``cfg.terminations``)."""
        return self.terminations.compute()

    # ---------------------------------------------------------- observations
    def compute_observations(self) -> TensorDict:
        """The "policy" group, and the "critic" group: the policy's terms and the
        privileged ones (``cfg.observations``), each group clipped as a whole."""
        policy = self.obs_policy.compute()
        critic = torch.cat((policy, self.obs_privileged.compute()), dim=-1) if self.obs_privileged.terms else policy
        clip = self.cfg.observations.clip
        # A diverged world is reset before observation, so these are finite; the
        # clip guards the learner against a state that exploded without NaN.
        return TensorDict(
            {"policy": policy.clamp(-clip, clip), "critic": critic.clamp(-clip, clip)},
            batch_size=[self.num_envs],
        )

    def phase_features(self) -> torch.Tensor:
        angle = (2.0 * math.pi / self.cycle_length) * self.phase.float()
        return torch.stack((torch.sin(angle), torch.cos(angle)), dim=-1)

    def get_observations(self) -> TensorDict:
        return self.compute_observations()

    # ----------------------------------------------------------------- resets
    def reset_all(self, keep_place: bool = True) -> TensorDict:
        """Reset every world; ``keep_place=False`` also puts each back at the
        model's origin (evaluations start from states that depend on the seed alone)."""
        self.reset_worlds(torch.ones(self.num_envs, dtype=torch.bool, device=self.device), keep_place)
        self._refresh_bodies()
        return self.compute_observations()

    def _uniform(self, shape, half_width: float) -> torch.Tensor:
        return (torch.rand(shape, generator=self.generator, device=self.device) * 2.0 - 1.0) * half_width

    def reset_worlds(self, mask: torch.Tensor, keep_place: bool = True) -> None:
        """Reset the worlds where ``mask`` is true; the others are untouched. ``keep_place``:
        each starts where it is in the plane (the start state reads it)."""
        self.curriculum.update(mask)  # from the episodes that end, before the new commands are drawn
        self.episode_length_buf.masked_fill_(mask, 0)
        self.episode_steps.masked_fill_(mask, 0)
        self.keep_place = keep_place
        self.events.reset(mask)  # the start state first, then the others, which may act on it
        self.commands.reset(mask)  # they may read the start (the rod's target is drawn from it)
        self.rewards.reset(mask)

    # ---------------------------------------------------------------- logging
    def _record_episodes(self, done: torch.Tensor) -> None:
        """Accumulate, on the device, the statistics of the episodes that end now."""
        d = done.float()
        steps = self.episode_steps.float()
        outcomes = self.episode_outcomes(done)
        flags = torch.stack((d, d * steps, (self.terminated & ~self.nonfinite & ~self.capacity_overflow).float(),
                             self.time_out.float(), self.nonfinite.float(), self.capacity_overflow.float(),
                             *(d * v.float() for v in outcomes.values())))
        sums = self.rewards.sums * d  # [terms, N]: the ended episodes' sums
        totals = torch.cat((flags.sum(1), (sums * self.rewards.weight_of_row[:, None]).sum(1),
                            (sums / steps.clamp(min=1.0)).sum(1)))
        if self._log_keys is None:
            terms = list(self.rewards.episode_sums)
            self._log_keys = [*_EPISODE_KEYS, *(f"Episode/{k}" for k in outcomes),
                              *(f"Episode_Reward/{name}" for name in terms),
                              *(f"Episode_Metric/{name}_per_step" for name in terms)]
        self._log_totals = totals if self._log_totals is None else self._log_totals + totals

    def episode_outcomes(self, done: torch.Tensor) -> dict[str, torch.Tensor]:
        """A task's own outcomes of the episodes that end now ([N] each, e.g. a
        success), logged as ``Episode/<name>``: their share of the ended episodes."""
        return {}

    def recorded_state(self) -> dict[str, torch.Tensor]:
        """A task's own per-world arrays recorded with each state of a rollout
        (``rollout.npz``; e.g. a target), beside the state itself."""
        return {}

    def pop_episode_log(self) -> dict[str, torch.Tensor]:
        """The statistics since the last call, then start counting afresh:
        ``Rollout/<term>_per_step``, the mean of each term over every world and
        step; ``Curriculum/...``, the curricula's states now; ``Episode*/...``,
        means over the episodes that ended (kept for
        the next call while none has ended, so no mean is of nothing)."""
        log = {f"Rollout/{name}_per_step": mean for name, mean in self.rewards.pop_rollout_means().items()}
        log |= self.curriculum.log()
        totals = self._log_totals
        if totals is None:
            return log
        count = totals[0]  # Episode/count
        if float(count) == 0.0:  # one small host read per log, not per step
            return log
        per_episode = totals / count
        for i, key in enumerate(self._log_keys):
            # Counts stay totals; the rest (falls and time-outs as fractions) are per episode.
            log[key] = totals[i] if key in _COUNT_KEYS else per_episode[i]
        self._log_totals = None
        return log
