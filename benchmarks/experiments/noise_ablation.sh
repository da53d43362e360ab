#!/bin/sh
# The noise ablation (issue 19): Gaussian and Ornstein-Uhlenbeck noise, each constant and scheduled
# (benchmarks/experiments/noise_ablation.yml), on Pendulum-v1 and MountainCarContinuous-v0, 10 seeds each: 80 runs, from
# the frozen entries of benchmarks/experiments/noise_ablation_base.yml (Pendulum first: its 40 runs are the cheap half).
# Resumable: the grid's Optuna storage is benchmarks/results/noise_ablation/study.db; rerunning this command runs only
# the missing cells (and retries the failed ones). The report: python benchmarks/report/results_report.py (see
# docs/results).
# Usage: sh benchmarks/experiments/noise_ablation.sh [N_JOBS]   (default 2)
cd "$(dirname "$0")/../.." || exit 2
exec sb3-ddpg-ext compare \
  --env Pendulum-v1 MountainCarContinuous-v0 \
  --presets ddpg-ext@gauss-const,ddpg-ext@gauss-sched,ddpg-ext@ou-const,ddpg-ext@ou-sched \
  --hyperparams benchmarks/experiments/noise_ablation_base.yml \
  --variants benchmarks/experiments/noise_ablation.yml \
  --seeds 10 \
  --n-timesteps 15000 30000 \
  --eval-freq 1500 3000 \
  --n-eval-episodes 5 \
  --n-jobs "${1:-2}" \
  --output benchmarks/results/noise_ablation
