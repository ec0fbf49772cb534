"""The tasks' MDPs as a documentation page, generated from the registered configs
so that it cannot drift from them (``tests/test_task_pages.py`` compares).

    python -m lap_warp.tools.task_pages --out docs/task-mdps.md --overwrite

Per task: its class, robot, rates and episode, then every term of its MDP with
its function and parameters: actions, observations, rewards, commands,
events (the start state among them), curricula and terminations; and the learner's network.
"""

from __future__ import annotations

import argparse
import json

from lap_warp.cli_args import run_main
from lap_warp.errors import LapWarpError
from lap_warp.files import atomic_path, check_output_file


def _value(v) -> str:
    """A parameter as YAML-like text: short, stable, no quotes around names."""
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_value(x)}" for k, x in v.items()) + "}"
    return json.dumps(v) if v is None or isinstance(v, bool) else str(v)


def _params(params: dict) -> str:
    return ", ".join(f"{k}={_value(v)}" for k, v in params.items()) or "-"


def _table(header: tuple[str, ...], rows: list[tuple]) -> list[str]:
    if not rows:
        return ["(none)", ""]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines + [""]


def task_section(name: str) -> list[str]:
    from lap_warp.registry import get_task

    entry = get_task(name)
    cfg = entry.make_cfg()
    cls = entry.task_ref if isinstance(entry.task_ref, str) else f"{entry.task_ref.__module__}:{entry.task_ref.__name__}"
    robots = cfg.robots or {cfg.robot.name: cfg.robot}
    dt = cfg.sim.timestep * cfg.sim.decimation
    lines = [f"## `{name}`", "", entry.description, "",
             f"- class `{cls}`; robots: " + ", ".join(f"`{n}` ({r.model}, {len(r.joint_names)} joints)"
                                                       for n, r in robots.items()),
             f"- control at {1 / dt:g} Hz ({cfg.sim.decimation} physics steps of {cfg.sim.timestep:g} s); "
             f"episodes of {cfg.env.episode_length} control steps",
             f"- actions: `{cfg.actions.type}`" + (f", prior `{cfg.actions.prior}`, w = {cfg.actions.full_action_weight:g}"
                                                   if cfg.actions.prior else ""),
             f"- style demo: {cfg.style.demo or '-'}; monitored: {', '.join(cfg.monitor) or '-'}",
             f"- networks: {list(cfg.runner.hidden_dims)} {cfg.runner.activation}", ""]
    for group in ("policy", "privileged"):
        terms = getattr(cfg.observations, group)
        lines += [f"**Observations, {group}** (in this order)", ""]
        lines += _table(("term", "function", "params", "robot", "scale", "clip", "noise"),
                        [(k, f"`{t.func}`", _params(t.params), t.robot or "-", _value(t.scale), _value(t.clip),
                          _value(t.noise)) for k, t in terms.items()])
    clipped = "; the sum clipped at 0 from below, `positive_reward`" if getattr(cfg, "positive_reward", False) else ""
    lines += [f"**Rewards** (weight per control step{clipped})", ""]
    lines += _table(("term", "function", "weight", "params", "robot"),
                    [(k, f"`{t.func or k}`", _value(t.weight), _params(t.params), t.robot or "-")
                     if not isinstance(t, (int, float)) else (k, f"`{k}`", _value(float(t)), "-", "-")
                     for k, t in cfg.rewards.items()])
    lines += ["**Commands** (drawn at every reset)", ""]
    lines += _table(("term", "function", "params", "resampled every (s)"),
                    [(k, f"`{t.func}`", _params(t.params), _value(t.resampling_s) if t.resampling_s else "-")
                     for k, t in cfg.commands.items()])
    lines += ["**Events** (reset events: the start state first, all before the commands are drawn)", ""]
    lines += _table(("term", "function", "mode", "params"),
                    [(k, f"`{t.func}`", t.mode + (f" every {_value(t.interval_s)} s" if t.mode == "interval" else ""),
                      _params(t.params)) for k, t in cfg.events.items()])
    lines += ["**Curricula** (at every reset)", ""]
    lines += _table(("term", "function", "params"), [(k, f"`{t.func}`", _params(t.params)) for k, t in cfg.curriculum.items()])
    lines += ["**Terminations**", ""]
    lines += _table(("term", "function", "params", "robot", "ends as"),
                    [(k, f"`{t.func}`", _params(t.params), t.robot or "-", "time-out" if t.time_out else "fall")
                     for k, t in cfg.terminations.items()])
    return lines


def page() -> str:
    from lap_warp.registry import task_names

    lines = ["# The tasks' MDPs", "",
             "Generated from the registered configs by `python -m lap_warp.tools.task_pages --out "
             "docs/task-mdps.md --overwrite`; every value can be set with `--set` or YAML "
             "([configuration](training.md#configuration-set-and-yaml)).", ""]
    for name in task_names():
        lines += task_section(name)
    return "\n".join(lines).rstrip() + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m lap_warp.tools.task_pages", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, help="the page to write (.md)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing page")
    args = parser.parse_args(argv)
    if not args.out.endswith(".md"):
        raise LapWarpError(f"--out must be a .md file, got {args.out}")
    check_output_file(args.out, "--out", args.overwrite)
    text = page()
    with atomic_path(args.out) as tmp:
        tmp.write_text(text)
    print(f"wrote {args.out} ({text.count(chr(10))} lines)")


if __name__ == "__main__":
    run_main(main)
