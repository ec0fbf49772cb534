"""The grid's tables, plots and claims table, from the finished jobs' results.

Every figure is read from the runs' whole-episode evaluations (the paper's
metric: task return of 1000-step episodes of the mean action, fall share);
a row's final figure is each run's last evaluation, mean ± std over seeds.
"""

from __future__ import annotations

import json
import tarfile
from pathlib import Path

import numpy as np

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


def _plots(out: Path, group: str, budget: str, trained: dict) -> list[str]:
    """The group's figures (``_figure_sets``); a Gymnasium system's has its expert's return drawn in."""
    lines = []
    for name, runs in _figure_sets(group, trained["runs"]).items():
        expert = expert_return(name) if group == "gym" else None
        image = out / "img" / (f"{group}_{budget}_{name}.png" if name else f"{group}_{budget}.png")
        report.plot({"meta": trained["meta"], "runs": runs}, image,
                    title=f"{name or group}, {budget}: mean ± std over seeds",
                    references=[] if expert is None else [(f"expert ({expert:.0f})", expert)])
        lines.append(f"![{name or group} {budget}](img/{image.name})\n")
    return lines


def write(out: Path, jobs: list[g.Job], skipped: dict[str, str], header: str) -> Path:
    """``out/report.md`` with every table and plot of what has run, the list of what has not,
    the claims table; and ``out/bundle.tar.gz`` holding them with every result file."""
    tables = load_results(out, jobs)
    done = {(r["group"], r["budget"], r["task"], r["seed"]) for t in tables.values() for r in t["runs"]}
    lines = [f"# Reproduction of the paper's results\n\n{header}\n"]
    for (group, budget), data in sorted(tables.items(), key=lambda kv: (g.GROUPS.index(kv[0][0]), kv[0][1])):
        # "Walks" (95 % of episodes reach the time-out) is the legged tasks' criterion; a Gymnasium
        # system is measured by its return, and the half-cheetah has no fall to end an episode.
        legged = group != "gym"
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
            lines += _plots(out, group, budget, trained)
    lines.append(f"## Claims\n\n{claims(tables)}\n")
    left = [j for j in jobs if (j.group, j.budget, j.label, j.seed) not in done]
    lines.append(f"## Not run yet\n\n{len(left)} of {len(jobs)} jobs left" + (":" if left else "."))
    lines += [f"- {j.key}" for j in left[:200]] + ([f"- ... and {len(left) - 200} more"] if len(left) > 200 else [])
    lines += [f"- group {group} skipped: {why}" for group, why in skipped.items()]
    path = out / "report.md"
    out.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    with tarfile.open(out / "bundle.tar.gz", "w:gz") as tar:
        for item in [path, *sorted((out / "img").glob("*.png")), out / "runs"]:
            if item.exists():
                tar.add(item, arcname=str(item.relative_to(out)))
    return path
