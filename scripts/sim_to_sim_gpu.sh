#!/usr/bin/env bash
# The sim-to-sim check of docs/results.md, on one GPU: the main job and its
# style variant trained with the defaults (4096 worlds, 300 iterations) side
# by side, then each policy played back headless in Warp (256 worlds, one
# 1000-step episode each unless it falls) and in classic MuJoCo (32 worlds),
# once at MuJoCo's converged defaults and once at the training solver (5 / 10).
#
#     scripts/sim_to_sim_gpu.sh WORK_DIR [RESULTS_DIR]
#
# WORK_DIR gets the runs and the exports; RESULTS_DIR (default WORK_DIR) the
# summaries and logs alone.
set -euo pipefail
work=${1:?usage: scripts/sim_to_sim_gpu.sh WORK_DIR [RESULTS_DIR]}
results=${2:-$work}
python=${PYTHON:-python}
tasks=(a1_flat_latent a1_flat_latent_style)
mkdir -p "$work" "$results"
for task in "${tasks[@]}"; do
  "$python" train.py --task "$task" --run_name s2s --log_root "$work/logs" > "$work/train_$task.log" 2>&1 &
done
wait
for task in "${tasks[@]}"; do
  tail -n 3 "$work/train_$task.log" >> "$results/train.log"
  "$python" play.py --task "$task" --log_root "$work/logs" --num_envs 256 --steps 1000 --engine mujoco \
    --mujoco_envs 32 --out "$work/play_$task" >> "$results/play.log" 2>&1
  "$python" play.py --task "$task" --log_root "$work/logs" --num_envs 16 --steps 1000 --engine mujoco \
    --mujoco_envs 32 --mujoco_iterations 5 --mujoco_ls_iterations 10 --no_video \
    --out "$work/play_${task}_it5" >> "$results/play.log" 2>&1
  cp "$work/play_$task/summary.json" "$results/summary_$task.json"
  cp "$work/play_${task}_it5/summary.json" "$results/summary_${task}_it5.json"
done
