"""A training run's progress as records: one JSON line per iteration in ``progress.jsonl`` of its folder.

What a grid's scheduler shows of a running job (its iteration, rate and time
left) is read from here, not parsed out of the printed lines. A line is
appended whole and flushed at once, so a reader sees whole records; a cut
line (a kill mid-write) is skipped by :func:`last_record`.

    {"iteration": 12, "iterations": 300, "steps_per_s": 2345.0, "eta_s": 271.0,
     "train_time_s": 14.2, "time": 1766544000.0}

``iteration`` counts from 0 as the checkpoints do (``model_<iteration>.pt``);
``iterations`` is where this piece of the run ends (a resumed run's total);
``train_time_s`` is this process's training time; ``time`` is the Unix time.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

PROGRESS_FILE = "progress.jsonl"


def progress_record(iteration: int, iterations: int, steps_per_s: float, eta_s: float, train_time_s: float) -> dict:
    return {"iteration": int(iteration), "iterations": int(iterations), "steps_per_s": float(steps_per_s),
            "eta_s": float(eta_s), "train_time_s": float(train_time_s), "time": time.time()}


def append_record(run_dir, record: dict) -> None:
    with open(Path(run_dir) / PROGRESS_FILE, "a") as f:
        f.write(json.dumps(record) + "\n")


def last_record(path) -> dict | None:
    """The newest whole record of a progress file (``path``: the file or its run folder), or None."""
    path = Path(path)
    if path.is_dir():
        path = path / PROGRESS_FILE
    try:
        with open(path, "rb") as f:
            f.seek(0, 2)
            f.seek(max(0, f.tell() - 4096))
            lines = f.read().decode(errors="replace").splitlines()
    except OSError:
        return None
    for line in reversed(lines):
        try:
            record = json.loads(line)
        except ValueError:
            continue
        if isinstance(record, dict) and "iteration" in record:
            return record
    return None
