#!/usr/bin/env bash
# First GPU runs of the H1 and rod tasks, side by side on one card:
#   - the H1 walking expert (h1_expert, 4096 worlds), stopped by SIGTERM after
#     H1_SECONDS (it saves a checkpoint and exits), evaluated every 200 iterations;
#   - the rod scene's contact and constraint use at 4096 worlds (the bench's
#     table; its steps/s are not a benchmark when other runs share the card);
#   - a short training of a1x2_rod_latent_style (4096 worlds x ROD_ITERATIONS; 0: none).
#
#     H1_SECONDS=1200 ROD_ITERATIONS=150 scripts/h1_rod_first_gpu.sh WORK_DIR RESULTS_DIR
set -uo pipefail
work=${1:?usage: scripts/h1_rod_first_gpu.sh WORK_DIR RESULTS_DIR}
results=${2:?usage: scripts/h1_rod_first_gpu.sh WORK_DIR RESULTS_DIR}
python=${PYTHON:-python}
mkdir -p "$work" "$results"
timeout -s TERM "${H1_SECONDS:-1200}" "$python" train.py --task h1_expert --num_envs 4096 --max_iterations 3000 \
  --seed 0 --eval_every 200 --log_root "$work/h1" > "$results/h1_expert.log" 2>&1 &
(
  "$python" -m lap_warp.tools.bench --task a1x2_rod --num_envs 4096 --steps 500 --train_iterations 5 \
    --json "$results/bench_a1x2_rod.json" > "$results/bench_a1x2_rod.log" 2>&1
  [ "${ROD_ITERATIONS:-150}" -gt 0 ] && "$python" train.py --task a1x2_rod_latent_style --num_envs 4096 \
    --max_iterations "${ROD_ITERATIONS:-150}" --seed 0 --log_root "$work/rod" > "$results/rod_latent_style.log" 2>&1
) &
wait
echo "h1 and rod runs done"
