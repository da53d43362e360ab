#!/bin/sh
# The benchmark suite's comparison (issue 19): SB3's DDPG, TD3 and SAC with the RL Zoo's settings (the env's entry of
# the Zoo's file, else its nearest version, else the file's default), 5 seeds each, with each run's final model kept.
# Our DDPG (ddpg-ext, the env's tuned entry of hyperparams/ddpg_ext.yml) and the DDPG-to-TD3 ladder join as METHODS
# once their entries are tuned: new methods are new cells of the same stored grid.
# Envs and budgets: edit ENVS / STEPS / FREQS below (one budget and eval frequency per env, in order); docs/results.rst
# says why each. Resumable: the grid's Optuna storage is benchmarks/results/suite/study.db; rerunning the same command
# runs only the missing cells. Changing a budget of a stored grid is refused (use another --output).
# Usage: sh benchmarks/suite.sh [N_JOBS]   (default 2)
cd "$(dirname "$0")/.." || exit 2
ENVS=${ENVS:-"Pendulum-v1 MountainCarContinuous-v0 InvertedPendulum-v5"}
STEPS=${STEPS:-"20000 50000 20000"}
FREQS=${FREQS:-"1000 2500 1000"}
METHODS=${METHODS:-"zoo-ddpg,zoo-td3,zoo-sac"}
# shellcheck disable=SC2086
exec sb3-ddpg-ext compare \
  --env $ENVS \
  --presets "$METHODS" \
  --seeds 5 \
  --n-timesteps $STEPS \
  --eval-freq $FREQS \
  --n-eval-episodes 10 \
  --save-models \
  --n-jobs "${1:-2}" \
  --output benchmarks/results/suite
