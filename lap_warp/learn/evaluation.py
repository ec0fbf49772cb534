"""Results in the paper's metric: whole episodes of the policy's mean action.

From a reset, each world runs one episode, to its time-out or to the step
that ends it early; what comes after that step (the world restarts at once)
is not counted. An episode's task return is the sum of its unweighted
``task`` term (at most the episode length, 1000, for a term in [0, 1]), and
its style return that of ``style``: an early fall costs every step it did
not take. Beside them, the per-step means over the same steps.

During training, ``Evaluator`` runs this on a task instance of its own (the
training worlds are not touched) at fixed fractions of the run's iterations
(``eval.at``) and every ``eval.every`` iterations, with the start states of
one seed each time, and writes TensorBoard's ``Eval/...`` and one JSON line
per evaluation to ``eval.jsonl`` in the run folder. A velocity-command task
is also judged on a fixed command grid (``lap_warp.learn.velocity_eval``):
tracking, falls with randomisation off and on, pushes and energy, under the
key ``velocity`` (``Eval/velocity/...``), at the last point unless
``eval.velocity`` says otherwise. A task with a terrain is also judged per terrain
type and level (``lap_warp.learn.terrain_eval``): the share of episodes that cross
their cell without a fall, the share that climbs 10 cm stairs and 20 degree slopes, and
the mean level training has reached, under the key ``terrain`` (``Eval/terrain/...``),
at the last point unless ``eval.terrain`` says otherwise.
"""

from __future__ import annotations

import copy
import json
import math
import time
from pathlib import Path

import torch

from lap_warp.errors import LapWarpError
from lap_warp.learn import terrain_eval, velocity_eval

# A policy walks when at least this share of its evaluation episodes reach the time-out.
WALKS_SHARE = 0.95
EVAL_FILE = "eval.jsonl"
ENDED_CHECK_EVERY = 50  # steps between the checks whether every evaluation episode has ended


class EpisodeScores:
    """The first episode of each of ``n`` worlds, accumulated step by step on the device."""

    def __init__(self, n: int, device):
        zeros = lambda dtype=torch.float32: torch.zeros(n, dtype=dtype, device=device)  # noqa: E731
        self.running = torch.ones(n, dtype=torch.bool, device=device)
        self.task_return, self.style_return, self.reward_return = zeros(), zeros(), zeros()
        self.length = zeros(torch.long)
        self.fell, self.timed_out, self.diverged = (zeros(torch.bool) for _ in range(3))
        self.succeeded, self.reached = zeros(torch.bool), zeros(torch.bool)
        self.has_task = self.has_style = self.has_success = self.has_reached = False
        self.cause_names: list[str] = []
        self.causes = None  # [n, terms]: the termination terms true at the step the episode fell
        self.can_fall = True  # False once a step shows the task has no termination term (the half-cheetah)

    def add(self, *, done, fell, time_out, diverged, reward, task=None, style=None, success=None,
            reached=None, causes=None, cause_names=None) -> None:
        """One step of every world ([n] each); a world counts until its episode's first end."""
        live = self.running
        self.length += live.long()
        self.reward_return += torch.where(live, reward, 0.0)
        if task is not None:
            self.has_task = True
            self.task_return += torch.where(live, task, 0.0)
        if style is not None:
            self.has_style = True
            self.style_return += torch.where(live, style, 0.0)
        if success is not None:  # a task's own success, where an episode ends now
            self.has_success = True
            self.succeeded |= live & success
        if reached is not None:  # the episode that ends now came near its goal at some step (the rod task)
            self.has_reached = True
            self.reached |= live & reached
        if causes is not None and not causes.shape[1]:
            self.can_fall = False
        if causes is not None and causes.shape[1]:
            if self.causes is None:
                self.cause_names = list(cause_names)
                self.causes = torch.zeros(causes.shape, dtype=torch.bool, device=causes.device)
            self.causes |= (live & fell).unsqueeze(1) & causes
        self.fell |= live & fell
        self.timed_out |= live & time_out
        self.diverged |= live & diverged
        self.running = live & ~done

    def add_task_step(self, task, reward, done) -> None:
        """The step ``task`` has just taken, read from its flags and reward terms."""
        values = task.rewards.last_values
        diverged = task.nonfinite | task.capacity_overflow
        self.add(done=done, fell=task.terminated & ~diverged, time_out=task.time_out, diverged=diverged,
                 reward=reward, task=values.get("task"), style=values.get("style"),
                 success=getattr(task, "last_success", None), reached=getattr(task, "last_reached", None),
                 causes=task.terminations.last_values, cause_names=task.terminations.names)

    def result(self) -> dict:
        """Means over the episodes that ended (one host read); ``None`` where a term is absent."""
        ended = ~self.running
        n = int(ended.sum())
        out = {"episodes": n, "running": int(self.running.sum())}
        if n == 0:
            return out
        e = ended.float()
        steps = float((self.length * ended).sum())

        def mean_std(values):
            picked = values[ended].double()
            return float(picked.mean()), float(picked.std(unbiased=False))

        task_mean, task_std = mean_std(self.task_return) if self.has_task else (None, None)
        style_mean, style_std = mean_std(self.style_return) if self.has_style else (None, None)
        time_out_share = float((self.timed_out.float() * e).sum()) / n
        out |= {
            "task_return": task_mean, "task_return_std": task_std,
            "style_return": style_mean, "style_return_std": style_std,
            "return": mean_std(self.reward_return)[0],
            "fall_share": float((self.fell.float() * e).sum()) / n,
            "time_out_share": time_out_share,
            "diverged_share": float((self.diverged.float() * e).sum()) / n,
            "episode_length": steps / n,
            "task_per_step": float((self.task_return * e).sum()) / steps if self.has_task else None,
            "style_per_step": float((self.style_return * e).sum()) / steps if self.has_style else None,
            # "walks" means nothing where no episode can end early: every one reaches the time-out.
            "walks": time_out_share >= WALKS_SHARE if self.can_fall else None,
            "success_share": float((self.succeeded.float() * e).sum()) / n if self.has_success else None,
            "reached_share": float((self.reached.float() * e).sum()) / n if self.has_reached else None,
        }
        if self.causes is not None:  # a fall can cross several limits at once: the shares may sum above it
            shares = (self.causes.float() * e.unsqueeze(1)).sum(0) / n
            out["fall_causes"] = {name: float(v) for name, v in zip(self.cause_names, shares.tolist())}
        return out


def record_falls(record: dict):
    """[T, N] of a recorded rollout: the steps that ended an episode in a fall (a termination
    that is no divergence or capacity overflow)."""
    return record["terminated"] & ~(record["nonfinite"] | record["capacity_overflow"])


def scores_of_record(record: dict) -> dict:
    """The first episode of each world of a recorded rollout (``lap_warp.output.rollout``)."""
    done = torch.as_tensor(record["done"])
    scores = EpisodeScores(done.shape[1], "cpu")
    diverged = torch.as_tensor(record["nonfinite"] | record["capacity_overflow"])
    falls = torch.as_tensor(record_falls(record))
    cause_names = [str(n) for n in record["fall_term_names"]] if "fall_term_names" in record else []
    for t in range(done.shape[0]):
        at = lambda key, t=t: torch.as_tensor(record[key][t]) if key in record else None  # noqa: E731
        scores.add(done=done[t], fell=falls[t],
                   time_out=at("time_out"), diverged=diverged[t], reward=at("reward"),
                   task=at("reward_task"), style=at("reward_style"), success=at("success"), reached=at("reached"),
                   causes=at("fall_terms"), cause_names=cause_names)
    return scores.result()


def evaluate(task, act, seed: int, prepare=None, track=None) -> dict:
    """One whole episode in every world of ``task`` from its resets, drawn with
    ``seed``, with ``act(obs) -> raw action``; the scores and the time taken.
    ``prepare() -> obs``, if given, runs after the reset (a held command);
    ``track(step, live, done)`` after every step, ``live`` [N] where the first
    episode ran into the step."""
    started = time.time()
    task.generator.manual_seed(seed)
    obs = task.reset_all(keep_place=False)
    if prepare is not None:
        obs = prepare()
    scores = EpisodeScores(task.num_envs, task.device)
    with torch.no_grad():
        for t in range(task.max_episode_length):  # every episode has ended by its time-out
            obs, reward, done, _ = task.step(act(obs))
            if track is not None:
                track(t, scores.running, done)
            scores.add_task_step(task, reward, done)
            # Stop once every first episode has ended (the read waits for the device: rarely).
            if (t + 1) % ENDED_CHECK_EVERY == 0 and not bool(scores.running.any()):
                break
    return scores.result() | {"num_envs": task.num_envs, "time_s": time.time() - started}


def velocity_set(task, act, seed: int, skip_s: float) -> dict:
    """The velocity figures of whole episodes of ``task`` on the command grid (``velocity_eval``)."""
    run = velocity_eval.GridRun(task, skip_s)
    run.start()
    try:
        base = evaluate(task, act, seed, prepare=run.prepare, track=run.track)
    finally:
        run.release()  # the worlds draw their commands again, for the next evaluation
    return run.finish(base)


def cell_set(task, act, seed: int, cells, speed: float) -> tuple:
    """Whole episodes of ``task`` from the cells ``cells`` (([N] rows, [N] columns)), each world
    walking forward at ``speed`` m/s (``terrain_eval``); the cells' episode and crossing counts."""
    run = terrain_eval.CellRun(task, *cells, speed)
    run.start()
    try:
        evaluate(task, act, seed, prepare=run.prepare, track=run.track)
    finally:
        run.release()  # the worlds go back to their curriculum's cells and draw their commands again
    return run.shares()


def terrain_sets(task, act, seed: int, speed: float, training_task=None) -> dict:
    """The terrain figures of ``task`` (``terrain_eval``): the grid set and the climb set, and the
    mean level of ``training_task``'s curriculum where given."""
    started, terrain = time.time(), task.terrain
    out = {"speed": speed, "grid": terrain_eval.grid_result(
        terrain, *cell_set(task, act, seed, terrain_eval.grid_cells(terrain, task.num_envs), speed))}
    climb = terrain_eval.climb_cells(terrain, task.num_envs)
    if climb is not None:
        out["climb"] = terrain_eval.climb_result(terrain, *cell_set(task, act, seed, climb, speed))
    reached = terrain_eval.levels_reached(training_task) if training_task is not None else None
    return out | ({"level_reached": reached} if reached else {}) | {"time_s": time.time() - started}


def eval_iterations(start: int, count: int, fractions, every: int, budget_start: int | None = None) -> set[int]:
    """Indices (rsl-rl's, from 0) of the iterations after which a run of
    ``count`` iterations from ``start`` is evaluated: ``fractions`` of the
    budget that begins at ``budget_start`` (default ``start``) and ends with
    the run, so a run continued after a cut (``budget_start=0``) keeps the
    points of the run it continues."""
    last = start + count - 1
    first = start if budget_start is None else budget_start
    points = {first + max(1, round(f * (last + 1 - first))) - 1 for f in fractions}
    if every > 0:
        points |= {it for it in range(start, last + 1) if (it + 1) % every == 0}
    return {it for it in points if start <= it <= last}


class Evaluator:
    """Evaluations of a training run's policy on worlds of their own."""

    def __init__(self, task_class, cfg, device: str):
        self.cfg = cfg.eval
        eval_cfg = copy.deepcopy(cfg)
        eval_cfg.env.num_envs = cfg.eval.num_envs
        self.seed = cfg.env.seed + cfg.eval.seed_offset
        eval_cfg.env.seed = self.seed
        self.task = task_class(eval_cfg, device)
        # The velocity sets' worlds by name (the evaluation worlds themselves where the config
        # is theirs), made now so that a bad config stops the run before it trains.
        self.velocity_tasks = {}
        if cfg.eval.velocity != "off" and velocity_eval.held_command_term(self.task) is not None:
            self.velocity_tasks = {name: self.task if c is None else task_class(c, device)
                                   for name, c in velocity_eval.velocity_cfgs(eval_cfg).items()}
        # The terrain sets run without randomisation, on the velocity sets' nominal worlds where they exist.
        self.terrain_task = None
        if cfg.eval.terrain != "off" and terrain_eval.applies(self.task):
            nominal = velocity_eval.velocity_cfgs(eval_cfg)["nominal"]
            self.terrain_task = self.velocity_tasks.get("nominal") or (
                self.task if nominal is None else task_class(nominal, device))
        self.iterations: set[int] = set()
        self.log_dir: Path | None = None
        self.total_time_s = 0.0
        self.times_s: dict[tuple[bool, bool], list[float]] = {}  # seconds of past evaluations, by their sets

    @staticmethod
    def wanted(cfg) -> bool:
        """Whether ``cfg`` asks for evaluations; a bad ``eval`` setting is an error here."""
        e = cfg.eval
        if e.num_envs < 0 or e.every < 0:
            raise LapWarpError(f"eval.num_envs and eval.every must be >= 0, got {e.num_envs} and {e.every}")
        bad = [f for f in e.at if not 0.0 < f <= 1.0]
        if bad:
            raise LapWarpError(f"eval.at holds fractions of the run's iterations in (0, 1], got {bad}")
        if e.velocity not in velocity_eval.MODES:
            raise LapWarpError(f"eval.velocity must be one of {list(velocity_eval.MODES)}, got '{e.velocity}'")
        if e.terrain not in terrain_eval.MODES:
            raise LapWarpError(f"eval.terrain must be one of {list(terrain_eval.MODES)}, got '{e.terrain}'")
        if not e.terrain_speed > 0:
            raise LapWarpError(f"eval.terrain_speed must be > 0 m/s, got {e.terrain_speed}")
        if not (e.velocity_skip_s >= 0 and e.push_velocity >= 0 and e.push_interval_s > 0):
            raise LapWarpError(f"eval.velocity_skip_s and eval.push_velocity must be >= 0 and eval.push_interval_s "
                               f"> 0, got {e.velocity_skip_s}, {e.push_velocity} and {e.push_interval_s}")
        return e.num_envs > 0 and (bool(e.at) or e.every > 0)

    def plan(self, start: int, count: int, budget_start: int | None = None) -> None:
        self.iterations = eval_iterations(start, count, self.cfg.at, self.cfg.every, budget_start)

    def due(self, it: int) -> bool:
        """Whether an evaluation is planned after iteration ``it``."""
        return it in self.iterations

    def _kind(self, it: int) -> tuple[bool, bool]:
        return self.velocity_due(it), self.terrain_due(it)

    def expected_left_s(self, start: int) -> float:
        """The seconds the evaluations planned after iterations ``start`` on will take, each as the
        past ones of its kind did (with the velocity or terrain sets, or without), else as any past
        one; 0 before the first."""
        past = [t for times in self.times_s.values() for t in times]
        if not past:
            return 0.0
        fallback = sum(past) / len(past)
        left = 0.0
        for it in self.iterations:
            if it >= start:
                times = self.times_s.get(self._kind(it))
                left += sum(times) / len(times) if times else fallback
        return left

    def velocity_due(self, it: int) -> bool:
        """Whether the evaluation after ``it`` also runs the velocity sets: at every point
        (``eval.velocity`` "all"), or at the last one planned (or unplanned: a single one)."""
        if not self.velocity_tasks:
            return False
        return self.cfg.velocity == "all" or not self.iterations or it >= max(self.iterations)

    def terrain_due(self, it: int) -> bool:
        """Whether the evaluation after ``it`` also runs the terrain sets (as ``velocity_due``)."""
        if self.terrain_task is None:
            return False
        return self.cfg.terrain == "all" or not self.iterations or it >= max(self.iterations)

    def __call__(self, it: int, runner) -> dict | None:
        """Evaluate after iteration ``it`` if it is one of the planned ones."""
        if not self.due(it):
            return None
        steps = (it + 1) * runner.cfg["num_steps_per_env"] * runner.env.num_envs * runner.gpu_world_size
        return self.run(runner.alg.get_policy(), it, steps, runner.train_time_s(), runner.progress,
                        runner.logger.writer, training_task=getattr(runner.env, "task", None))

    def run(self, policy, iteration: int, env_steps: int, train_time_s: float, progress: float = 1.0,
            writer=None, training_task=None) -> dict:
        """Evaluate ``policy`` as it acts at ``progress`` of training; record the result
        (TensorBoard ``writer`` if given, ``eval.jsonl`` in ``log_dir`` if set) and print it.
        ``training_task``: the training worlds, whose curricula the evaluation worlds take (their command
        ranges and terrain levels) and whose terrain levels the terrain figures report."""
        state = self.task.set_training_progress(progress)  # the policy acts as it does in training there
        curricula = getattr(training_task, "curriculum", None)
        if curricula is not None:  # and its worlds draw from the training's curricula (command ranges, levels)
            self.task.curriculum.load_state_dict(curricula.state_dict())
            self.task.episode_steps.zero_()  # as loaded: the start's reset judges no earlier evaluation's episodes
        result = evaluate(self.task, policy, self.seed) | state
        if self.velocity_due(iteration):
            started = time.time()
            sets = {name: velocity_set(task, policy, self.seed, self.cfg.velocity_skip_s)
                    for name, task in self.velocity_tasks.items()}
            result["velocity"] = sets | {"skip_s": self.cfg.velocity_skip_s, "grid": {
                "vx": list(velocity_eval.GRID_VX), "vy": list(velocity_eval.GRID_VY),
                "wz": list(velocity_eval.GRID_WZ)}, "time_s": time.time() - started}
            result["time_s"] += result["velocity"]["time_s"]
        if self.terrain_due(iteration):
            result["terrain"] = terrain_sets(self.terrain_task, policy, self.seed, self.cfg.terrain_speed,
                                             training_task)
            result["time_s"] += result["terrain"]["time_s"]
        self.total_time_s += result["time_s"]
        self.times_s.setdefault(self._kind(iteration), []).append(result["time_s"])
        result |= {"iteration": iteration, "env_steps": env_steps, "train_time_s": train_time_s,
                   "eval_time_total_s": self.total_time_s}
        if writer is not None:
            for key, value in result.items():
                if isinstance(value, (int, float)) and key not in ("iteration", "num_envs") and \
                        not (isinstance(value, float) and math.isnan(value)):
                    writer.add_scalar(f"Eval/{key}", float(value), iteration)
            for term, share in (result.get("fall_causes") or {}).items():
                writer.add_scalar(f"Eval/fall_cause/{term}", share, iteration)
            for tag, value in velocity_eval.scalars(result.get("velocity") or {}):
                writer.add_scalar(f"Eval/{tag}", value, iteration)
            for tag, value in velocity_eval.scalars(result.get("terrain") or {}, "terrain"):
                writer.add_scalar(f"Eval/{tag}", value, iteration)
        if self.log_dir is not None:
            with open(self.log_dir / EVAL_FILE, "a") as f:  # a crash loses at most the line being written
                f.write(json.dumps(result) + "\n")
        print(eval_line(result), flush=True)
        return result


def fall_causes_text(r: dict) -> str:
    """`` (a_low 12.5, heights_apart 3.1)``: the shares (%) of episodes that fell by each term, largest
    first; empty where none fell or the causes are not recorded."""
    causes = sorted(((k, v) for k, v in (r.get("fall_causes") or {}).items() if v > 0), key=lambda kv: -kv[1])
    return f" ({', '.join(f'{k} {100 * v:.1f}' for k, v in causes)})" if causes else ""


def eval_line(r: dict) -> str:
    """``eval it 29: task return 812.3 ± 40.1, style return 501.2 ± 30.0 | falls 3.1 %, time-outs 96.9 % (walks) | 2.1 s``"""
    def ret(name):
        return "-" if r.get(name) is None else f"{r[name]:.1f} ± {r[name + '_std']:.1f}"

    if not r.get("episodes"):
        return f"eval it {r.get('iteration', '-')}: no episode ended"
    walks = " (walks)" if r["walks"] else ""
    falls = fall_causes_text(r)
    if r.get("success_share") is not None:
        walks += f", success {100 * r['success_share']:.1f} %"
    if r.get("reached_share") is not None:
        walks += f", reached {100 * r['reached_share']:.1f} %"
    return (f"eval it {r.get('iteration', '-')}: task return {ret('task_return')}, style return {ret('style_return')} "
            f"over {r['episodes']} episodes | falls {100 * r['fall_share']:.1f} %{falls}, "
            f"time-outs {100 * r['time_out_share']:.1f} %{walks} | ep len {r['episode_length']:.0f}"
            f"{velocity_eval.velocity_line(r['velocity']) if r.get('velocity') else ''}"
            f"{terrain_eval.terrain_line(r['terrain']) if r.get('terrain') else ''} | {r.get('time_s', 0.0):.1f} s")


def read_evals(run_dir: Path) -> list[dict]:
    """The evaluations of one run, in order of iteration (a last line cut by a crash is
    skipped; of an iteration evaluated twice, by a run continued from an earlier checkpoint, the later)."""
    path = Path(run_dir) / EVAL_FILE
    if not path.is_file():
        return []
    evals = {}
    for line in path.read_text().splitlines():
        try:
            record = json.loads(line)
        except ValueError:
            continue
        evals[record.get("iteration")] = record
    return sorted(evals.values(), key=lambda e: (e.get("iteration") is None, e.get("iteration") or 0))
