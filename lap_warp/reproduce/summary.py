"""The grid's tables, plots and claims table, from the finished jobs' results.

Every figure is read from the runs' whole-episode evaluations (the paper's
metric: task return of 1000-step episodes of the mean action, fall share);
a row's final figure is each run's last evaluation, mean ± sample std (ddof 1) over seeds; the
claims are decided by the tests of ``lap_warp.reproduce.claims``.

A grid's compact summary (``OUT/summary.json``: per run its group, budget,
task, seed, sizes, card, commit, date and evaluations, no training curves)
is enough to write the report and its figures again:

    python -m lap_warp.reproduce.summary compact OUT --card "NVIDIA H100 80GB HBM3" --out summary.json
    python -m lap_warp.reproduce.summary report docs/results/paper_grid.json --out docs/results

Runs trained by hand (``train.py`` run folders) are summarised likewise, under a group and a budget:

    python -m lap_warp.reproduce.summary runs logs/a1_velocity/<run> ... --group velocity --budget 4096x1000 \\
        --card "NVIDIA H200" --commit <commit> --out summary.json
"""

from __future__ import annotations

import argparse
import json
import tarfile
import time
from pathlib import Path

import numpy as np

from lap_warp.errors import LapWarpError
from lap_warp.files import check_output_file
from lap_warp.learn.evaluation import read_evals
from lap_warp.reproduce import claims, deploy_tables, stats
from lap_warp.reproduce import groups as g
from lap_warp.reproduce.claims import expert_return, final_eval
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


def row_values(runs: list[dict], key: str, scale: float = 1.0) -> np.ndarray:
    values = [None if (e := final_eval(r)) is None else e.get(key) for r in runs]
    return np.array([np.nan if v is None else scale * v for v in values], dtype=float)


def final_table(data: dict, walk: bool = True) -> str:
    """Markdown: per row, the final evaluation's figures (mean ± sample std over seeds) and, with ``walk``,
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
                        title=f"{name or group}, {budget}: mean ± sample std over seeds",
                        references=[] if expert is None else [(f"expert ({expert:.0f})", expert)], dpi=dpi)
        lines.append(f"![{name or group} {budget}](img/{image})\n")
    return lines


def render(tables: dict, header: str, out: Path | None, dpi: int = 110, walks: bool = True) -> list[str]:
    """The report's lines: the overview, each group's tables and figures, the claims table. The figures
    are drawn into ``out/img`` (``out`` None: only referenced). ``walks`` False: no walk column nor
    table (episodes too short for it to mean anything)."""
    lines = [f"# Reproduction of the paper's results\n\n{header}\n"]
    lines.append(f"## Overview\n\nTask return per episode, final evaluation (mean ± sample std over seeds):\n\n"
                 f"{overview(tables)}\n\nFall share of those episodes (%):\n\n"
                 f"{overview(tables, 'fall_share', 100.0)}\n\nThe rod's success share (%: the episode ends at its "
                 f"time-out with the rod within 0.1 m of the target):\n\n{overview(tables, *ROD_SUCCESS)}\n")
    for (group, budget), data in sorted(tables.items(), key=lambda kv: (g.GROUPS.index(kv[0][0]), kv[0][1])):
        # "Walks" (95 % of episodes reach the time-out) is the legged tasks' criterion; a Gymnasium
        # system is measured by its return, and the half-cheetah has no fall to end an episode.
        legged = group != "gym" and walks
        lines.append(f"## {group}, {budget}\n")
        lines.append(f"Final whole-episode evaluation (mean ± sample std over seeds):\n\n{final_table(data, legged)}\n")
        if causes := fall_cause_table(data):
            lines.append("Falls by the limit crossed (final evaluation, mean over the seeds that record it):"
                         f"\n\n{causes}\n")
        if group in g.DEPLOY_GROUPS:
            lines += deploy_tables.tables(data)
        if any(r["steps_per_iteration"] for r in data["runs"]):
            trained = {"meta": data["meta"], "runs": [r for r in data["runs"] if r["steps_per_iteration"]]}
            lines.append(f"Task return at points of the budget:\n\n{report.eval_table(trained, 'task_return')}\n")
            if legged:
                lines.append(f"Walking:\n\n{report.walk_table(trained)}\n")
            lines += _plots(out, group, budget, trained, dpi)
    if not stats.available():
        # A grid's report after each piece must not fail for want of the tests' package: it says so,
        # and ``summary report`` writes the claims from OUT/summary.json where scipy is installed.
        lines.append(f"## Claims\n\nNot decided here: {stats.MISSING}, then `python -m "
                     "lap_warp.reproduce.summary report OUT/summary.json --out OUT`.\n")
        return lines
    lines.append("## Statistics per method\n\nTask return per episode, final evaluation: mean ± sample std (ddof 1), "
                 "95 % bootstrap CIs (percentile) of the mean and of the interquartile mean (IQM) over seeds:\n\n"
                 f"{claims.method_table(tables, OVERVIEW)}\n")
    lines.append(f"## Claims\n\n{claims.section(tables)}\n")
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
    """Markdown: per robot and budget, each method's final figure (mean ± sample std over seeds); a method with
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
    record["evals"] = [_compact_eval(e) for e in sorted(run.get("evals") or [], key=lambda e: e["iteration"])]
    return record


def _compact_eval(e: dict) -> dict:
    out = {k: _rounded(e.get(k)) for k in EVAL_KEYS if k in e}
    if isinstance(e.get("velocity"), dict):  # the deploy groups' figures, without their per-command tables
        out["velocity"] = _rounded(deploy_tables.compact_velocity(e["velocity"]))
    if isinstance(e.get("terrain"), dict):
        out["terrain"] = _rounded(deploy_tables.compact_terrain(e["terrain"]))
    return out


def compact(out: Path, jobs: list[g.Job] = (), card: str | None = None) -> dict:
    """The finished runs under ``out/runs`` as one compact summary, in the grid's order."""
    runs = [compact_run(r, data["meta"], card) for data in load_results(out, jobs).values() for r in data["runs"]]
    return {"what": "lap_warp.reproduce grid summary: per run its final and earlier whole-episode evaluations",
            "runs": runs}


def run_folder_record(run_dir: Path, group: str, budget: str, card: str | None = None, commit: str | None = None,
                      row: str | None = None) -> dict:
    """A ``train.py`` run folder (its config.yaml, eval.jsonl and progress.jsonl) as a compact record
    of ``group`` at ``budget``: runs trained outside a grid, summarised as the grid's are. ``row``:
    the row the tables show it in (default: its task), e.g. a variant trained with other overrides."""
    import yaml

    config_path, eval_path = run_dir / "config.yaml", run_dir / "eval.jsonl"
    for path in (config_path, eval_path):
        if not path.is_file():
            raise LapWarpError(f"{run_dir}: no {path.name} (not a train.py run folder with evaluations)")
    evals = read_evals(run_dir)  # as the grid reads them: a cut last line skipped, a re-evaluated iteration once
    if not evals:
        raise LapWarpError(f"{eval_path}: no evaluation")
    progress = run_dir / "progress.jsonl"
    try:
        config = yaml.safe_load(config_path.read_text())
        first = progress.read_text().split("\n", 1)[0] if progress.is_file() else ""
        started = json.loads(first).get("time") if first.strip() else None  # the run's first iteration
        env = config["env"]
        run = {"group": group, "budget": budget, "task": row or config["task"], "seed": env["seed"],
               "num_envs": env["num_envs"], "iterations": max(e["iteration"] for e in evals) + 1,
               "steps_per_iteration": env["num_envs"] * config["runner"]["num_steps_per_env"], "card": card,
               "commit": commit or "not recorded",
               "date": time.strftime("%Y-%m-%d %H:%M", time.gmtime(started)) if started else None, "evals": evals}
    except (ValueError, KeyError, TypeError, AttributeError, yaml.YAMLError) as e:
        raise LapWarpError(f"{run_dir}: unreadable config.yaml or progress.jsonl ({e!r})") from None
    return compact_run(run, {})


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
    f = sub.add_parser("runs", help="train.py run folders as one compact summary of a group and budget")
    f.add_argument("runs", nargs="+", help="run folders (logs/<task>/<run>), each with config.yaml and eval.jsonl")
    f.add_argument("--group", required=True, help="the group the runs are reported under, e.g. velocity")
    f.add_argument("--budget", required=True, help="the budget they are reported under, e.g. 4096x1000")
    f.add_argument("--rows", nargs="+", help="the row the tables show each run in, one per run folder "
                   "(default: each run's task), e.g. variants trained with other overrides")
    f.add_argument("--card", help="the card they ran on")
    f.add_argument("--commit", help="the code they ran")
    f.add_argument("--what", default="train.py runs", help="the summary's one-line description")
    f.add_argument("--out", required=True, help="the summary's JSON file")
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
    if args.command == "runs":
        rows = args.rows or [None] * len(args.runs)
        if len(rows) != len(args.runs):
            raise LapWarpError(f"--rows names {len(rows)} rows for {len(args.runs)} run folders; give one per run")
        records = [run_folder_record(Path(run), args.group, args.budget, args.card, args.commit, row)
                   for run, row in zip(args.runs, rows)]
        check_output_file(out, "--out")
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(dumps({"what": args.what, "runs": records}))
        print(f"summary: {out} ({len(records)} runs)")
        return
    if not stats.available():
        raise LapWarpError(stats.MISSING)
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
