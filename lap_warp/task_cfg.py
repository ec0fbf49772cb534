"""The configuration of a task: its whole MDP and its learner, in one tree.

Every field can be set from YAML (``--config``) or the command line
(``--set rewards.task=1.0 env.num_envs=4096``). Variant tasks are built by
functions that return new instances; nothing edits a config after the task
is made.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

from lap_warp.config import merge
from lap_warp.errors import LapWarpError
from lap_warp.mdp.actions import ActionsCfg
from lap_warp.mdp.start_state import start_state
from lap_warp.sim import SimCfg
from lap_warp.sim.robot import RobotCfg
from lap_warp.sim.terrain import TerrainCfg


@dataclass
class EnvCfg:
    num_envs: int = 4096
    episode_length: int = 1000  # control steps per episode (time-out)
    seed: int = 0
    capacity_check_interval: int = 200  # control steps between checks of the contact / row capacities

    # Keys of 0.1.0 that moved: a config naming one is refused with where it went.
    moved_fields: ClassVar[dict[str, str]] = {
        "phase_cycle": "commands.phase, a phase_clock command term (--set commands.phase.func=phase_clock "
                       "commands.phase.params.cycle=80; phase_clock_command(80) in Python)"}


@dataclass
class CommandTermCfg:
    """A command term: a class of ``lap_warp.mdp.commands`` by name, or ``module:attr``, and
    its parameters; drawn at every reset and, with ``resampling_s`` (low, high), again after a
    time drawn from it (s), per world."""

    func: str = ""
    params: dict[str, Any] = field(default_factory=dict)
    resampling_s: tuple[float, float] | None = None


def velocity_command(speed: float = 0.0, direction: float = 0.0, any_direction: bool = False) -> dict:
    """The commands of a task that walks at one planar velocity: ``speed`` (m/s) along
    ``direction`` (rad), or in a direction drawn from the whole circle at each reset."""
    return {"velocity": CommandTermCfg("planar_velocity", {"speed": speed, "direction": direction,
                                                           "any_direction": any_direction})}


def phase_clock_command(cycle: int) -> dict:
    """A gait clock of ``cycle`` control steps (``commands.phase``), for a task whose phase no
    demonstration drives (an expert's)."""
    return {"phase": CommandTermCfg("phase_clock", {"cycle": cycle})}


@dataclass
class ObsTermCfg:
    """One observation term: a function of ``lap_warp.mdp.observations`` by name, or ``module:attr``."""

    func: str = ""
    robot: str = ""  # the task's robot it reads ("": a one-robot task's only robot)
    params: dict[str, Any] = field(default_factory=dict)
    scale: float = 1.0
    clip: float | None = None  # +- after the scale and noise
    noise: float = 0.0  # after the scale: uniform in +- noise, or a gaussian's standard deviation
    noise_type: Literal["uniform", "gaussian"] = "uniform"


def legged_policy_terms() -> dict[str, ObsTermCfg]:
    """What a legged robot's policy sees: base height and orientation, joint
    angles from the standing pose, every velocity of the robot, the command."""
    return {
        "base_height": ObsTermCfg("base_height"),
        "base_quat": ObsTermCfg("base_quat"),
        "joint_pos": ObsTermCfg("joint_pos_rel"),
        "dof_vel": ObsTermCfg("dof_vel"),
        "command": ObsTermCfg("command_velocity"),
    }


@dataclass
class ObservationsCfg:
    """The observation groups as term lists; a term's dimension is its function's."""

    policy: dict[str, ObsTermCfg] = field(default_factory=legged_policy_terms)
    # What the critic sees besides the policy's terms (privileged information).
    privileged: dict[str, ObsTermCfg] = field(
        default_factory=lambda: {"foot_forces": ObsTermCfg("foot_contact_forces")}
    )
    clip: float = 100.0  # +- on each whole group


@dataclass
class TermCfg:
    """A termination term: a function of ``lap_warp.mdp.terminations`` by name, or ``module:attr``."""

    func: str = ""
    robot: str = ""
    params: dict[str, Any] = field(default_factory=dict)
    time_out: bool = False  # true: the episode ends as a time-out (bootstrapped), not as a fall


@dataclass
class RewardTermCfg:
    """A reward term: ``weight * func(task, robot, **params)``, per control step.

    ``func`` is a function (or class) of ``lap_warp.mdp.rewards`` by name, or
    ``module:attr``; "" names the term by its key (a task's ``@reward_term``
    method, or the function of that name). ``robot`` "" is a one-robot task's
    robot, or the mean over the robots of a task of several. A task method of
    the key's name replaces the function (the start-up table says so)."""

    # A bare number where a term is expected is its weight (``--set rewards.task=0.8``).
    scalar_field: ClassVar[str] = "weight"

    func: str = ""
    weight: float = 1.0
    params: dict[str, Any] = field(default_factory=dict)
    robot: str = ""
    # Added after the step's sum is clipped at 0 (``TaskCfg.positive_reward``), as legged_gym adds its
    # termination term: a penalty for falling that the clip would otherwise hide.
    after_clip: bool = False


@dataclass
class StyleCfg:
    """DeepMimic-style pose imitation of a demonstration's gait cycle."""

    demo: str | None = None  # demonstration file; also drives the phase variable (the reward term: "style")


@dataclass
class CurriculumTermCfg:
    """A curriculum term: a class of ``lap_warp.mdp.curricula`` by name, or ``module:attr``, and
    its parameters; updated at every reset."""

    func: str = ""
    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class EventTermCfg:
    """An event term: a class of ``lap_warp.mdp.events`` (or ``lap_warp.mdp.randomization``) by
    name, or ``module:attr``, and its parameters; applied at every reset (``mode`` "reset"), after
    a time drawn from ``interval_s`` (s), per world (``mode`` "interval"), or once for every world
    when the task is made (``mode`` "startup")."""

    func: str = ""
    mode: str = "reset"
    interval_s: tuple[float, float] | None = None
    params: dict[str, Any] = field(default_factory=dict)


def start_state_event(**params) -> dict:
    """The events of a task that starts each episode from the standing pose plus noise
    (``events.start_state``, ``lap_warp.mdp.start_state``): every parameter, the defaults
    but for ``params``, so that the saved config holds them all."""
    defaults = {name: p.default for name, p in inspect.signature(start_state).parameters.items()
                if p.default is not inspect.Parameter.empty}
    unknown = sorted(set(params) - set(defaults))
    if unknown:
        raise LapWarpError(f"start_state_event: unknown parameters {unknown}; its parameters: {sorted(defaults)}")
    return {"start_state": EventTermCfg("start_state", params=defaults | params)}


@dataclass
class RunnerCfg:
    """rsl-rl PPO settings (see lap_warp.learn.rl for how they map onto rsl-rl)."""

    num_steps_per_env: int = 24
    max_iterations: int = 300
    save_interval: int = 50
    hidden_dims: tuple[int, ...] = (256, 256)
    activation: str = "elu"
    obs_normalization: bool = True
    init_std: float = 1.0
    learning_rate: float = 1.0e-3
    schedule: str = "adaptive"
    desired_kl: float = 0.01
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    entropy_coef: float = 0.005
    value_loss_coef: float = 1.0
    max_grad_norm: float = 1.0
    init_at_random_ep_len: bool = True
    # Where rsl-rl's PPO and stable-baselines3's differ, rsl-rl's way by default (the paper preset
    # sets stable-baselines3's; docs/training.md lists what no setting changes).
    privileged_critic: bool = True  # the critic sees the "critic" group (the actor's + privileged terms); False: the actor's
    clipped_value_loss: bool = True  # the value loss clipped about the rollout's values, as the surrogate is
    advantage_per_minibatch: bool = False  # advantages normalised per minibatch, not once per rollout
    log_std: bool = False  # the action std learnt as its log, not itself
    orthogonal_init: bool = False  # orthogonal weights (gain sqrt 2, the actor's output 0.01, the critic's 1), zero biases
    adam_eps: float = 1e-8  # lap_warp.learn.ppo's update only (graph_update or sync_free_update)
    # A learner preset (PRESETS below): its values lie under the config's and the command line's,
    # which still win. "" : the task's own settings.
    preset: str = ""
    paper_rollout: int = 4096  # the paper preset's transitions per update (its table: A1 2 x 2048, H1 and rod 4 x 2048)
    # rsl-rl's PPO update reads the device four times a minibatch; lap_warp.learn.ppo's
    # update, the same algorithm, reads it once an update.
    sync_free_update: bool = False
    # lap_warp.learn.ppo's update with each minibatch step one CUDA graph, and the
    # collection step's policy one too (implies the sync-free update; on the
    # CPU the same steps run eagerly). Kernel launches, not arithmetic, bound
    # rsl-rl's update and policy on a GPU: graphed, training runs at about 0.86
    # of the env-step rate instead of 0.62 (docs/benchmarks.md). False: rsl-rl's own.
    graph_update: bool = True
    # CUDA matmuls in TF32 (10-bit mantissa) instead of fp32, for the large networks' update
    # (the H1's 512 x 512). Off by default: every result in the docs trained in fp32.
    tf32_matmul: bool = False


@dataclass
class EvalCfg:
    """Evaluations during training in the paper's metric (``lap_warp.learn.evaluation``):
    whole episodes of the policy's mean action on worlds of their own."""

    num_envs: int = 256  # worlds, one episode each (0: no evaluation)
    at: tuple[float, ...] = (0.1, 0.25, 0.5, 1.0)  # fractions of the run's iterations
    every: int = 0  # also after every k-th iteration (train.py --eval_every)
    seed_offset: int = 10_000  # the evaluation worlds draw their starts with env.seed + this
    # Tasks with a command term that holds a command (lap_warp.learn.velocity_eval): the
    # command grid's tracking, falls with randomisation off and on, pushes, energy, at the
    # last evaluation point ("final"), at every one ("all") or never ("off").
    velocity: str = "final"
    velocity_skip_s: float = 1.0  # s of each episode's start left out of the tracking and energy
    push_velocity: float = 1.0  # m/s, +- on each planar axis, of the push test's kicks
    push_interval_s: float = 5.0  # s between the push test's kicks
    # Tasks with a terrain (lap_warp.learn.terrain_eval): the share of episodes that cross their
    # cell without a fall per terrain type and level, and the climbing share, at the last
    # evaluation point ("final"), at every one ("all") or never ("off").
    terrain: str = "final"
    terrain_speed: float = 1.0  # m/s, the forward command the worlds hold there


@dataclass
class TaskCfg:
    env: EnvCfg = field(default_factory=EnvCfg)
    sim: SimCfg = field(default_factory=SimCfg)
    robot: RobotCfg = field(default_factory=RobotCfg)
    # Several robots in one world instead (each model attached with the prefix "<name>/"):
    # the task's robots by name; ``robot`` is then unused.
    robots: dict[str, RobotCfg] = field(default_factory=dict)
    # A one-robot task's ground: None, the robot file's own floor; a grid of sub-terrains
    # (lap_warp.sim.terrain, docs/terrain.md) in its place, which the task keeps as ``task.terrain``.
    terrain: TerrainCfg | None = None
    commands: dict[str, CommandTermCfg] = field(default_factory=velocity_command)
    actions: ActionsCfg = field(default_factory=ActionsCfg)
    observations: ObservationsCfg = field(default_factory=ObservationsCfg)
    rewards: dict[str, RewardTermCfg] = field(default_factory=dict)  # term name -> term (a bare number: its weight)
    monitor: tuple[str, ...] = ()  # reward terms evaluated and logged for every episode, their weight 0 or not
    # The step's summed reward clipped at 0 from below (legged_gym's only_positive_rewards): where
    # penalties outweigh the task terms (a policy that cannot walk yet), ending the episode early
    # would pay otherwise.
    positive_reward: bool = False
    terminations: dict[str, TermCfg] = field(default_factory=dict)  # falls: any term true ends the episode
    style: StyleCfg = field(default_factory=StyleCfg)
    # The start state (``start_state_event``) and randomisation, e.g. start_state_event() |
    # {"friction": EventTermCfg("foot_friction", params={"scale_range": [0.7, 1.3]}),
    #  "push": EventTermCfg("push_base", "interval", (10.0, 15.0), {"velocity": 0.5})}.
    events: dict[str, EventTermCfg] = field(default_factory=start_state_event)
    # e.g. {"speed": CurriculumTermCfg("command_range", {"start": 0.33})}: the command's range widens with tracking.
    curriculum: dict[str, CurriculumTermCfg] = field(default_factory=dict)
    runner: RunnerCfg = field(default_factory=RunnerCfg)
    eval: EvalCfg = field(default_factory=EvalCfg)

    moved_fields: ClassVar[dict[str, str]] = {
        "init_state": "events.start_state.params, the start state's event term (e.g. "
                      "--set events.start_state.params.joint_pos_noise=0.05; start_state_event(...) in Python)"}


def randomization_events(position: bool = False) -> dict[str, EventTermCfg]:
    """The randomisation of a velocity task (``lap_warp.mdp.randomization``; docs/training.md,
    "Randomisation", says whose each default is): contact friction, added base mass and a
    centre-of-mass offset drawn once per world at start-up; motor strength (torque tasks)
    or PD gains (``position``) and an action latency of 0 to 2 control steps drawn at every
    reset; a push of up to 1 m/s every 8 to 15 s."""
    events = {
        "friction": EventTermCfg("contact_friction", "startup", params={"friction_range": [0.5, 1.25]}),
        "base_mass": EventTermCfg("base_mass", "startup", params={"added_range": [-1.0, 1.0]}),
        "base_com": EventTermCfg("base_com", "startup",
                                 params={"offset_range": [[-0.025, 0.025], [-0.025, 0.025], [-0.03, 0.03]]}),
    }
    if position:
        events["pd_gains"] = EventTermCfg("pd_gains", params={"kp_scale_range": [0.9, 1.1],
                                                              "kd_scale_range": [0.9, 1.1]})
    else:
        events["motor_strength"] = EventTermCfg("motor_strength", params={"scale_range": [0.9, 1.1]})
    events["latency"] = EventTermCfg("action_latency", params={"steps_range": [0, 2]})
    events["push"] = EventTermCfg("push_base", "interval", (8.0, 15.0), {"velocity": 1.0})
    return events


PAPER_WORLDS, PAPER_MINIBATCH = 16, 64


def paper_preset(cfg: TaskCfg) -> dict:
    """stable-baselines3's PPO defaults as the paper ran them: ``paper_rollout`` transitions per
    update (16 worlds x paper_rollout / 16 steps), 10 epochs of minibatches of 64, Adam at a
    constant 3e-4 (eps 1e-5), clip 0.2, GAE 0.95, gamma 0.99, no entropy bonus, value
    coefficient 0.5, gradient norm 0.5, tanh, normalised observations, a critic that sees what
    the actor sees, orthogonal initialisation, a learnt log-std from std 1, episodes started at
    step 0. The network sizes stay the task's (the paper's for the A1, H1 and rod tasks)."""
    rollout = cfg.runner.paper_rollout
    return {
        "env": {"num_envs": PAPER_WORLDS},
        "runner": {
            "num_steps_per_env": max(1, rollout // PAPER_WORLDS), "num_mini_batches": max(1, rollout // PAPER_MINIBATCH),
            "num_learning_epochs": 10, "learning_rate": 3e-4, "schedule": "fixed", "clip_param": 0.2,
            "lam": 0.95, "gamma": 0.99, "entropy_coef": 0.0, "value_loss_coef": 0.5, "max_grad_norm": 0.5,
            "activation": "tanh", "obs_normalization": True, "init_std": 1.0, "privileged_critic": False,
            "clipped_value_loss": False, "advantage_per_minibatch": True, "log_std": True, "orthogonal_init": True,
            "adam_eps": 1e-5, "init_at_random_ep_len": False,
        },
    }


PRESETS = {"paper": paper_preset}


def configured(cfg: TaskCfg, updates: list[dict]) -> TaskCfg:
    """``cfg`` with ``updates`` merged in order, over the values of the preset that the result names
    (``runner.preset``): the preset fills what the updates leave, so a value set by hand wins."""
    merged = cfg
    for update in updates:
        merged = merge(merged, update)
    name = merged.runner.preset
    if not name:
        return merged
    if name not in PRESETS:
        raise LapWarpError(f"unknown runner.preset '{name}': valid presets are {sorted(PRESETS)} "
                           "(or '' for the task's own settings)")
    out = merge(cfg, PRESETS[name](merged))
    for update in updates:
        out = merge(out, update)
    return out
