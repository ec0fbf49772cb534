"""The grid's tables, plots and claims table, from the finished jobs' results.

Every figure is read from the runs' whole-episode evaluations (the paper's
metric: task return of 1000-step episodes of the mean action, fall share);
a row's final figure is each run's last evaluation, mean ± std over seeds.

A grid's compact summary (``OUT/summary.json``: per run its group, budget,
task, seed, sizes, card, commit, date and evaluations, no training curves)
is enough to write the report and its figures again:

    python -m lap_warp.reproduce.summary compact OUT --card "NVIDIA H100 80GB HBM3" --out summary.json
    python -m lap_warp.reproduce.summary report docs/results/paper_grid.json --out docs/results
"""

from __future__ import annotations

import argparse
import json
import tarfile
from pathlib import Path

import numpy as np

from lap_warp.errors import LapWarpError
from lap_warp.paths import resolve_path
from lap_warp.reproduce import groups as g
from lap_warp.tools import report

FINAL_KEYS = (("task_return", "task return", 1.0, ".1f"), ("style_return", "style return", 1.0, ".1f"),
              ("fall_share", "falls %", 100.0, ".1f"), ("success_share", "success %", 100.0, ".1f"),
              ("reached_share", "reached %", 100.0, ".1f"))


def load_results(out: Path, jobs: list[g.Job] = ()) -> dict[tuple[str, str], dict]:
    """Finished runs by (group, budget), each a sweep-like dict with runs labelled by their row,
    the rows in the order of ``jobs`` (the groups' own order)."""
    order = {(j.group, j.budget, j.label): i for i, j in enumerate(jobs)}
    tables: dict[tuple[str, str], dict] = {}
    for path in sorted((out / "runs").rglob("*.json")):
        data = json.loads(path.read_text())
        for run in data["runs"]:
            key = (run["group"], run["budget"])
            tables.setdefault(key, {"meta": data["meta"], "runs": []})["runs"].append(run)
    for (group, budget), data in tables.items():
        data["runs"].sort(key=lambda r: (order.get((group, budget, r["task"]), len(order)), r["task"], r["seed"]))
    return tables


def final_eval(run: dict) -> dict | None:
    evals = run.get("evals") or []
    return max(evals, key=lambda e: e["iteration"]) if evals else None


def row_values(runs: list[dict], key: str, scale: float = 1.0) -> np.ndarray:
    values = [None if (e := final_eval(r)) is None else e.get(key) for r in runs]
    return np.array([np.nan if v is None else scale * v for v in values], dtype=float)


def final_table(data: dict, walk: bool = True) -> str:
    """Markdown: per row, the final evaluation's figures (mean ± std over seeds) and, with ``walk``,
    how many seeds walk."""
    keys = [k for k in FINAL_KEYS if any((e := final_eval(r)) and e.get(k[0]) is not None for r in data["runs"])]
    rows = ["| row | seeds | " + " | ".join(label for _, label, _, _ in keys) + (" | walk |" if walk else " |"),
            "|---|---|" + "---|" * (len(keys) + walk)]
    for label, runs in report.by_task(data).items():
        cells = [report.format_cell(list(row_values(runs, key, scale)), spec) for key, _, scale, spec in keys]
        walking = sum(1 for r in runs if (e := final_eval(r)) and e.get("walks"))
        rows.append(f"| {label} | {len(runs)} | " + " | ".join(cells)
                    + (f" | {walking} of {len(runs)} |" if walk else " |"))
    return "\n".join(rows)


def fall_cause_table(data: dict) -> str | None:
    """Markdown: per row, the share of final-evaluation episodes that fell by each termination term
    (mean over the seeds that record them, counted in the table: runs from before the causes were
    recorded are left out; a fall may cross several at once). None where no run records the causes,
    or its task has a single term."""
    names = list(dict.fromkeys(n for r in data["runs"] if (e := final_eval(r)) for n in (e.get("fall_causes") or {})))
    if len(names) < 2:
        return None
    rows = ["| row | seeds | falls % | " + " | ".join(f"{n} %" for n in names) + " |",
            "|---|---|---|" + "---|" * len(names)]
    for label, runs in report.by_task(data).items():
        evals = [e for r in runs if (e := final_eval(r)) and e.get("fall_causes") is not None]
        if not evals:
            continue
        cells = [f"{100 * np.mean([e['fall_causes'].get(n, 0.0) for e in evals]):.1f}" for n in names]
        rows.append(f"| {label} | {len(evals)} of {len(runs)} | {100 * np.mean([e['fall_share'] for e in evals]):.1f} | "
                    + " | ".join(cells) + " |")
    return "\n".join(rows)


def mean_final(tables: dict, group: str, budget: str, label: str, key: str = "task_return") -> tuple[float, float, int]:
    """(mean, std, seeds) of a row's final evaluation figure; nan where it has not run."""
    runs = [r for r in tables.get((group, budget), {"runs": []})["runs"] if r["task"] == label]
    v = row_values(runs, key)
    v = v[~np.isnan(v)]
    return (float(v.mean()), float(v.std()), len(v)) if len(v) else (float("nan"), float("nan"), 0)


def _beats(a: tuple, b: tuple) -> str:
    """confirmed: a's mean above b's by more than either spread (over 2 seeds or more each);
    partly: above, within the spreads or with a single seed; refuted: below by more than either
    spread; not shown: below, within the spreads (a few seeds cannot tell such a gap from none)."""
    if a[2] == 0 or b[2] == 0:
        return "not run"
    several = min(a[2], b[2]) > 1
    if a[0] > b[0]:
        return "confirmed" if a[0] > b[0] + max(a[1], b[1]) and several else "partly"
    return "refuted" if b[0] > a[0] + max(a[1], b[1]) and several else "not shown"


def _fmt(x: tuple) -> str:
    return "-" if x[2] == 0 else f"{x[0]:.1f} ± {x[1]:.1f} ({x[2]} seeds)"


def claims(tables: dict) -> str:
    """The paper's claims, each with the measured numbers and a verdict at each budget."""
    rows = ["| claim | budget | measured | verdict |", "|---|---|---|---|"]
    pca = []
    for name, path in (("A1 torques", "robots/a1/prior_decoder.json"), ("H1 torques", "robots/h1/prior_decoder.json"),
                       ("half-cheetah", "robots/halfcheetah/prior_decoder.json"), ("ant", "robots/ant/prior_decoder.json"),
                       ("humanoid", "robots/humanoid/prior_decoder.json")):
        p = resolve_path(path)  # the project's files, wherever the command runs from
        if p.exists():
            report_ = json.loads(p.read_text()).get("pca", {})
            pca.append(f"{name}: {report_.get('components_for_target')} of {len(report_.get('cumulative', []))} "
                       f"components reach {report_.get('target', 0.97):.0%}")
    rows.append(f"| C1 few components explain the gait | - | {'; '.join(pca) or '-'} | "
                f"{'measured' if pca else 'not run'} |")
    # C2 and C3 for each robot with the four methods: the A1 (group main) and the H1.
    for group, base, budgets, robot in (("main", "a1_flat", ("2M", "4096x300"), ""),
                                        ("h1", "h1_walk", ("5M", "4096x300"), " (H1)")):
        for budget in budgets:
            ppo, style, lat, lat_style = (mean_final(tables, group, budget, base + s) for s in g.METHOD_SUFFIXES)
            rows.append(f"| C2 latent beats PPO{robot} | {budget} | latent {_fmt(lat)} vs PPO {_fmt(ppo)} | "
                        f"{_beats(lat, ppo)} |")
            rows.append(f"| C3 style improves latent further{robot} | {budget} | latent+style {_fmt(lat_style)} vs "
                        f"latent {_fmt(lat)}; style {_fmt(style)} vs PPO {_fmt(ppo)} | {_beats(lat_style, lat)} |")
    verdicts, cells = [], []
    for base in g.TRANSFER:
        ppo, lat = (mean_final(tables, "transfer", "2M", base + s) for s in ("", "_latent"))
        verdicts.append(_beats(lat, ppo))
        cells.append(f"{base}: {_fmt(lat)} vs {_fmt(ppo)}")
    known = [v for v in verdicts if v != "not run"]
    c4 = "not run" if not known else ("confirmed" if all(v == "confirmed" for v in known) else
                                      "refuted" if all(v == "refuted" for v in known) else "partly")
    rows.append(f"| C4 transfer improved (latent vs PPO) | 2M | {'; '.join(cells)} | {c4} |")
    for budget in ("3M", "4096x300"):
        shares = {s: mean_final(tables, "rod", budget, "a1x2_rod" + s, "success_share") for s in g.METHOD_SUFFIXES}
        ran = [s for s, v in shares.items() if v[2]]
        if not ran:
            rows.append(f"| C5 only latent+style succeeds (rod) | {budget} | - | not run |")
            continue
        succeed = {s for s in ran if shares[s][0] > 0}
        missing = [s for s in g.METHOD_SUFFIXES if s not in ran]
        if succeed - {"_latent_style"}:
            verdict = "refuted"  # another method succeeds: whatever the rest shows
        elif missing:
            verdict = "incomplete"
        else:
            verdict = "confirmed" if succeed == {"_latent_style"} else "refuted"
        text = "; ".join(f"a1x2_rod{s or ''}: {100 * shares[s][0]:.1f} %" for s in ran)
        if missing:
            text += "; not run yet: " + ", ".join(f"a1x2_rod{s}" for s in missing)
        rows.append(f"| C5 only latent+style succeeds (rod) | {budget} | success {text} | {verdict} |")
    best = mean_final(tables, "main", "2M", "a1_flat_latent")
    sens = [("w=0.1, latent=6", best)] + [
        (label, mean_final(tables, "sensitivity", "2M", label))
        for label in [f"w={w:g}" for w in g.RESIDUAL_WEIGHTS if w not in (0.0, g.DEFAULT_WEIGHT)]
        + [f"latent={k}" for k in g.LATENT_SIZES if k != g.DEFAULT_LATENT]]
    ran = [(label, v) for label, v in sens if v[2]]
    if len(ran) > 1:
        top = max(v[0] for _, v in ran)
        spread = (top - min(v[0] for _, v in ran)) / max(top, 1e-9)
        verdict = "confirmed" if spread <= 0.1 else "partly" if spread <= 0.25 else "refuted"
        text = f"task returns {min(v[0] for _, v in ran):.1f} to {top:.1f} over {len(ran)} settings (w > 0)"
        rows.append(f"| C6 robust to w and latent size (within 10 % of the best) | 2M | {text} | {verdict} |")
    else:
        rows.append("| C6 robust to w and latent size | 2M | - | not run |")
    for system in g.GYM_SYSTEMS:
        expert = expert_return(system)
        if expert is None:
            continue
        for budget in ("4096x30", "4096x300"):
            for suffix, method in (("_latent", "latent"), ("_latent_style", "latent+style")):  # the prior's policies
                lat = mean_final(tables, "gym", budget, system + suffix)
                verdict = "not run" if lat[2] == 0 else "confirmed" if lat[0] - lat[1] > expert else \
                    "partly" if lat[0] > expert else "refuted"
                rows.append(f"| C7 not held to the expert's reward ({system}, {method}) | {budget} | "
                            f"{method} {_fmt(lat)} vs expert {expert:.1f} | {verdict} |")
    return "\n".join(rows)


def expert_return(system: str) -> float | None:
    """The return of the expert that recorded ``system``'s demo (C7's line), or None if it has none yet."""
    demo = resolve_path(f"robots/{system}/run_demo.npz")
    if not demo.exists():
        return None
    return float(json.loads(str(np.load(demo)["metadata"]))["expert_return"])


def _figure_sets(group: str, runs: list[dict]) -> dict[str, list[dict]]:
    """The runs of a group's figures, by figure name: one per Gymnasium system, per transfer target
    (its four methods) and per swept setting of the sensitivity grid; one for the other groups."""
    if group == "gym":
        key = lambda task: next((s for s in g.GYM_SYSTEMS if task == s or task.startswith(s + "_")), task)  # noqa: E731
    elif group == "transfer":
        key = lambda task: task.removesuffix("_style").removesuffix("_latent")  # noqa: E731
    elif group == "sensitivity":
        key = lambda task: task.split("=")[0]  # noqa: E731  (w=0.3, latent=4)
    else:
        return {"": runs}
    sets: dict[str, list[dict]] = {}
    for r in runs:
        sets.setdefault(key(r["task"]), []).append(r)
    return sets


def _plots(out: Path | None, group: str, budget: str, trained: dict, dpi: int = 110) -> list[str]:
    """The group's figures (``_figure_sets``), drawn into ``out/img`` unless ``out`` is None; a Gymnasium
    system's has its expert's return drawn in."""
    lines = []
    for name, runs in _figure_sets(group, trained["runs"]).items():
        expert = expert_return(name) if group == "gym" else None
        image = f"{group}_{budget}_{name}.png" if name else f"{group}_{budget}.png"
        if out is not None:
            report.plot({"meta": trained["meta"], "runs": runs}, out / "img" / image,
                        title=f"{name or group}, {budget}: mean ± std over seeds",
                        references=[] if expert is None else [(f"expert ({expert:.0f})", expert)], dpi=dpi)
        lines.append(f"![{name or group} {budget}](img/{image})\n")
    return lines


def render(tables: dict, header: str, out: Path | None, dpi: int = 110, walks: bool = True) -> list[str]:
    """The report's lines: the overview, each group's tables and figures, the claims table. The figures
    are drawn into ``out/img`` (``out`` None: only referenced). ``walks`` False: no walk column nor
    table (episodes too short for it to mean anything)."""
    lines = [f"# Reproduction of the paper's results\n\n{header}\n"]
    lines.append(f"## Overview\n\nTask return per episode, final evaluation (mean ± std over seeds):\n\n"
                 f"{overview(tables)}\n\nFall share of those episodes (%):\n\n"
                 f"{overview(tables, 'fall_share', 100.0)}\n\nThe rod's success share (%: the episode ends at its "
                 f"time-out with the rod within 0.1 m of the target):\n\n{overview(tables, *ROD_SUCCESS)}\n")
    for (group, budget), data in sorted(tables.items(), key=lambda kv: (g.GROUPS.index(kv[0][0]), kv[0][1])):
        # "Walks" (95 % of episodes reach the time-out) is the legged tasks' criterion; a Gymnasium
        # system is measured by its return, and the half-cheetah has no fall to end an episode.
        legged = group != "gym" and walks
        lines.append(f"## {group}, {budget}\n")
        lines.append(f"Final whole-episode evaluation (mean ± std over seeds):\n\n{final_table(data, legged)}\n")
        if causes := fall_cause_table(data):
            lines.append("Falls by the limit crossed (final evaluation, mean over the seeds that record it):"
                         f"\n\n{causes}\n")
        if any(r["steps_per_iteration"] for r in data["runs"]):
            trained = {"meta": data["meta"], "runs": [r for r in data["runs"] if r["steps_per_iteration"]]}
            lines.append(f"Task return at points of the budget:\n\n{report.eval_table(trained, 'task_return')}\n")
            if legged:
                lines.append(f"Walking:\n\n{report.walk_table(trained)}\n")
            lines += _plots(out, group, budget, trained, dpi)
    lines.append(f"## Claims\n\n{claims(tables)}\n")
    return lines


def write(out: Path, jobs: list[g.Job], skipped: dict[str, str], header: str, walks: bool = True) -> Path:
    """``out/report.md`` with every table and plot of what has run, the list of what has not,
    the claims table; ``out/summary.json``, the compact record of the finished runs; and
    ``out/bundle.tar.gz`` holding them with every result file."""
    tables = load_results(out, jobs)
    done = {(r["group"], r["budget"], r["task"], r["seed"]) for t in tables.values() for r in t["runs"]}
    lines = render(tables, header, out, walks=walks)
    left = [j for j in jobs if (j.group, j.budget, j.label, j.seed) not in done]
    lines.append(f"## Not run yet\n\n{len(left)} of {len(jobs)} jobs left" + (":" if left else "."))
    lines += [f"- {j.key}" for j in left[:200]] + ([f"- ... and {len(left) - 200} more"] if len(left) > 200 else [])
    lines += [f"- group {group} skipped: {why}" for group, why in skipped.items()]
    path = out / "report.md"
    out.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    (out / "summary.json").write_text(dumps(compact(out, jobs)))
    with tarfile.open(out / "bundle.tar.gz", "w:gz") as tar:
        for item in [path, out / "summary.json", *sorted((out / "img").glob("*.png")), out / "runs"]:
            if item.exists():
                tar.add(item, arcname=str(item.relative_to(out)))
    return path


# The overview's rows: (robot, group, budget, the rows of PPO, PPO + style, latent, latent + style; None
# where the group has no such method).
OVERVIEW_METHODS = ("PPO", "PPO + style", "latent", "latent + style")
OVERVIEW = (
    [("A1", "main", b, tuple("a1_flat" + s for s in g.METHOD_SUFFIXES)) for b in ("2M", "4096x300")]
    + [(f"A1, {name}", "transfer", "2M", tuple(base + s for s in g.METHOD_SUFFIXES))
       for base, name in zip(g.TRANSFER, ("2 x speed", "3 x speed", "4 x speed", "any direction"))]
    + [("A1, joint targets", "position", "2M", ("a1_flat_position", None, "a1_flat_position_latent", None))]
    + [("H1", "h1", b, tuple("h1_walk" + s for s in g.METHOD_SUFFIXES)) for b in ("5M", "4096x300")]
    + [("rod", "rod", b, tuple("a1x2_rod" + s for s in g.METHOD_SUFFIXES)) for b in ("3M", "4096x300")]
    + [(system, "gym", b, (system, None, system + "_latent", system + "_latent_style"))
       for system in g.GYM_SYSTEMS for b in ("4096x30", "4096x300", "4096x1000")])


ROD_SUCCESS = ("success_share", 100.0, ".1f", [row for row in OVERVIEW if row[1] == "rod"])


def overview(tables: dict, key: str = "task_return", scale: float = 1.0, spec: str = ".1f", rows_of=OVERVIEW) -> str:
    """Markdown: per robot and budget, each method's final figure (mean ± std over seeds); a method with
    fewer seeds than its row's others says how many. Rows that have not run are left out."""
    rows = ["| robot | budget | seeds | " + " | ".join(OVERVIEW_METHODS) + " |",
            "|---|---|---:|" + "---:|" * len(OVERVIEW_METHODS)]
    for robot, group, budget, labels in rows_of:
        runs: dict[str, list[dict]] = {}
        for r in tables.get((group, budget), {"runs": []})["runs"]:
            runs.setdefault(r["task"], []).append(r)
        chosen = [runs.get(label, []) if label else None for label in labels]
        seeds = max((len(c) for c in chosen if c), default=0)
        if not seeds:
            continue
        cells = []
        for c in chosen:
            cell = "–" if c is None else report.format_cell(list(row_values(c, key, scale)), spec)
            cells.append(cell + (f" ({len(c)} seed{'s' if len(c) > 1 else ''})" if c and len(c) < seeds else ""))
        rows.append(f"| {robot} | {budget} | {seeds} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


# A run's compact record: what the report reads, without the training curves.
RUN_KEYS = ("group", "budget", "task", "seed", "num_envs", "iterations", "steps_per_iteration", "card", "commit",
            "date")
EVAL_KEYS = ("iteration", "env_steps", "train_time_s", "episodes", "task_return", "task_return_std", "style_return",
             "fall_share", "time_out_share", "diverged_share", "episode_length", "task_per_step", "style_per_step",
             "walks", "success_share", "reached_share", "fall_causes")


def _rounded(x):
    """Floats to 7 significant digits: the record stays small, and a table's one decimal is unchanged."""
    if isinstance(x, float):
        return float(f"{x:.7g}")
    if isinstance(x, dict):
        return {k: _rounded(v) for k, v in x.items()}
    return x


def compact_run(run: dict, meta: dict, card: str | None = None) -> dict:
    """One run of a grid's (or a sweep's) result file as its compact record; ``card`` is used where the
    run does not record its own."""
    record = {k: run.get(k) for k in RUN_KEYS} | {"card": run.get("card") or card or "not recorded",
                                                    "date": run.get("date") or meta.get("date")}
    record["evals"] = [{k: _rounded(e.get(k)) for k in EVAL_KEYS if k in e}
                       for e in sorted(run.get("evals") or [], key=lambda e: e["iteration"])]
    return record


def compact(out: Path, jobs: list[g.Job] = (), card: str | None = None) -> dict:
    """The finished runs under ``out/runs`` as one compact summary, in the grid's order."""
    runs = [compact_run(r, data["meta"], card) for data in load_results(out, jobs).values() for r in data["runs"]]
    return {"what": "lap_warp.reproduce grid summary: per run its final and earlier whole-episode evaluations",
            "runs": runs}


def dumps(summary: dict) -> str:
    """One run a line: small, and a change to one run is one line of a diff."""
    body = ",\n".join(json.dumps(r, separators=(",", ":")) for r in summary["runs"])
    head = json.dumps({k: v for k, v in summary.items() if k != "runs"})[:-1]
    return f'{head}, "runs": [\n{body}\n]}}\n'


def load_summaries(paths) -> dict[tuple[str, str], dict]:
    """Compact summaries as ``load_results`` gives the runs: by (group, budget), in the files' order."""
    tables: dict[tuple[str, str], dict] = {}
    for path in paths:
        try:
            data = json.loads(Path(path).read_text())
            runs = data["runs"]
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise LapWarpError(f"{path}: not a grid summary ({e})") from None
        for run in runs:
            table = tables.setdefault((run["group"], run["budget"]), {"meta": {"num_envs": run["num_envs"]},
                                                                      "runs": []})
            table["runs"].append(run)
    return tables


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m lap_warp.reproduce.summary", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    c = sub.add_parser("compact", help="a grid folder's finished runs as one compact summary")
    c.add_argument("grid", help="the folder given to python -m lap_warp.reproduce --out")
    c.add_argument("--card", help="the card of the runs that do not record one")
    c.add_argument("--out", required=True, help="the summary's JSON file")
    r = sub.add_parser("report", help="report.md and its figures from summaries")
    r.add_argument("summaries", nargs="+")
    r.add_argument("--out", required=True, help="folder of report.md and img/")
    r.add_argument("--no_figures", action="store_true", help="the tables only")
    r.add_argument("--dpi", type=int, default=70, help="the figures' resolution (70: small files for the docs)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    if args.command == "compact":
        grid = Path(args.grid)
        if not (grid / "runs").is_dir():
            raise LapWarpError(f"{grid}: no runs/ folder (not a grid's --out)")
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(dumps(compact(grid, card=args.card)))
        print(f"summary: {out}")
        return
    tables = load_summaries(args.summaries)
    count = sum(len(t["runs"]) for t in tables.values())
    header = (f"Written from {', '.join(Path(p).name for p in args.summaries)} ({count} runs) by "
              "`python -m lap_warp.reproduce.summary report`; each run's card, commit and date are in the summary.")
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.md").write_text("\n".join(render(tables, header, None if args.no_figures else out, args.dpi)) + "\n")
    print(f"report: {out / 'report.md'}")


if __name__ == "__main__":
    from lap_warp.cli_args import run_main

    run_main(main)
