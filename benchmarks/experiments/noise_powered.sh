#!/bin/sh
# The powered noise ablation (issue 30) on MountainCarContinuous-v0 at the suite's budget (50,000 steps), 40 seeds per
# arm: the arms of benchmarks/experiments/noise_powered.yml from the frozen entry
# benchmarks/experiments/noise_powered_base.yml. compare runs a grid seed by seed (seed 0 of every arm, then seed 1,
# ...), so that a grid stopped part way holds the same seeds for every arm (a paired design). Resumable: the grid's Optuna storage is benchmarks/results/noise_powered/study.db; rerunning the command
# runs only the missing cells. Cost: 1-3 min a run on one core (AMD EPYC), about 9 hours of one core per 40 seeds of 6
# arms.
# Usage: sh benchmarks/experiments/noise_powered.sh [N_JOBS] [ARMS]
#   (default 1 worker; ARMS a comma-separated list of arms)
cd "$(dirname "$0")/../.." || exit 2
ARMS=${2:-${ARMS:-"gauss-const,gauss-match,ou-const,ou-sched,pink-const,pink-sched"}}
METHODS=$(echo "$ARMS" | tr ',' '\n' | sed 's/^/ddpg-ext@/' | paste -sd, -)
sb3-ddpg-ext compare \
  --env MountainCarContinuous-v0 \
  --presets "$METHODS" \
  --hyperparams benchmarks/experiments/noise_powered_base.yml \
  --variants benchmarks/experiments/noise_powered.yml \
  --seeds 40 \
  --n-timesteps 50000 \
  --eval-freq 2500 \
  --n-eval-episodes 10 \
  --n-jobs "${1:-1}" \
  --no-progress \
  --output benchmarks/results/noise_powered
