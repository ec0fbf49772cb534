#!/usr/bin/env bash
# The A1 grids of docs/results.md in the paper's metric, on one GPU:
#   2m        the four A1 methods, 3 seeds, at the paper's 2M env steps (512 worlds, 163 iterations);
#   transfer  the faster and any-direction tasks, PPO and latent, seed 0, 4096 worlds x 40 iterations;
#   4096      the four A1 methods at the defaults (4096 worlds, 300 iterations), one wave per seed,
#             evaluated also after 50 iterations (the earlier 4096 x 50 grid is these runs' prefix).
# Every run is its own sweep (one task, one seed, its own JSON) and the runs of a
# wave go side by side on the card; a sweep resumes from its JSON, so running
# the script again after a cut call redoes only the runs that had not finished.
#
#     PHASES="2m transfer 4096" scripts/paper_metric_gpu.sh WORK_DIR RESULTS_DIR [SEED ...]
#
# SEEDS (default 0 1 2) are the 4096-world grid's. WORK_DIR gets the runs;
# RESULTS_DIR the sweeps' JSON (curves and whole-episode evaluations) and logs.
# `python -m lap_warp.tools.report --merge RESULTS_DIR/sweep_2m_*.json` makes the tables.
set -euo pipefail
work=${1:?usage: scripts/paper_metric_gpu.sh WORK_DIR RESULTS_DIR [SEED ...]}
results=${2:?usage: scripts/paper_metric_gpu.sh WORK_DIR RESULTS_DIR [SEED ...]}
shift 2
seeds_4096=("${@:-0 1 2}")
phases=${PHASES:-2m transfer 4096}
python=${PYTHON:-python}
methods=(a1_flat a1_flat_style a1_flat_latent a1_flat_latent_style)
transfer=(a1_flat_x2 a1_flat_x2_latent a1_flat_x4 a1_flat_x4_latent a1_anydir a1_anydir_latent)
mkdir -p "$work" "$results"
wave() {  # NAME "TASKS" "SEEDS" then the sweep's budget arguments; all its runs side by side
  local name=$1 tasks=$2 seeds=$3; shift 3
  for seed in $seeds; do
    for task in $tasks; do
      "$python" -m lap_warp.tools.sweep --tasks "$task" --seeds "$seed" "$@" --resume \
        --log_root "$work/logs_$name" --out "$results/sweep_${name}_${task}_s$seed.json" \
        > "$results/sweep_${name}_${task}_s$seed.log" 2>&1 &
    done
  done
  wait
}
for phase in $phases; do
  case $phase in
    2m) wave 2m "${methods[*]}" "0 1 2" --num_envs 512 --env_steps 2e6 ;;
    transfer) wave transfer "${transfer[*]}" 0 --num_envs 4096 --max_iterations 40 ;;
    4096) for seed in ${seeds_4096[*]}; do
            wave 4096 "${methods[*]}" "$seed" --num_envs 4096 --max_iterations 300 \
              --set "eval.at=[0.1,0.1667,0.25,0.5,1.0]"
          done ;;
    *) echo "unknown phase '$phase' (2m, transfer, 4096)" >&2; exit 2 ;;
  esac
  echo "phase $phase done"
done
