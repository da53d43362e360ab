#!/bin/sh
# The benchmark suite's comparison (issue 19), one stored grid (benchmarks/results/suite/study.db), 5 seeds per cell,
# each run's final model kept (--save-models), in three steps:
#   1. SB3's DDPG, TD3 and SAC with the RL Zoo's settings (the env's entry of the Zoo's file, else its nearest
#      version, else the file's default) on every env;
#   2. our DDPG (ddpg-ext: the env's entry of hyperparams/ddpg_ext.yml) on the envs of TUNED, those whose entry is
#      "status: tuned" with a held-out check (benchmarks/experiments/tune_suite.sh). An env joins TUNED only once its
#      entry is tuned: a cell is what it runs, so cells of an untuned entry would block the tuned one (the grid refuses
#      a cell that ran with other settings);
#   3. the DDPG-to-TD3 ladder (presets ladder-*, TD3's base settings, one change at a time) on every env.
# Envs and budgets: the table below (env, training steps, evaluation frequency); docs/results.rst says why each.
# Resumable: rerunning the same command runs only the missing cells; changing a stored budget is refused (use
# another --output). STEP=1, 2 or 3 runs one step only.
# Usage: sh benchmarks/experiments/suite.sh [N_JOBS]   (default 2)
cd "$(dirname "$0")/../.." || exit 2
BUDGETS="Pendulum-v1:20000:1000 MountainCarContinuous-v0:50000:2500 InvertedPendulum-v5:20000:1000
InvertedDoublePendulum-v5:50000:5000"
ENVS=${ENVS:-"Pendulum-v1 MountainCarContinuous-v0 InvertedPendulum-v5 InvertedDoublePendulum-v5"}
TUNED=${TUNED:-"Pendulum-v1 MountainCarContinuous-v0 InvertedPendulum-v5 InvertedDoublePendulum-v5"}
BASELINES=${BASELINES:-"zoo-ddpg,zoo-td3,zoo-sac"}
LADDER=${LADDER:-"ladder-ddpg,ladder-cdq,ladder-delay,ladder-smooth,ladder-td3"}
N_JOBS=${1:-2}

# compare METHODS ENV...: one compare over these envs, each with its budget from the table
compare() {
  methods=$1
  shift
  steps=""
  freqs=""
  for env in "$@"; do
    row=$(echo "$BUDGETS" | tr ' ' '\n' | grep "^$env:") || { echo "suite.sh: no budget for $env" >&2; exit 2; }
    steps="$steps $(echo "$row" | cut -d: -f2)"
    freqs="$freqs $(echo "$row" | cut -d: -f3)"
  done
  # shellcheck disable=SC2086
  sb3-ddpg-ext compare --env "$@" --presets "$methods" --seeds 5 --n-timesteps $steps --eval-freq $freqs \
    --n-eval-episodes 10 --save-models --n-jobs "$N_JOBS" --output benchmarks/results/suite || exit $?
}

# shellcheck disable=SC2086
case ${STEP:-all} in
  1) compare "$BASELINES" $ENVS ;;
  2) compare ddpg-ext $TUNED ;;
  3) compare "$LADDER" $ENVS ;;
  all) compare "$BASELINES" $ENVS && compare ddpg-ext $TUNED && compare "$LADDER" $ENVS ;;
  *) echo "suite.sh: STEP is 1, 2, 3 or all" >&2; exit 2 ;;
esac
