"""Tables and plots of a sweep (``lap_warp.tools.sweep``'s JSON).

    python -m lap_warp.tools.report results/sweep_2m.json --plot sweep_2m.png

First, the paper's metric: per task, the mean and sample standard deviation
(ddof 1) over seeds of the task and style returns of whole evaluation
episodes and their fall share, at the evaluation points (10, 25, 50 and 100 % of the budget),
and the first evaluation at which each run walks (at least 95 % of its
episodes reach the time-out): iteration, env steps and training time.
Then, as a secondary view, the per-step task and style rewards of training,
each the mean over the iterations in a window around the point (the episode
metrics of one iteration are the few episodes that ended in it: noisy), so
a point is "about 10 % of the budget", not one iteration.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from lap_warp.errors import LapWarpError
from lap_warp.files import check_output_file

POINTS = (0.1, 0.25, 0.5, 1.0)  # fractions of the budget reported
WINDOW = 0.05  # half-width of the averaging window, as a fraction of the budget
METRICS = ("task_per_step", "style_per_step")
# The evaluations' figures, returns first: (key in an evaluation, heading, scale, format).
EVAL_METRICS = (("task_return", "task return per episode", 1.0, ".1f"),
                ("style_return", "style return per episode", 1.0, ".1f"),
                ("fall_share", "fall share (%)", 100.0, ".1f"))


def load(path) -> dict:
    """A sweep's JSON, or a one-line error saying why the file is not one."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise LapWarpError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise LapWarpError(f"{path}: cannot read: {e}") from None
    except json.JSONDecodeError as e:
        raise LapWarpError(f"{path}: not JSON (line {e.lineno}: {e.msg})") from None
    if not (isinstance(data, dict) and isinstance(data.get("meta"), dict) and isinstance(data.get("runs"), list)):
        raise LapWarpError(f"{path}: not a sweep's results (expected 'meta' and 'runs')")
    return data


def merge(datasets: list[dict], names: list[str]) -> dict:
    """One grid from several files of the same budget (a grid run in parts)."""
    runs, seen = [], {}
    for data, name in zip(datasets, names):
        for run in data["runs"]:
            key = (run["task"], run["seed"])
            if key in seen:
                raise LapWarpError(f"{run['task']} seed {run['seed']} is in both {seen[key]} and {name}")
            seen[key] = name
            runs.append(run)
    budgets = {(r["num_envs"], r["iterations"]) for r in runs}
    if len(budgets) > 1:
        raise LapWarpError(f"cannot merge runs of different budgets (num_envs, iterations): {sorted(budgets)}")
    return {"meta": datasets[0]["meta"] | {"merged_from": names}, "runs": runs}


def curve(run: dict, key: str) -> tuple[np.ndarray, np.ndarray]:
    """(env steps, value) of one run's metric; empty if never logged."""
    data = np.asarray(run.get("curves", {}).get(key, []), dtype=float).reshape(-1, 2)  # a summary has none
    return (data[:, 0] + 1) * run["steps_per_iteration"], data[:, 1]


def value_at(run: dict, key: str, fraction: float) -> float:
    steps, values = curve(run, key)
    if not len(steps):
        return float("nan")
    budget = run["iterations"] * run["steps_per_iteration"]
    lo, hi = (fraction - WINDOW) * budget, (fraction + WINDOW) * budget
    inside = (steps >= lo) & (steps <= hi)
    return float(values[inside].mean()) if inside.any() else float(values[np.argmin(abs(steps - fraction * budget))])


def by_task(data: dict) -> dict[str, list[dict]]:
    groups: dict[str, list[dict]] = {}
    for run in data["runs"]:
        groups.setdefault(run["task"], []).append(run)
    return groups


def _point_header(data: dict) -> list[str]:
    """The header rows of a table with one column per point of the budget."""
    any_run = data["runs"][0]
    budget = any_run["iterations"] * any_run["steps_per_iteration"]
    head = "| task | seeds | " + " | ".join(f"{p:.0%} ({p * budget / 1e6:.2g}M)" for p in POINTS) + " |"
    return [head, "|" + "---|" * (len(POINTS) + 2)]


def table(data: dict, metric: str) -> str:
    """Markdown: one row per task, mean ± sample std over seeds at each point."""
    groups = by_task(data)
    rows = _point_header(data)
    for task, runs in groups.items():
        cells = []
        for p in POINTS:
            cells.append(format_cell([value_at(r, metric, p) for r in runs], ".3f"))
        rows.append(f"| {task} | {len(runs)} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def eval_at(run: dict, fraction: float) -> dict | None:
    """The run's evaluation at ``fraction`` of its budget (as the trainer places them), if it has one."""
    it = max(1, round(fraction * run["iterations"])) - 1
    return next((e for e in run.get("evals", []) if e["iteration"] == it), None)


def format_cell(values: list, spec: str) -> str:
    """Mean ± sample std (ddof 1) over seeds; one seed has no spread to show (a "± 0.0" would read
    as a measured one), and a metric no run has is "-"."""
    v = np.array([np.nan if x is None else x for x in values], dtype=float)
    if not len(v) or np.isnan(v).all():
        return "-"
    v = v[~np.isnan(v)]
    return f"{v.mean():{spec}} ± {v.std(ddof=1):{spec}}" if len(v) > 1 else f"{v[0]:{spec}}"


def eval_table(data: dict, key: str, scale: float = 1.0, spec: str = ".1f") -> str:
    """Markdown: one row per task, mean ± sample std over seeds of an evaluation figure at each point."""
    rows = _point_header(data)
    for task, runs in by_task(data).items():
        cells = []
        for p in POINTS:
            evals = [eval_at(r, p) for r in runs]
            cells.append(format_cell([None if e is None or e.get(key) is None else scale * e[key] for e in evals], spec))
        rows.append(f"| {task} | {len(runs)} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def first_walk(run: dict) -> dict | None:
    """The first evaluation of ``run`` at which it walks, or None."""
    return next((e for e in sorted(run.get("evals", []), key=lambda e: e["iteration"]) if e.get("walks")), None)


def walk_table(data: dict) -> str:
    """Markdown: per task, each seed's first walking evaluation (iteration, env steps,
    training time without the evaluations), and how many seeds walk at the end."""
    rows = ["| task | walks at the end | first walks (iteration / M env steps / training s), per seed |",
            "|---|---|---|"]
    for task, runs in by_task(data).items():
        firsts = []
        for run in sorted(runs, key=lambda r: r["seed"]):
            w = first_walk(run)
            firsts.append(f"s{run['seed']}: never" if w is None else
                          f"s{run['seed']}: {w['iteration']} / {w['env_steps'] / 1e6:.2f} / {w['train_time_s']:.0f}")
        at_end = [eval_at(r, 1.0) for r in runs]
        walking = sum(1 for e in at_end if e is not None and e.get("walks"))
        rows.append(f"| {task} | {walking} of {len(runs)} | " + "; ".join(firsts) + " |")
    return "\n".join(rows)


def has_evals(data: dict) -> bool:
    return any(r.get("evals") for r in data["runs"])


def throughput(data: dict) -> str:
    """Throughput and wall time per task; a run continued after a cut records its last piece's wall time
    alone, so only runs made in one piece enter the wall time."""
    rows = ["| task | env steps/s (rsl-rl, mean of runs) | wall s per run (runs made in one piece) |", "|---|---|---|"]
    for task, runs in by_task(data).items():
        fps = [np.mean([v for _, v in r["curves"].get("total_fps", [])[1:]] or [np.nan]) for r in runs]
        whole = [r["wall_s"] for r in runs if "continued_at" not in r]
        wall = f"{np.mean(whole):.0f}" if whole else "-"
        if len(whole) < len(runs):
            wall += f" ({len(whole)} of {len(runs)} runs; the others were continued after a cut)"
        rows.append(f"| {task} | {np.nanmean(fps):,.0f} | {wall} |")
    return "\n".join(rows)


def smooth(values: np.ndarray, width: int) -> np.ndarray:
    if len(values) < width or width <= 1:
        return values
    kernel = np.ones(width) / width
    padded = np.concatenate((np.full(width // 2, values[0]), values, np.full(width - 1 - width // 2, values[-1])))
    return np.convolve(padded, kernel, mode="valid")


def eval_curve(run: dict, key: str, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(env steps, value) of one run's evaluations."""
    evals = sorted((e for e in run.get("evals", []) if e.get(key) is not None), key=lambda e: e["iteration"])
    return np.array([e["env_steps"] for e in evals], dtype=float), np.array([scale * e[key] for e in evals])


def _panel(ax, data: dict, series, ylabel: str, ylim, smooth_it: bool, references=(), bounds=None) -> None:
    """One panel: per task, mean ± sample std (ddof 1) over seeds; ``references`` are (label, value)
    lines. ``ylim`` is the least range shown: it widens to hold every value (a return can be negative).
    ``bounds``, where the metric has them (a share), clip the std band: a fall share cannot go below 0 %."""
    lo, hi = np.inf, -np.inf
    for i, (task, runs) in enumerate(by_task(data).items()):  # a task keeps its colour on every panel
        color = f"C{i % 10}"
        curves = [c for c in (series(r) for r in runs) if len(c[0])]
        if not curves:
            continue
        n = min(len(c[0]) for c in curves)
        steps = curves[0][0][:n]
        width = max(1, n // 30) if smooth_it else 1
        values = np.stack([smooth(c[1][:n], width) for c in curves])
        mean = values.mean(0)
        std = values.std(0, ddof=1) if len(values) > 1 else np.zeros_like(mean)
        ax.plot(steps / 1e6, mean, marker="" if smooth_it else "o", color=color,
                label=f"{task} ({len(curves)} seed{'s' if len(curves) > 1 else ''})")
        band = (mean - std, mean + std) if bounds is None else np.clip((mean - std, mean + std), *bounds)
        ax.fill_between(steps / 1e6, *band, alpha=0.2, color=color)
        if np.isfinite(mean).any():
            lo, hi = min(lo, np.nanmin(band[0])), max(hi, np.nanmax(band[1]))
    for label, value in references:
        ax.axhline(value, color="k", linestyle="--", linewidth=1, label=label)
        lo, hi = min(lo, value), max(hi, value)
    ax.set_xlabel("env steps (millions)")
    ax.set_ylabel(ylabel)
    if ylim is not None:
        pad = 0.05 * (hi - lo) if np.isfinite(hi - lo) else 0.0
        bottom = ylim[0] if ylim[0] is None or lo >= ylim[0] else lo - pad
        top = ylim[1] if ylim[1] is None or hi <= ylim[1] else hi + pad
        ax.set_ylim(bottom, top)
    ax.grid(alpha=0.3)


def _has_curve(data: dict, metric: str) -> bool:
    return any(np.isfinite(curve(r, metric)[1]).any() for r in data["runs"])


def plot(data: dict, path, title: str = "", references=(), dpi: int = 110) -> None:
    """The evaluations' returns and fall share (where the runs have them), then the per-step curves
    that the runs logged; ``references``, (label, value) pairs such as an expert's return, are drawn
    as lines on the first panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = []
    if has_evals(data):
        for key, label, scale, _ in EVAL_METRICS:
            if any(e.get(key) is not None for r in data["runs"] for e in r.get("evals", [])):
                share = (0, 100) if key == "fall_share" else None
                panels.append((lambda r, k=key, s=scale: eval_curve(r, k, s), f"eval: {label}",
                               share or (0, None), False, share))
    # The training curves where the runs logged them (a grid's compact summary has none): the first
    # panel stays even when empty, so a sweep without evaluations still makes a figure.
    panels += [(lambda r, m=metric: curve(r, m), f"training: {metric.replace('_', ' ')}", (0, 1), True, None)
               for metric in METRICS if _has_curve(data, metric) or (metric == METRICS[0] and not panels)]
    cols = min(3, len(panels))
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 4.0 * rows), squeeze=False)
    for i, (ax, (series, label, ylim, smooth_it, bounds)) in enumerate(zip(axes.flat, panels)):
        _panel(ax, data, series, label, ylim, smooth_it, references if i == 0 else (), bounds)
    for ax in list(axes.flat)[len(panels):]:
        ax.axis("off")
    axes[0][0].legend(fontsize=8)
    fig.suptitle(title or f"{data['meta']['num_envs']} envs, mean ± sample std over seeds")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def parse_reference(text: str) -> tuple[str, float]:
    """``LABEL=VALUE`` of ``--reference``, or a one-line error."""
    label, sep, value = text.rpartition("=")
    try:
        number = float(value)
    except ValueError:
        number = float("nan")
    if not sep or not label or not np.isfinite(number):
        raise LapWarpError(f"--reference {text!r}: expected LABEL=VALUE with a finite number, e.g. expert=8996.0")
    return label, number


def plot_target(plot: str, i: int, count: int) -> Path:
    """The PNG of the ``i``-th of ``count`` sweeps: ``--plot`` itself, or with ``_<i>`` where several."""
    target = Path(plot)
    return target.with_name(f"{target.stem}_{i}{target.suffix}") if count > 1 else target


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sweeps", nargs="+", help="JSON files written by lap_warp.tools.sweep")
    parser.add_argument("--plot", help="PNG of the curves (one file per sweep: _<i> added if several)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --plot")
    parser.add_argument("--merge", action="store_true", help="report the files as one grid (same budget)")
    parser.add_argument("--reference", action="append", default=[], metavar="LABEL=VALUE",
                        help="a return drawn as a line on the plot's first panel, e.g. an expert's "
                             "(may be given more than once)")
    args = parser.parse_args(argv)
    references = [parse_reference(text) for text in args.reference]
    if references and not args.plot:
        raise LapWarpError("--reference draws on the plot: give --plot too")
    plots = 1 if args.merge else len(args.sweeps)
    for i in range(plots if args.plot else 0):
        check_output_file(plot_target(args.plot, i, plots), "--plot", args.overwrite)
    loaded = [load(path) for path in args.sweeps]
    if args.merge:
        loaded, args.sweeps = [merge(loaded, args.sweeps)], [" + ".join(args.sweeps)]
    for i, (path, data) in enumerate(zip(args.sweeps, loaded)):
        print(f"## {path}: {data['meta'].get('num_envs', '?')} envs\n")
        if has_evals(data):
            for key, label, scale, spec in EVAL_METRICS:
                print(f"{label} (whole evaluation episodes of the mean action, mean ± sample std over seeds):\n\n"
                      f"{eval_table(data, key, scale, spec)}\n")
            print(f"walking (at least 95 % of the evaluation episodes reach the time-out):\n\n{walk_table(data)}\n")
        else:
            print("(no whole-episode evaluations in this grid: per-step figures only)\n")
        for metric in METRICS:
            print(f"{metric} (training, per step, mean ± sample std over seeds):\n\n{table(data, metric)}\n")
        print(throughput(data) + "\n")
        if args.plot:
            target = plot_target(args.plot, i, len(args.sweeps))
            plot(data, target, references=references)
            print(f"plot: {target}\n")


if __name__ == "__main__":
    from lap_warp.cli_args import run_main

    run_main(main)
