#!/usr/bin/env bash
# The robot-views change against the commit before it, on one GPU: the
# benchmark of a1_flat_latent at 4096 worlds, 3 repeats of each version in
# separate processes, interleaved (new, old, new, old, ...), so that drifts of
# the card hit both alike.
#
#     scripts/views_gpu_check.sh OLD_TREE RESULTS_DIR
#
# OLD_TREE holds the earlier commit's lap_warp/, tasks/ and robots/ (e.g.
# `git archive <commit> lap_warp tasks robots | tar -x -C OLD_TREE`).
set -euo pipefail
old=${1:?usage: scripts/views_gpu_check.sh OLD_TREE RESULTS_DIR}
results=${2:?usage: scripts/views_gpu_check.sh OLD_TREE RESULTS_DIR}
python=${PYTHON:-python}
here=$(pwd)
mkdir -p "$results"
base=${PYTHONPATH:-}  # the packages (the kit), without either tree: each run puts its own first
for repeat in 0 1 2; do
  for version in new old; do
    tree=$here; [ "$version" = old ] && tree=$(cd "$old" && pwd)
    (cd "$tree" && PYTHONPATH="$base:$tree" "$python" -m lap_warp.tools.bench --task a1_flat_latent --num_envs 4096 \
      --json "$results/bench_${version}_$repeat.json") 2>&1 | tail -n 4 >> "$results/bench.log"
  done
done
