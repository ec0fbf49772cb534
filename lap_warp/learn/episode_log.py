"""rsl-rl's logger, kept free of host syncs in the rollout, and the one line per
iteration it prints."""

from __future__ import annotations

import contextlib
import datetime
import io

import torch
from rsl_rl.utils.logger import Logger

from lap_warp.learn.progress import append_record, progress_record


class EpisodeLogger(Logger):
    """rsl-rl's logger without a host sync per step, and one line per iteration.

    rsl-rl's own logger copies the returns of finished episodes to the host
    at every step; this one sums them on the device and hands rsl-rl the mean
    return and length of the episodes that ended in the iteration, once per
    iteration (so "Mean reward" is that mean, not a mean over the last 100
    episodes). rsl-rl prints a block of about 30 lines per iteration; unless
    ``verbose``, this logger prints one line instead (``compact_line``), and
    TensorBoard gets the same scalars either way. ``on_iteration(it)`` is
    called after each iteration's log."""

    verbose: bool = False
    on_iteration = None
    before_stop = None  # called once training ends, before the writer finishes (the last videos)
    _first_iteration_s = 0.0  # this process's first iteration, left out of the time left's pace
    extra_left_s = None  # extra_left_s(it) -> s the run spends after iteration it outside its iterations

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        zero = lambda: torch.zeros((), device=self.device)  # noqa: E731
        self._ended, self._ended_return, self._ended_length = zero(), zero(), zero()

    def process_env_step(self, rewards, dones, extras, intrinsic_rewards=None) -> None:
        if self.writer is None:
            return
        if "log" in extras:
            self.ep_extras.append(extras["log"])
        self.cur_reward_sum += rewards
        self.cur_episode_length += 1
        ended = dones > 0
        self._ended += ended.sum()
        self._ended_return += torch.where(ended, self.cur_reward_sum, 0.0).sum()
        self._ended_length += torch.where(ended, self.cur_episode_length, 0.0).sum()
        self.cur_reward_sum.masked_fill_(ended, 0.0)
        self.cur_episode_length.masked_fill_(ended, 0.0)

    def flush_ended(self) -> None:
        """Move the iteration's ended-episode means into rsl-rl's buffers."""
        count, total_return, total_length = torch.stack((self._ended, self._ended_return, self._ended_length)).tolist()
        if count > 0:  # otherwise the previous iteration's means stand
            self.rewbuffer.clear()
            self.lenbuffer.clear()
            self.rewbuffer.append(total_return / count)
            self.lenbuffer.append(total_length / count)
            for total in (self._ended, self._ended_return, self._ended_length):
                total.zero_()

    def _extras_mean(self, key: str) -> float | None:
        values = [torch.as_tensor(e[key], dtype=torch.float32).mean() for e in self.ep_extras if key in e]
        return float(torch.stack(values).mean()) if values else None

    def log(self, it: int, start_it: int, total_it: int, collect_time: float, learn_time: float, **kwargs) -> None:
        if self.writer is not None:
            self.flush_ended()
        compact = self.writer is not None and not self.verbose
        # Read before rsl-rl clears them.
        values = {name: self._extras_mean(key) for name, key in COMPACT_TERMS.items()} if compact else {}
        with contextlib.redirect_stdout(io.StringIO()) if compact else contextlib.nullcontext():
            super().log(it=it, start_it=start_it, total_it=total_it, collect_time=collect_time,
                        learn_time=learn_time, **kwargs)
        if self.writer is not None:
            steps = self.cfg["num_steps_per_env"] * self.num_envs * self.gpu_world_size
            steps_per_s = steps / max(collect_time + learn_time, 1e-9)
            done_it = it + 1 - start_it
            if done_it == 1:
                self._first_iteration_s = self.tot_time
            eta = time_left_s(self.tot_time, self._first_iteration_s, done_it, total_it - start_it - done_it)
            if self.extra_left_s is not None:  # the evaluations still planned
                eta += self.extra_left_s(it)
            if self.log_dir:  # the record a grid's scheduler follows (lap_warp.learn.progress)
                append_record(self.log_dir, progress_record(it, total_it, steps_per_s, eta, self.tot_time))
            if compact:
                print(compact_line(it, total_it, steps_per_s, eta, values), flush=True)
        if self.on_iteration is not None:
            self.on_iteration(it)

    def stop_logging_writer(self) -> None:
        if self.before_stop is not None:
            self.before_stop()
        super().stop_logging_writer()


def time_left_s(elapsed_s: float, first_s: float, done: int, left: int) -> float:
    """The time ``left`` iterations take, paced by this process's ``done`` ones (``elapsed_s`` in
    all) after its first (``first_s``), which holds the kernels' compiles and graph captures. With
    one done, that one paces them."""
    per = (elapsed_s - first_s) / (done - 1) if done > 1 else elapsed_s / max(done, 1)
    return per * left


# The compact line's values: name -> key of the task's episode log (lap_warp.task).
COMPACT_TERMS = {"task": "Rollout/task_per_step", "style": "Rollout/style_per_step",
                 "length": "Episode/length", "falls": "Episode/fall"}


def compact_line(it: int, total_it: int, steps_per_s: float, eta_s: float, values: dict) -> str:
    """``it  12/300 | 2,345 steps/s | ETA 0:04:31 | task 0.512 style 0.301 per step | ep len 87.0 | falls 92 %``:
    ``it`` is rsl-rl's iteration index (from 0, as in model_<it>.pt), the
    rewards are the rollout's per-step means, the length and fall share those
    of the episodes that ended in it ('-' where none did)."""
    def fmt(value, spec, unit=""):
        return "-" if value is None else format(value, spec) + unit

    falls = None if values["falls"] is None else 100 * values["falls"]
    return (f"it {it:>{len(str(total_it))}}/{total_it} | {steps_per_s:,.0f} steps/s | "
            f"ETA {datetime.timedelta(seconds=int(eta_s))} | task {fmt(values['task'], '.3f')} "
            f"style {fmt(values['style'], '.3f')} per step | ep len {fmt(values['length'], '.1f')} | "
            f"falls {fmt(falls, '.0f', ' %')}")
