#!/usr/bin/env bash
# The four A1 methods in the paper's metric, on one GPU: 3 seeds each at the
# paper's 2M env steps (512 worlds, 163 iterations), then at the defaults
# (4096 worlds, 300 iterations). Every run of a budget is its own sweep (one
# task, one seed, its own JSON) and they all run side by side on the card;
# a sweep resumes from its JSON, so running the script again after a cut call
# redoes only the runs that had not finished.
#
#     scripts/paper_metric_gpu.sh WORK_DIR RESULTS_DIR [SEED ...]
#
# SEEDS (default 0 1 2) are the 4096-world grid's; the 2M grid always runs 0 1 2.
# WORK_DIR gets the runs; RESULTS_DIR the sweeps' JSON (curves and whole-episode
# evaluations) and logs. `python -m lap_warp.tools.report --merge RESULTS_DIR/sweep_2m_*.json`
# makes the tables.
set -euo pipefail
work=${1:?usage: scripts/paper_metric_gpu.sh WORK_DIR RESULTS_DIR [SEED ...]}
results=${2:?usage: scripts/paper_metric_gpu.sh WORK_DIR RESULTS_DIR [SEED ...]}
shift 2
seeds_4096=("${@:-0 1 2}")
python=${PYTHON:-python}
tasks=(a1_flat a1_flat_style a1_flat_latent a1_flat_latent_style)
mkdir -p "$work" "$results"
grid() {  # NAME "SEEDS" then the sweep's budget arguments
  local name=$1 seeds=$2; shift 2
  for seed in $seeds; do
    for task in "${tasks[@]}"; do
      "$python" -m lap_warp.tools.sweep --tasks "$task" --seeds "$seed" "$@" --resume \
        --log_root "$work/logs_$name" --out "$results/sweep_${name}_${task}_s$seed.json" \
        > "$results/sweep_${name}_${task}_s$seed.log" 2>&1 &
    done
  done
  wait
}
grid 2m "0 1 2" --num_envs 512 --env_steps 2e6
grid 4096 "${seeds_4096[*]}" --num_envs 4096 --max_iterations 300
echo "paper metric grids done"
