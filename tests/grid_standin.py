"""A stand-in for a grid's training job (tests/test_ray_grid.py): cheap, deterministic, and cut like one.

    python tests/grid_standin.py RUN_DIR --iterations N --seed S [--step_s 0.1]

Iterates a float64 state, saving it in RUN_DIR/checkpoint.json (atomically) and appending a progress
record (lap_warp.learn.progress) after every iteration; on SIGTERM it stops after the iteration, as a
training run does. Run again, it continues from its checkpoint. At the end RUN_DIR/result.json holds
the state and the iterations each piece started at.
"""

import argparse
import json
import math
import os
import signal
import time
from pathlib import Path

from lap_warp.files import write_json
from lap_warp.learn.progress import append_record, progress_record

parser = argparse.ArgumentParser()
parser.add_argument("run_dir")
parser.add_argument("--iterations", type=int, required=True)
parser.add_argument("--seed", type=int, required=True)
parser.add_argument("--step_s", type=float, default=0.1)
args = parser.parse_args()
run_dir = Path(args.run_dir)
run_dir.mkdir(parents=True, exist_ok=True)
(run_dir / "pid").write_text(str(os.getpid()))
print(f"run folder {run_dir}", flush=True)
checkpoint = run_dir / "checkpoint.json"
state = json.loads(checkpoint.read_text()) if checkpoint.exists() else \
    {"next": 0, "x": float(args.seed) + 0.5, "started_at": []}
state["started_at"].append(state["next"])
stop = []
signal.signal(signal.SIGTERM, lambda signum, frame: stop.append(signum))
t0 = time.monotonic()
while state["next"] < args.iterations and not stop:
    it = state["next"]
    time.sleep(args.step_s)
    state["x"] = math.sin(3.7 * state["x"] + 0.01 * it) + math.exp(-state["x"] ** 2)
    state["next"] = it + 1
    write_json(checkpoint, state)
    spent = time.monotonic() - t0
    append_record(run_dir, progress_record(it, args.iterations, 1.0 / args.step_s,
                                           args.step_s * (args.iterations - it - 1), spent))
if stop:
    raise SystemExit(128 + signal.SIGTERM)
write_json(run_dir / "result.json", {"x": state["x"].hex(), "iterations": state["next"],
                                     "started_at": state["started_at"]})
