#!/bin/sh
# The noise ablation's second task (issue 30): FetchReach-v4 without HER (benchmarks/experiments/noise_second_base.yml,
# the sparse reward alone, so exploration decides whether a seed ever sees the goal), the six arms of
# benchmarks/experiments/noise_second.yml, 20,000 steps, 20 seeds per arm. Chosen by a short measurement, the grid's
# first cells (gauss-const, ou-const and pink-const on seeds 0 and 1: docs/noise.rst says what they showed). compare
# runs a grid seed by seed, so that a grid stopped part way holds the same seeds for every arm (a paired design).
# Resumable: the grid's Optuna storage is benchmarks/results/noise_second/study.db; rerunning the
# command runs only the missing cells. Cost: 2-6 min a run on one core (AMD EPYC, 2-4 beside other processes), about
# 8 hours of one core for the 120 runs.
# Usage: sh benchmarks/experiments/noise_second.sh [N_JOBS] [ARMS]
#   (default 1 worker; ARMS a comma-separated list of arms)
cd "$(dirname "$0")/../.." || exit 2
ARMS=${2:-${ARMS:-"gauss-const,gauss-match,ou-const,ou-sched,pink-const,pink-sched"}}
METHODS=$(echo "$ARMS" | tr ',' '\n' | sed 's/^/ddpg-ext@/' | paste -sd, -)
sb3-ddpg-ext compare \
  --env FetchReach-v4 \
  --presets "$METHODS" \
  --hyperparams benchmarks/experiments/noise_second_base.yml \
  --variants benchmarks/experiments/noise_second.yml \
  --seeds 20 \
  --n-timesteps 20000 \
  --eval-freq 2000 \
  --n-eval-episodes 10 \
  --n-jobs "${1:-1}" \
  --no-progress \
  --output benchmarks/results/noise_second
