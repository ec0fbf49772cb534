#!/usr/bin/env bash
# The four A1 methods in the paper's metric, on one GPU: 3 seeds each at the
# paper's 2M env steps (512 worlds, 163 iterations), then at the defaults
# (4096 worlds, 300 iterations). Each budget runs one sweep per task, the four
# side by side; each sweep rewrites its JSON after every run and resumes from
# it, so running the script again after a cut call redoes only the runs it lacks.
#
#     scripts/paper_metric_gpu.sh WORK_DIR RESULTS_DIR
#
# WORK_DIR gets the runs; RESULTS_DIR the sweeps' JSON (curves and whole-episode
# evaluations) and logs. `python -m lap_warp.tools.report --merge RESULTS_DIR/sweep_2m_*.json`
# makes the tables.
set -euo pipefail
work=${1:?usage: scripts/paper_metric_gpu.sh WORK_DIR RESULTS_DIR}
results=${2:?usage: scripts/paper_metric_gpu.sh WORK_DIR RESULTS_DIR}
python=${PYTHON:-python}
tasks=(a1_flat a1_flat_style a1_flat_latent a1_flat_latent_style)
mkdir -p "$work" "$results"
grid() {  # NAME then the sweep's budget arguments
  local name=$1; shift
  for task in "${tasks[@]}"; do
    "$python" -m lap_warp.tools.sweep --tasks "$task" --seeds 0 1 2 "$@" --resume \
      --log_root "$work/logs_$name" --out "$results/sweep_${name}_$task.json" \
      > "$results/sweep_${name}_$task.log" 2>&1 &
  done
  wait
}
grid 2m --num_envs 512 --env_steps 2e6
grid 4096 --num_envs 4096 --max_iterations 300
echo "paper metric grids done"
