"""The deploy groups' tables (velocity, rough): what the velocity and terrain evaluations say of
each row's final evaluation, beside the paper's metric of ``summary.final_table``.

Per-seed figures are mean ± sample std over seeds; episode counts (falls, pushes, climbs) are
pooled over the seeds, their share with its 95 % Wilson interval.
"""

from __future__ import annotations

from lap_warp.learn.velocity_eval import READY_PUSH_SURVIVAL, READY_TRACK_RMS, shortfalls, wilson_interval
from lap_warp.reproduce.claims import final_eval
from lap_warp.tools import report

# The figures a compact record keeps of a velocity set, and of the terrain figures.
VELOCITY_SET_KEYS = ("episodes", "fall_share", "fall_ci_low", "fall_ci_high", "survival", "survival_ci_low",
                     "survival_ci_high", "track_rms", "power_w", "cost_of_transport")


def compact_velocity(v: dict) -> dict:
    """An evaluation's velocity figures without the per-command table."""
    return {name: {k: s[k] for k in VELOCITY_SET_KEYS if k in s}
            for name in ("nominal", "randomised", "push") if isinstance(s := v.get(name), dict)}


def compact_terrain(t: dict) -> dict:
    """An evaluation's terrain figures without the per-level tables of the grid set."""
    out = {}
    if isinstance(grid := t.get("grid"), dict):
        out["grid"] = {"episodes": grid.get("episodes"), "crossed": grid.get("crossed"),
                       "by_type": {k: {"episodes": v.get("episodes"), "crossed": v.get("crossed")}
                                   for k, v in (grid.get("by_type") or {}).items()}}
    for key in ("climb", "level_reached"):
        if t.get(key) is not None:
            out[key] = t[key]
    return out


def _pooled(sets: list[dict], key: str) -> str:
    """The share ``key`` pooled over the sets' episodes, with its Wilson interval: "1.2 [0.4, 3.4]" (%)."""
    n = sum(s["episodes"] for s in sets)
    if not n:
        return "-"
    k = sum(round(s[key] * s["episodes"]) for s in sets)
    low, high = wilson_interval(k, n)
    return f"{100 * k / n:.1f} [{100 * low:.1f}, {100 * high:.1f}]"


def velocity_table(data: dict) -> str | None:
    """Markdown: per row, the grid's tracking RMS, the falls with randomisation off and on, the push
    test's survival, the power, and how many seeds meet the bar (``velocity_eval.shortfalls``). None
    where no run has velocity figures."""
    rows_of = {label: [e["velocity"] for r in runs if (e := final_eval(r)) and e.get("velocity")]
               for label, runs in report.by_task(data).items()}
    if not any(rows_of.values()):
        return None
    bar = (f"rms vx ≤ {READY_TRACK_RMS['vx']:g} m/s and wz ≤ {READY_TRACK_RMS['wz']:g} rad/s, no fall, "
           f"push survival ≥ {100 * READY_PUSH_SURVIVAL:g} %")
    lines = ["| row | seeds | rms vx m/s | rms vy m/s | rms wz rad/s | falls % off | falls % on | push survival % "
             f"| W | meet the bar ({bar}) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for label, vs in rows_of.items():
        if not vs:
            continue
        rms = [[(v.get("nominal") or {}).get("track_rms", {}).get(a) for v in vs] for a in ("vx", "vy", "wz")]
        sets = {name: [v[name] for v in vs if v.get(name, {}).get("episodes")] for name in ("nominal", "randomised",
                                                                                          "push")}
        falls_on = sets["randomised"] or sets["nominal"]  # a task without events has one set for both
        power = [(v.get("nominal") or {}).get("power_w") for v in vs]
        meet = sum(1 for v in vs if not shortfalls(v))
        cells = [report.format_cell(x, ".3f") for x in rms] + [
            _pooled(sets["nominal"], "fall_share"), _pooled(falls_on, "fall_share"),
            _pooled(sets["push"], "survival"), report.format_cell(power, ".0f"), f"{meet} of {len(vs)}"]
        lines.append(f"| {label} | {len(vs)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def terrain_table(data: dict) -> str | None:
    """Markdown: per row, the share of the grid's episodes that cross their cell, the climb set's
    share (10 cm stairs and 20° slopes, pooled), and the mean terrain level training reached. None
    where no run has terrain figures."""
    rows_of = {label: [e["terrain"] for r in runs if (e := final_eval(r)) and e.get("terrain")]
               for label, runs in report.by_task(data).items()}
    if not any(rows_of.values()):
        return None
    lines = ["| row | seeds | crossed % (grid) | climbed % (stairs and slopes) | mean level reached |",
             "|---|---|---|---|---|"]
    for label, ts in rows_of.items():
        if not ts:
            continue
        crossed = [None if (t.get("grid") or {}).get("crossed") is None else 100 * t["grid"]["crossed"] for t in ts]
        climbs = [{"episodes": t["climb"]["episodes"], "crossed": t["climb"]["crossed"]} for t in ts
                  if (t.get("climb") or {}).get("episodes")]
        level = [(t.get("level_reached") or {}).get("mean") for t in ts]
        lines.append(f"| {label} | {len(ts)} | {report.format_cell(crossed, '.1f')} | {_pooled(climbs, 'crossed')} "
                     f"| {report.format_cell(level, '.2f')} |")
    return "\n".join(lines)


def tables(data: dict) -> list[str]:
    """The report's lines of a deploy group's table (empty where its runs have neither figure)."""
    lines = []
    if velocity := velocity_table(data):
        lines.append("Velocity evaluation (final; command grid of 36, randomisation off unless said; "
                     f"falls and pushes pooled over seeds, 95 % Wilson interval):\n\n{velocity}\n")
    if terrain := terrain_table(data):
        lines.append(f"Terrain evaluation (final; the share pooled over seeds, 95 % Wilson interval):\n\n{terrain}\n")
    return lines
