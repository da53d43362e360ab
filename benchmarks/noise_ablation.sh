#!/bin/sh
# The noise ablation (issue 19): Gaussian and Ornstein-Uhlenbeck noise, each constant and scheduled
# (benchmarks/noise_ablation.yml), on MountainCarContinuous-v0 and Pendulum-v1, 10 seeds each: 80 runs.
# Resumable: the grid's Optuna storage is benchmarks/results/noise_ablation/study.db; rerunning this command runs only
# the missing cells (and retries the failed ones). The report: python benchmarks/results_report.py (see docs/results).
# Usage: sh benchmarks/noise_ablation.sh [N_JOBS]   (default 2)
cd "$(dirname "$0")/.." || exit 2
exec sb3-ddpg-ext compare \
  --env MountainCarContinuous-v0 Pendulum-v1 \
  --presets ddpg-ext@gauss-const,ddpg-ext@gauss-sched,ddpg-ext@ou-const,ddpg-ext@ou-sched \
  --variants benchmarks/noise_ablation.yml \
  --seeds 10 \
  --n-timesteps 30000 15000 \
  --eval-freq 3000 1500 \
  --n-eval-episodes 5 \
  --n-jobs "${1:-2}" \
  --output benchmarks/results/noise_ablation
