"""The paper's claims, each decided by a stated test on the grid's final (or earlier) evaluations.

Every comparison of two methods is an exact two-sided permutation test of the difference of their
seeds' means (``lap_warp.reproduce.stats``); the p-values of all the comparisons of one report form
one family, Holm-corrected. A claim is "confirmed" or "contradicted" only where its corrected
p < 0.05, and "inconclusive" otherwise, with the difference's 95 % bootstrap CI shown. Two claims
are not comparisons of methods and say their own rule: C1 (the PCA of each demo: the share of
torque variance at the prior's latent size against the 97 % its report targets) and C7 (the
prior's policies against their expert's return: "not capped" where the CI of their mean lies above
it; "contradicted" only where the prior stays at or below it while PPO's CI lies above it and PPO
beats the prior by the test).

Learning speed (C2's sample-efficiency half) is scored on the evaluation points every run has
(10, 25, 50 and 100 % of the budget): the normalised area under the task-return curve (the
trapezoid over those points divided by the span, 0.9: the curve's mean return), and the env steps
and training seconds to the first evaluation that walks; a run that never walks counts its whole
budget, a lower bound on its time.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from lap_warp.paths import resolve_path
from lap_warp.reproduce import groups as g
from lap_warp.reproduce import stats
from lap_warp.tools import report

PCA_REPORTS = (("A1 torques", "robots/a1/prior_decoder.json"), ("H1 torques", "robots/h1/prior_decoder.json"),
               ("half-cheetah", "robots/halfcheetah/prior_decoder.json"), ("ant", "robots/ant/prior_decoder.json"),
               ("humanoid", "robots/humanoid/prior_decoder.json"))
# The robots whose four (or, for a Gymnasium system, three) methods are compared, at their budgets.
ROBOTS = ((" (A1)", "main", "a1_flat", ("2M", "4096x300"), True),
          (" (H1)", "h1", "h1_walk", ("5M", "4096x300"), True),
          *((f" ({s})", "gym", s, ("4096x30", "4096x300", "4096x1000"), False) for s in g.GYM_SYSTEMS))
BEYOND_GRID = ("4096x1000",)  # budgets some systems ran beyond the grid: rows only where they did
SENSITIVITY_BAND = 0.1  # C6: within 10 % of the default setting's mean
METHOD_NAMES = {"": "PPO", "_style": "PPO+style", "_latent": "latent", "_latent_style": "latent+style"}


def final_eval(run: dict) -> dict | None:
    evals = run.get("evals") or []
    return max(evals, key=lambda e: e["iteration"]) if evals else None


def runs_of(tables: dict, group: str, budget: str, label: str) -> list[dict]:
    return [r for r in tables.get((group, budget), {"runs": []})["runs"] if r["task"] == label]


def final_values(tables: dict, group: str, budget: str, label: str, key: str = "task_return",
                 scale: float = 1.0) -> list[float]:
    """Each seed's figure at its final evaluation (seeds without it left out)."""
    values = [e.get(key) for r in runs_of(tables, group, budget, label) if (e := final_eval(r))]
    return [scale * v for v in values if v is not None]


def _ran(tables: dict, group: str, budget: str, base: str) -> bool:
    return any(runs_of(tables, group, budget, base + s) for s in g.METHOD_SUFFIXES)


def expert_return(system: str) -> float | None:
    """The return of the expert that recorded ``system``'s demo (C7's line), or None if it has none yet."""
    demo = resolve_path(f"robots/{system}/run_demo.npz")
    if not demo.exists():
        return None
    return float(json.loads(str(np.load(demo)["metadata"]))["expert_return"])


@dataclass
class Row:
    """One comparison: a's seeds against b's, the claim holding where a - b has ``sign``'s sign
    (0: the claim is that they do not differ, C6)."""

    claim: str
    budget: str
    a: str
    b: str
    a_values: list[float]
    b_values: list[float]
    sign: int = 1
    spec: str = ".1f"
    versions: tuple[str, ...] = ()  # the code versions of the runs, where the row must come from one (untangling)
    test: stats.Comparison | None = field(default=None, init=False)
    p_holm: float = field(default=float("nan"), init=False)

    def __post_init__(self):
        self.test = stats.compare(self.a_values, self.b_values)

    @property
    def mixed(self) -> bool:
        """Runs of more than one code version (or of one not recorded): not tested, not in the family."""
        return len(self.versions) > 1 or "unknown" in self.versions

    @property
    def verdict(self) -> str:
        if self.test is None:
            return "not run"
        if self.mixed:
            return f"not decided: runs of {len(self.versions)} code versions ({', '.join(self.versions)})"
        if self.sign:
            return stats.verdict(self.test.diff, self.p_holm, self.sign)
        # C6: a significant difference beyond the band contradicts; the difference's CI inside the band
        # (an equivalence test by CI inclusion) confirms.
        band = SENSITIVITY_BAND * abs(self.test.b.mean)
        if self.p_holm < stats.ALPHA and abs(self.test.diff) > band:
            return "contradicted"
        lo, hi = self.test.ci
        return "confirmed" if -band <= lo and hi <= band else "inconclusive"

    def cells(self) -> list[str]:
        t, s = self.test, self.spec
        a = f"{self.a} {stats.fmt_summary(t.a if t else stats.summarise(self.a_values), s)}"
        b = f"{self.b} {stats.fmt_summary(t.b if t else stats.summarise(self.b_values), s)}"
        if t is None:
            return [self.claim, self.budget, a, b, "-", "-", "-", self.verdict]
        diff = f"{t.diff:+{s}}" + ("" if math.isnan(t.ci[0]) else f" {stats.fmt_ci(t.ci, s)}")
        holm = "-" if self.mixed else stats.fmt_p(self.p_holm)
        return [self.claim, self.budget, a, b, diff, f"{stats.fmt_p(t.p)} (≥ {stats.fmt_p(t.p_min)})", holm,
                self.verdict]


COMPARISON_HEAD = ["| claim | budget | a: mean ± sd (seeds) | b: mean ± sd (seeds) | a − b [95 % CI] | "
                   "p (least possible) | Holm p | verdict |", "|---|---|---|---|---|---|---|---|"]


def _row(claim, budget, tables, group, label_a, label_b, name_a, name_b, key="task_return", scale=1.0,
         sign=1) -> Row:
    return Row(claim, budget, name_a, name_b, final_values(tables, group, budget, label_a, key, scale),
               final_values(tables, group, budget, label_b, key, scale), sign)


def final_rows(tables: dict) -> list[Row]:
    """C2 to C6 on the final evaluations' task return (C5: success share, %)."""
    rows = []
    for robot, group, base, budgets, has_style_ppo in ROBOTS:
        for budget in budgets:
            if budget in BEYOND_GRID and not _ran(tables, group, budget, base):
                continue
            rows.append(_row(f"C2 latent beats PPO{robot}", budget, tables, group, base + "_latent", base,
                             "latent", "PPO"))
            rows.append(_row(f"C3 style improves latent{robot}", budget, tables, group, base + "_latent_style",
                             base + "_latent", "latent+style", "latent"))
            if has_style_ppo:
                rows.append(_row(f"C3 style improves PPO{robot}", budget, tables, group, base + "_style", base,
                                 "PPO+style", "PPO"))
    for base in g.TRANSFER:
        rows.append(_row(f"C4 transfer ({base})", "2M", tables, "transfer", base + "_latent", base, "latent", "PPO"))
    for budget in ("3M", "4096x300"):
        for other in ("", "_style", "_latent"):
            rows.append(_row(f"C5 only latent+style succeeds (rod, success %, vs {METHOD_NAMES[other]})", budget,
                             tables, "rod", "a1x2_rod_latent_style", "a1x2_rod" + other, "latent+style",
                             METHOD_NAMES[other], "success_share", 100.0))
    default = final_values(tables, "main", "2M", "a1_flat_latent")
    for label in ([f"w={w:g}" for w in g.RESIDUAL_WEIGHTS if w not in (0.0, g.DEFAULT_WEIGHT)]
                  + [f"latent={k}" for k in g.LATENT_SIZES if k != g.DEFAULT_LATENT]):
        rows.append(Row(f"C6 robust to w and latent size (within {SENSITIVITY_BAND:.0%})", "2M", label,
                        "w=0.1, latent=6", final_values(tables, "sensitivity", "2M", label), default, sign=0))
    return rows


def auc(run: dict) -> float:
    """The task return's trapezoid over the evaluation points of report.POINTS, over their span (nan
    where a point is missing)."""
    evals = [report.eval_at(run, p) for p in report.POINTS]
    if any(e is None or e.get("task_return") is None for e in evals):
        return float("nan")
    y = np.array([e["task_return"] for e in evals])
    x = np.array(report.POINTS)
    return float(np.sum((y[1:] + y[:-1]) / 2 * np.diff(x)) / (x[-1] - x[0]))


def to_walk(run: dict, key: str) -> float:
    """``key`` (env_steps, train_time_s) at the first walking evaluation, or at the last one if none walks."""
    e = report.first_walk(run) or final_eval(run)
    return float("nan") if e is None or e.get(key) is None else float(e[key])


def speed_rows(tables: dict) -> list[Row]:
    """Latent against PPO in learning speed, at the budgets whose runs have the four evaluation points."""
    rows = []
    for robot, group, base, budgets, legged in ROBOTS:
        for budget in budgets:
            latent, ppo = (runs_of(tables, group, budget, base + s) for s in ("_latent", ""))
            if not (latent and ppo) or any(math.isnan(auc(r)) for r in latent + ppo):
                continue
            rows.append(Row(f"C2 faster: mean return over the budget{robot}", budget, "latent", "PPO",
                            [auc(r) for r in latent], [auc(r) for r in ppo]))
            if not legged:
                continue
            walking = " and ".join(f"{sum(1 for r in rs if report.first_walk(r))} of {len(rs)}" for rs in (latent, ppo))
            for key, what, scale, spec in (("env_steps", "M env steps", 1e-6, ".2f"),
                                           ("train_time_s", "training s", 1.0, ".0f")):
                row = Row(f"C2 faster: {what} to walk{robot} ({walking} walk)", budget, "latent", "PPO",
                          [scale * to_walk(r, key) for r in latent], [scale * to_walk(r, key) for r in ppo], sign=-1)
                row.spec = spec
                rows.append(row)
    return rows


@dataclass
class CapRow:
    """C7: the prior's policies (``prior``) against their expert's return, with PPO's beside them; the
    test of the prior against PPO is a Row of the family."""

    system: str
    budget: str
    method: str
    expert: float
    versus_ppo: Row

    @property
    def verdict(self) -> str:
        t = self.versus_ppo.test
        prior = t.a if t else stats.summarise(self.versus_ppo.a_values)
        if prior is None:
            return "not run"
        if prior.ci[0] > self.expert:
            return "not capped"
        if t and t.b.ci[0] > self.expert and prior.ci[1] <= self.expert and \
                stats.verdict(t.diff, self.versus_ppo.p_holm) == "contradicted":
            return "contradicted"
        return "inconclusive"

    def cells(self) -> list[str]:
        t, row = self.versus_ppo.test, self.versus_ppo
        prior = t.a if t else stats.summarise(row.a_values)
        ppo = t.b if t else stats.summarise(row.b_values)
        return [self.system, self.budget, self.method, f"{self.expert:.1f}",
                f"{stats.fmt_summary(prior)} {stats.fmt_ci(prior.ci) if prior else ''}".strip(),
                f"{stats.fmt_summary(ppo)} {stats.fmt_ci(ppo.ci) if ppo else ''}".strip(),
                "-" if t is None else stats.fmt_p(row.p_holm), self.verdict]


CAP_HEAD = ["| system | budget | prior's method | expert | prior: mean ± sd (seeds) [95 % CI] | "
            "PPO: mean ± sd (seeds) [95 % CI] | prior vs PPO, Holm p | verdict |", "|---|---|---|---:|---|---|---|---|"]


def cap_rows(tables: dict, final: list[Row]) -> list[CapRow]:
    """C7 for every Gymnasium system with an expert, at each budget that has run; latent against PPO
    is C2's row, latent+style against PPO a row of its own (returned in ``CapRow.versus_ppo``)."""
    out = []
    for system in g.GYM_SYSTEMS:
        expert = expert_return(system)
        if expert is None:
            continue
        for budget in ("4096x30", "4096x300", "4096x1000"):
            if budget in BEYOND_GRID and not _ran(tables, "gym", budget, system):
                continue
            for suffix in ("_latent", "_latent_style"):
                method = METHOD_NAMES[suffix]
                same = [r for r in final if r.claim == f"C2 latent beats PPO ({system})" and r.budget == budget]
                row = same[0] if suffix == "_latent" and same else _row(
                    f"C7 {system}, {method} vs PPO", budget, tables, "gym", system + suffix, system, method, "PPO")
                out.append(CapRow(system, budget, method, expert, row))
    return out


def pca_rows() -> list[str]:
    """C1: per committed prior, the share of its demo's variance in as many principal components as
    the prior's latent size (half the action size), against the report's target."""
    rows = ["| system | actions | latent size | variance in that many components | components for the target | "
            "verdict |", "|---|---:|---:|---:|---:|---|"]
    for name, path in PCA_REPORTS:
        p = resolve_path(path)  # the project's files, wherever the command runs from
        if not p.exists():
            continue
        data = json.loads(p.read_text())
        pca, latent = data.get("pca", {}), data.get("latent_dim")
        cumulative, target = pca.get("cumulative", []), pca.get("target", 0.97)
        if not cumulative or not latent:
            continue
        share = cumulative[min(latent, len(cumulative)) - 1]
        verdict = "confirmed" if share >= target else f"contradicted (below {target:.0%})"
        rows.append(f"| {name} | {len(cumulative)} | {latent} | {share:.1%} | {pca.get('components_for_target')} "
                    f"(target {target:.0%}) | {verdict} |")
    return rows


def run_versions(runs: list[dict]) -> tuple[str, ...]:
    """The code versions that trained ``runs`` (each piece's of a continued run; 'unknown' where one
    did not record it)."""
    return tuple(sorted({part.strip() for r in runs for part in str(r.get("commit") or "unknown").split(" + ")}))


# Where C2's runs are in the untangling groups: (group, budget, latent's label, PPO's label), by setting
# (the seeds group's are its own C2 rows).
C2_SOURCES = {
    "16 worlds": ("worlds", "2M", "a1_flat_latent n=16", "a1_flat n=16"),
    "64 worlds": ("worlds", "2M", "a1_flat_latent n=64", "a1_flat n=64"),
    "512 worlds": ("seeds", "2M", "a1_flat_latent", "a1_flat"),
    "4096 worlds": ("worlds", "2M", "a1_flat_latent n=4096", "a1_flat n=4096"),
    "29.5M steps (4096x300)": ("seeds", "4096x300", "a1_flat_latent", "a1_flat"),
    "paper preset": ("optimiser", "2M", "a1_flat_latent paper", "a1_flat paper"),
}
# One factor at a time, the others held: its levels (keys of C2_SOURCES; the first is the reference).
FACTORS = (("worlds", "2M env steps, rsl-rl's settings", ("512 worlds", "16 worlds", "64 worlds", "4096 worlds")),
           ("budget", "4096 worlds, rsl-rl's settings", ("4096 worlds", "29.5M steps (4096x300)")),
           ("optimiser", "2M env steps, 16 worlds", ("16 worlds", "paper preset")))
LEVEL_NAMES = {"4096 worlds": "2M steps", "16 worlds": "rsl-rl's settings"}  # a level's name in a factor other than worlds


def _versioned(claim: str, budget: str, tables: dict, group: str, label_a: str, label_b: str, name_a: str,
               name_b: str, key: str = "task_return", scale: float = 1.0) -> Row:
    """a's runs against b's, both of one group and budget, with the code versions that made them."""
    versions = run_versions(runs_of(tables, group, budget, label_a) + runs_of(tables, group, budget, label_b))
    return Row(claim, budget, name_a, name_b, final_values(tables, group, budget, label_a, key, scale),
               final_values(tables, group, budget, label_b, key, scale), versions=versions)


def seeds_rows(tables: dict) -> list[Row]:
    """C2, C3 and C5 again on the seeds group's runs: 10 seeds for the A1 at 2M, 5 elsewhere, one code version."""
    rows = []
    for robot, base, budgets in ((" (A1)", "a1_flat", ("2M", "4096x300")), (" (H1)", "h1_walk", ("5M",))):
        for budget in budgets:
            for claim, a, b in (("C2 latent beats PPO", "_latent", ""),
                                ("C3 style improves latent", "_latent_style", "_latent"),
                                ("C3 style improves PPO", "_style", "")):
                rows.append(_versioned(f"{claim}{robot}, seeds", budget, tables, "seeds", base + a, base + b,
                                       METHOD_NAMES[a], METHOD_NAMES[b]))
    for other in ("", "_style", "_latent"):
        rows.append(_versioned(f"C5 only latent+style succeeds (rod, success %, vs {METHOD_NAMES[other]}), seeds",
                               "3M", tables, "seeds", "a1x2_rod_latent_style", "a1x2_rod" + other, "latent+style",
                               METHOD_NAMES[other], "success_share", 100.0))
    return rows


def c2_levels(tables: dict, seeds: list[Row]) -> dict[str, Row]:
    """C2 (latent against PPO, A1) at each setting of C2_SOURCES; the 512-world one is the seeds group's row."""
    seeds_c2 = {r.budget: r for r in seeds if r.claim == "C2 latent beats PPO (A1), seeds"}
    return {level: seeds_c2[budget] if group == "seeds" else
            _versioned(f"C2 latent beats PPO (A1), {level}", budget, tables, group, latent, ppo, "latent", "PPO")
            for level, (group, budget, latent, ppo) in C2_SOURCES.items()}


@dataclass
class FactorRow:
    """Whether one factor changes C2: C2's verdict at each of its levels (the others held), and the
    change of latent - PPO from the first level to each other, with its bootstrap CI."""

    factor: str
    held: str
    levels: list[tuple[str, Row]]

    @property
    def versions(self) -> tuple[str, ...]:
        return tuple(sorted({v for _, row in self.levels for v in row.versions}))

    @property
    def verdict(self) -> str:
        missing = [name for name, row in self.levels if row.test is None]
        if missing:
            return f"not run ({', '.join(missing)})"
        if len(self.versions) > 1 or "unknown" in self.versions:
            return f"not decided: runs of {len(self.versions)} code versions"
        verdicts = {row.verdict for _, row in self.levels}
        if {"confirmed", "contradicted"} <= verdicts:
            return "changes C2 (confirmed at one level, contradicted at another)"
        if len(verdicts) == 1 and verdicts != {"inconclusive"}:
            return f"does not change C2 ({verdicts.pop()} at every level)"
        return "undecided (C2 inconclusive at some level)"

    def cells(self) -> list[str]:
        at, changes = [], []
        (_, ref), *others = self.levels
        for name, row in self.levels:
            t = row.test
            at.append(f"{name}: " + ("not run" if t is None else
                                     f"{t.diff:+.1f} {stats.fmt_ci(t.ci)} ({t.a.n} v {t.b.n}), {row.verdict}"))
        for name, row in others:
            if ref.test is None or row.test is None:
                changes.append(f"{name}: -")
                continue
            change, ci = stats.change_of_difference(ref.a_values, ref.b_values, row.a_values, row.b_values)
            changes.append(f"{name}: {change:+.1f} {stats.fmt_ci(ci)}")
        return [self.factor, self.held, "; ".join(at), "; ".join(changes), self.verdict]


FACTOR_HEAD = ["| factor | held fixed | C2 at each level: latent − PPO [95 % CI] (seeds), verdict | "
               "change of latent − PPO from the first level [95 % CI] | verdict |", "|---|---|---|---|---|"]


def factor_rows(levels: dict[str, Row]) -> list[FactorRow]:
    return [FactorRow(factor, held, [(name if factor == "worlds" else LEVEL_NAMES.get(name, name), levels[name])
                                     for name in names]) for factor, held, names in FACTORS]


@dataclass
class Claims:
    final: list[Row]
    speed: list[Row]
    caps: list[CapRow]
    seeds: list[Row] = field(default_factory=list)
    levels: dict[str, Row] = field(default_factory=dict)

    @property
    def factors(self) -> list[FactorRow]:
        return factor_rows(self.levels)

    @property
    def family(self) -> list[Row]:
        """Every distinct comparison, once (C7's latent rows are C2's; a C2 setting shared by two factors,
        or the seeds group's, is one row)."""
        seen, out = set(), []
        for row in [*self.final, *self.speed, *(c.versus_ppo for c in self.caps), *self.seeds, *self.levels.values()]:
            if id(row) not in seen:
                seen.add(id(row))
                out.append(row)
        return out


def decide(tables: dict) -> Claims:
    """Every claim's rows, their p-values Holm-corrected as one family."""
    final, seeds = final_rows(tables), seeds_rows(tables)
    claims = Claims(final, speed_rows(tables), cap_rows(tables, final), seeds, c2_levels(tables, seeds))
    tested = [r for r in claims.family if r.test is not None and not math.isnan(r.test.p) and not r.mixed]
    for row, p in zip(tested, stats.holm([r.test.p for r in tested]) if tested else []):
        row.p_holm = float(p)
    return claims


def _table(head: list[str], rows) -> str:
    return "\n".join(head + ["| " + " | ".join(r.cells()) + " |" for r in rows])


def tables_of(tables: dict) -> dict[str, str]:
    """The claims' markdown by name: C1, the comparisons (C2 to C6), learning speed, C7, and the rules
    (with the number of tests in the family)."""
    claims = decide(tables)
    family = sum(1 for r in claims.family if not math.isnan(r.p_holm))
    levels = [row for row in claims.levels.values() if all(row is not s for s in claims.seeds)]
    return {"C1": "\n".join(pca_rows()), "claims": _table(COMPARISON_HEAD, claims.final),
            "learning speed": _table(COMPARISON_HEAD, claims.speed), "C7": _table(CAP_HEAD, claims.caps),
            "seeds": _table(COMPARISON_HEAD, claims.seeds), "C2 settings": _table(COMPARISON_HEAD, levels),
            "what changes C2": _table(FACTOR_HEAD, claims.factors), "rules": RULES.format(family=family)}


def method_table(tables: dict, rows_of) -> str:
    """Markdown: per overview row and method, the final task return's mean, sample std and bootstrap
    CIs of the mean and the IQM."""
    lines = ["| robot | budget | method | seeds | mean ± sd | 95 % CI of the mean | IQM | 95 % CI of the IQM |",
             "|---|---|---|---:|---|---|---:|---|"]
    for robot, group, budget, labels in rows_of:
        for label in labels:
            s = stats.summarise(final_values(tables, group, budget, label)) if label else None
            if s is None:
                continue
            sd = f"{s.mean:.1f} ± {s.std:.1f}" if s.n > 1 else f"{s.mean:.1f}"
            lines.append(f"| {robot} | {budget} | {label} | {s.n} | {sd} | {stats.fmt_ci(s.ci)} | {s.iqm:.1f} | "
                         f"{stats.fmt_ci(s.iqm_ci)} |")
    return "\n".join(lines)


UNTANGLING = """\
The seeds, worlds and optimiser groups untangle what changed C2 (`lap_warp.reproduce.groups`): the
A1's PPO and latent at 2M env steps on 16, 64, 512 and 4096 worlds (rsl-rl's settings), at 4096
worlds for 2M and 29.5M steps, and at 16 worlds with rsl-rl's settings and the paper's
(stable-baselines3's, the `paper` preset). A row decides only on runs of one code version; its tests
join the family of the rows above. A factor *changes C2* where C2 is confirmed at one of its levels
and contradicted at another, *does not change C2* where every level has the same decided verdict;
otherwise it is *undecided*. The change of latent − PPO between levels, with its bootstrap CI, is a
description, not a test."""


RULES = f"""\
Each comparison: a's and b's final evaluations (C5: the rod's success share, %; the learning-speed
rows: the measure named), mean ± sample std (ddof 1) over seeds; a − b with its 95 % bootstrap CI
(percentile, {stats.RESAMPLES} resamples); p of an exact two-sided permutation test of the difference of
means, with the least p the seeds can give (3 against 3: 0.10; 5 against 5: 0.008), and Holm's
correction across every comparison of the report ({{family}} tests). *confirmed* or *contradicted* only
where the Holm p < {stats.ALPHA}; otherwise *inconclusive*. C6 compares each setting with the default
(w = 0.1, latent size 6): *contradicted* where they differ by the test and by more than
{SENSITIVITY_BAND:.0%} of the default's mean, *confirmed* where the difference's CI lies within that band.
C7: *not capped* where the CI of the prior's mean lies above the expert's return; *contradicted* only
where the prior's CI stays at or below it while PPO's lies above it and PPO beats the prior by the
test; otherwise *inconclusive*. C1: *confirmed* where the prior's latent size holds the target share
of its demo's torque variance (PCA report, `robots/*/prior_decoder.json`)."""


def section(tables: dict) -> str:
    """The report's claims section: C1, the comparisons, learning speed, C7 and the rules."""
    t = tables_of(tables)
    return (f"C1, few components explain the demo's torques (the prior's PCA reports):\n\n{t['C1']}\n\n"
            f"C2 to C6, final evaluations:\n\n{t['claims']}\n\nLearning speed, C2's sample-efficiency half "
            f"(latent against PPO):\n\n{t['learning speed']}\n\nC7, the prior does not cap the agent at its "
            f"expert's return:\n\n{t['C7']}\n\n{UNTANGLING}\n\nC2, C3 and C5 on the seeds group (10 seeds for "
            f"the A1 at 2M, 5 elsewhere):\n\n{t['seeds']}\n\nC2 on the A1 at the other settings of the worlds, "
            f"budget and optimiser groups:\n\n{t['C2 settings']}\n\nWhat changes C2:\n\n{t['what changes C2']}"
            f"\n\n{t['rules']}")
