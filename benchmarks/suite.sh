#!/bin/sh
# The benchmark suite's comparison (issue 19): our DDPG (the env's entry of hyperparams/ddpg_ext.yml), SB3's DDPG with
# the RL Zoo's settings, SB3's TD3 and SAC with the Zoo's settings, 5 seeds each, with each run's final model kept.
# Envs and budgets: edit ENVS / STEPS / FREQS below (one budget and eval frequency per env, in order); docs/results.rst
# says why each. Resumable: the grid's Optuna storage is benchmarks/results/suite/study.db; rerunning the same command
# runs only the missing cells. Changing a budget of a stored grid is refused (use another --output).
# Usage: sh benchmarks/suite.sh [N_JOBS]   (default 2)
cd "$(dirname "$0")/.." || exit 2
ENVS=${ENVS:-"Pendulum-v1 MountainCarContinuous-v0 InvertedPendulum-v5 InvertedDoublePendulum-v5"}
STEPS=${STEPS:-"20000 50000 20000 50000"}
FREQS=${FREQS:-"2000 5000 2000 5000"}
# shellcheck disable=SC2086
exec sb3-ddpg-ext compare \
  --env $ENVS \
  --presets ddpg-ext,zoo-ddpg,zoo-td3,zoo-sac \
  --seeds 5 \
  --n-timesteps $STEPS \
  --eval-freq $FREQS \
  --n-eval-episodes 10 \
  --save-models \
  --n-jobs "${1:-2}" \
  --output benchmarks/results/suite
