"""The paper's grid as jobs: one training (or cloning) run per job, grouped as the paper's results are.

The paper's groups do not overlap: a setting that another group already runs
(the default w = 0.1 and latent size 6, the default style weight 0.33) is run
once, by ``main``, and the other group's tables read it from there.

Three groups untangle what changed the paper's C2 (docs/results.md), and are
meant to run together, in one code version: ``seeds`` runs the methods of
``main`` (its four A1 methods), ``h1`` and ``rod`` again with more seeds, so
that no verdict pools runs of two versions of the code; ``worlds`` runs the
A1's PPO and latent at 2M env steps on other numbers of worlds (512 is
``seeds``'s); ``optimiser`` runs them with the paper's learner (the ``paper``
preset, lap_warp.task_cfg) at 16 worlds, where ``worlds`` has today's. The
claims read each comparison's runs from these groups and refuse to pool runs
of two commits (lap_warp.reproduce.claims).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from lap_warp.paths import resolve_path

PAPER_GROUPS = ("main", "transfer", "sensitivity", "style", "position", "h1", "rod", "gym", "seeds", "optimiser",
                "worlds")
UNTANGLING = ("seeds", "optimiser", "worlds")  # the groups that rerun the paper's, in one code version
# Beyond the paper, run with --only: policies meant to leave simulation (velocity commands with
# randomisation, rough terrain), judged by the velocity and terrain evaluations as well.
DEPLOY_GROUPS = ("velocity", "rough")
GROUPS = PAPER_GROUPS + DEPLOY_GROUPS

# The budgets: the paper's env steps at 512 worlds (the A1's 2M, the H1's 5M, the rod's 3M),
# and the trainer's defaults (4096 worlds x 300 iterations).
PAPER_WORLDS = 512
DEFAULTS = dict(num_envs=4096, max_iterations=300)
MAIN_SEEDS, SEEDS = (0, 1, 2, 3, 4), (0, 1, 2)

A1_METHODS = ("a1_flat", "a1_flat_style", "a1_flat_latent", "a1_flat_latent_style")
A1_BASELINES = ("a1_flat_reftorque_style", "a1_flat_resrl_style")
BC_TASK = "a1_flat_style"  # behavioural cloning: its demo, observations and network
TRANSFER = ("a1_flat_x2", "a1_flat_x3", "a1_flat_x4", "a1_anydir")
METHOD_SUFFIXES = ("", "_style", "_latent", "_latent_style")
RESIDUAL_WEIGHTS = (0.0, 0.1, 0.3, 0.5, 0.7, 1.0)
LATENT_SIZES = (1, 2, 4, 6, 8, 12)
DEFAULT_WEIGHT, DEFAULT_LATENT = 0.1, 6
STYLE_WEIGHTS = (0.1, 0.33, 0.5, 0.7)
DEFAULT_STYLE_WEIGHT = 0.33
A1_DEMO = "robots/a1/trot_demo.npz"
GYM_SYSTEMS = ("halfcheetah", "ant", "humanoid")  # at 4096 x 300 and a tenth of it (4096 x 30)
MORE_SEEDS = tuple(range(10))  # seeds: the A1 at 2M
FIVE_SEEDS = tuple(range(5))  # seeds: the A1 at 4096 x 300, the H1 at 5M, the rod at 3M; optimiser; worlds
C2_TASKS = ("a1_flat", "a1_flat_latent")  # PPO and latent: C2's two methods
WORLDS = (16, 64, 4096)  # worlds at the A1's 2M besides the paper grid's 512 (seeds's)
PAPER_PRESET = "runner.preset=paper"
PAPER_PRESET_WORLDS = 16  # the preset's own (lap_warp.task_cfg.PAPER_WORLDS)
LONG = dict(num_envs=4096, max_iterations=1000)  # the deploy groups' budget: 4096 worlds x 1000 iterations
VELOCITY_RUNS = (("a1_velocity", (0, 1, 2)), ("a1_velocity_latent", (0, 1)), ("a1_velocity_position", (0,)),
                 ("h1_velocity", (0,)))
ROUGH_RUNS = (("a1_rough", (0, 1)), ("a1_rough_perceptive", (0, 1)), ("a1_rough_latent", (0,)))
# The eval points of main's A1 4096 x 300 runs: their 4096 x 50 prefix is a table of the docs.
EVAL_AT_50 = "eval.at=[0.1,0.1667,0.25,0.5,1.0]"

# What a group needs that a command makes; a group whose files are missing is skipped with this advice.
NEEDS = {
    "seeds": (("robots/h1/walk_demo.npz", "robots/h1/prior_decoder.pt", "robots/a1/trot_demo.npz",
               "robots/a1/prior_decoder.pt"), "the H1 and A1 demos and priors (README)"),
    "h1": (("robots/h1/walk_demo.npz", "robots/h1/prior_decoder.pt"),
           "the H1 expert's demo and prior (README: python -m robots.h1.expert, then lap_warp.prior)"),
    "rod": (("robots/a1/trot_demo.npz", "robots/a1/prior_decoder.pt"), "the A1 demo and prior"),
    "velocity": (("robots/a1/prior_decoder.pt",), "the A1 prior (README)"),
    "rough": (("robots/a1/prior_decoder.pt",), "the A1 prior (README)"),
    "gym": (("robots/halfcheetah/run_demo.npz", "robots/halfcheetah/prior_decoder.pt"),
            "the half-cheetah's open-loop demo and prior (python -m robots.halfcheetah.expert, lap_warp.prior)"),
}


@dataclasses.dataclass(frozen=True)
class Job:
    """One run of the grid: ``task`` at ``seed`` with ``overrides``, on a budget."""

    group: str
    budget: str  # the table it belongs to, e.g. "2M" or "4096x300"
    label: str  # its row in that table
    task: str
    seed: int
    num_envs: int
    env_steps: float | None = None
    max_iterations: int | None = None
    overrides: tuple[str, ...] = ()
    learner: str = "ppo"  # or "bc"
    latent_dim: int | None = None  # a prior of this size must be fitted first (sensitivity)

    @property
    def key(self) -> str:
        """Its file name under the output folder: unique in the grid."""
        return f"{self.group}/{self.budget}/{self.label}_s{self.seed}"

    def steps(self, steps_per_env: int = 24) -> float:
        """Its env steps (0 for cloning, which steps no worlds for training)."""
        if self.learner == "bc":
            return 0.0
        return self.env_steps if self.env_steps is not None else self.num_envs * self.max_iterations * steps_per_env


def _paper(group, label, task, seeds, env_steps, **kw) -> list[Job]:
    return [Job(group, f"{env_steps / 1e6:g}M", label, task, s, PAPER_WORLDS, env_steps=env_steps, **kw)
            for s in seeds]


def _defaults(group, label, task, seeds, **kw) -> list[Job]:
    return [Job(group, "4096x300", label, task, s, **DEFAULTS, **kw) for s in seeds]


def prior_path(out: Path, latent_dim: int) -> Path:
    """Where the sensitivity grid's prior of ``latent_dim`` is fitted (the default size is the committed one)."""
    if latent_dim == DEFAULT_LATENT:
        return resolve_path("robots/a1/prior_decoder.pt")
    return out / "priors" / f"a1_latent{latent_dim}.pt"


def group_jobs(group: str, out: Path) -> list[Job]:
    """The jobs of one group."""
    jobs: list[Job] = []
    if group == "main":
        for task in A1_METHODS + A1_BASELINES:
            jobs += _paper(group, task, task, MAIN_SEEDS, 2e6)
        jobs += [Job(group, "2M", "bc", BC_TASK, s, PAPER_WORLDS, learner="bc") for s in MAIN_SEEDS]
        for task in A1_METHODS:
            # Also evaluated after 50 iterations: the 4096 x 50 grid of the docs is these runs' prefix.
            jobs += _defaults(group, task, task, SEEDS, overrides=(EVAL_AT_50,))
    elif group == "transfer":
        for base in TRANSFER:
            for suffix in METHOD_SUFFIXES:
                jobs += _paper(group, base + suffix, base + suffix, SEEDS, 2e6)
    elif group == "sensitivity":
        for w in RESIDUAL_WEIGHTS:
            if w != DEFAULT_WEIGHT:
                jobs += _paper(group, f"w={w:g}", "a1_flat_latent", SEEDS, 2e6,
                               overrides=(f"actions.full_action_weight={w}",))
        for k in LATENT_SIZES:
            if k != DEFAULT_LATENT:
                jobs += _paper(group, f"latent={k}", "a1_flat_latent", SEEDS, 2e6, latent_dim=k,
                               overrides=(f"actions.prior={prior_path(out, k)}",))
    elif group == "style":
        for task in ("a1_flat_style", "a1_flat_latent_style"):
            for ws in STYLE_WEIGHTS:
                if ws != DEFAULT_STYLE_WEIGHT:
                    jobs += _paper(group, f"{task} ws={ws:g}", task, SEEDS, 2e6,
                                   overrides=(f"rewards.task={1 - ws:g}", f"rewards.style={ws:g}"))
    elif group == "position":
        for task in ("a1_flat_position", "a1_flat_position_latent"):
            jobs += _paper(group, task, task, SEEDS, 2e6)
    elif group in ("h1", "rod"):
        base, env_steps = ("h1_walk", 5e6) if group == "h1" else ("a1x2_rod", 3e6)
        for suffix in METHOD_SUFFIXES:
            jobs += _paper(group, base + suffix, base + suffix, SEEDS, env_steps)
            jobs += _defaults(group, base + suffix, base + suffix, SEEDS)
    elif group == "gym":
        from lap_warp.registry import task_names

        for system in GYM_SYSTEMS:  # those in the project whose expert's demo and prior are made
            files = (f"robots/{system}/run_demo.npz", f"robots/{system}/prior_decoder.pt")
            if system not in task_names() or not all(resolve_path(f).exists() for f in files):
                continue
            for suffix in ("", "_latent", "_latent_style"):
                jobs += _defaults(group, system + suffix, system + suffix, SEEDS)
                jobs += [Job(group, "4096x30", system + suffix, system + suffix, s, num_envs=4096, max_iterations=30)
                         for s in SEEDS]
    elif group == "seeds":
        for task in A1_METHODS:
            jobs += _paper(group, task, task, MORE_SEEDS, 2e6)
            jobs += _defaults(group, task, task, FIVE_SEEDS, overrides=(EVAL_AT_50,))
        for base, env_steps in (("h1_walk", 5e6), ("a1x2_rod", 3e6)):
            for suffix in METHOD_SUFFIXES:
                jobs += _paper(group, base + suffix, base + suffix, FIVE_SEEDS, env_steps)
    elif group == "optimiser":
        for task in C2_TASKS:
            jobs += [Job(group, "2M", f"{task} paper", task, s, PAPER_PRESET_WORLDS, env_steps=2e6,
                         overrides=(PAPER_PRESET,)) for s in FIVE_SEEDS]
    elif group == "worlds":
        for n in WORLDS:
            for task in C2_TASKS:
                jobs += [Job(group, "2M", f"{task} n={n}", task, s, n, env_steps=2e6) for s in FIVE_SEEDS]
    elif group in DEPLOY_GROUPS:
        for task, seeds in VELOCITY_RUNS if group == "velocity" else ROUGH_RUNS:
            jobs += [Job(group, "4096x1000", task, task, s, **LONG) for s in seeds]
    else:
        raise ValueError(group)
    return jobs


def missing(group: str) -> str | None:
    """Why ``group`` cannot run here, or None."""
    files, what = NEEDS.get(group, ((), ""))
    absent = [f for f in files if not resolve_path(f).exists()]
    if absent:
        return f"missing {', '.join(absent)}: {what}"
    return None


SMOKE_EPISODE = 10  # control steps: 0.1 s, too short for a fall or a walk to show


def smoke(jobs: list[Job]) -> list[Job]:
    """The plumbing only: the first seed of each row, a few tiny CPU iterations,
    evaluations of 2 worlds over SMOKE_EPISODE-step episodes."""
    tiny = ("runner.num_steps_per_env=4", "eval.num_envs=2", f"env.episode_length={SMOKE_EPISODE}",
            "eval.at=[0.5,1.0]")
    seen, out = set(), []
    for job in jobs:
        if (job.budget, job.label) in seen:
            continue
        seen.add((job.budget, job.label))
        out.append(dataclasses.replace(job, num_envs=job.num_envs if job.learner == "bc" else 4, env_steps=None,
                                       max_iterations=5 if job.learner == "bc" else 2,
                                       overrides=job.overrides + tiny))
    return out
