#!/bin/sh
# The benchmark suite's comparison (issue 19), one stored grid (benchmarks/results/suite/study.db), 5 seeds per cell,
# each run's final model kept (--save-models), in three steps:
#   1. SB3's DDPG, TD3 and SAC with the RL Zoo's settings (the env's entry of the Zoo's file, else its nearest
#      version, else the file's default) on every env;
#   2. our DDPG (ddpg-ext: the env's entry of hyperparams/ddpg_ext.yml) on the envs of TUNED, those whose entry is
#      "status: tuned" with a held-out check (benchmarks/experiments/tune_suite.sh). An env joins TUNED only once its
#      entry is tuned: a cell is what it runs, so cells of an untuned entry would block the tuned one (the grid refuses
#      a cell that ran with other settings);
#   3. the DDPG-to-TD3 ladder (presets ladder-*, TD3's base settings, one change at a time) on every env;
#   4. sb3-contrib's TQC and CrossQ with the Zoo's entries (zoo-tqc, zoo-crossq) on CONTRIB_ENVS (Pendulum-v1 and
#      MountainCarContinuous-v0: their cost, docs/compare.rst, rules out the MuJoCo envs on these machines);
#   5. the robotics row on FetchReach-v4 with HER: our DDPG with its tuned entry (ddpg-ext), SB3's own DDPG with the
#      same entry (sb3-ddpg-entry: the difference is the implementation), the Zoo's TQC and SAC (zoo-tqc, zoo-sac:
#      the Zoo's FetchReach-v1 entries, mapped explicitly; docs/compare.rst).
# Envs and budgets: the table below (env, training steps, evaluation frequency); docs/results.rst says why each.
# Resumable: rerunning the same command runs only the missing cells; changing a stored budget is refused (use
# another --output). STEP=1, 2 or 3 runs one step only.
# Usage: sh benchmarks/experiments/suite.sh [N_JOBS]   (default 2)
cd "$(dirname "$0")/../.." || exit 2
BUDGETS="Pendulum-v1:20000:1000 MountainCarContinuous-v0:50000:2500 InvertedPendulum-v5:20000:1000
InvertedDoublePendulum-v5:50000:5000 FetchReach-v4:3000:250"
ENVS=${ENVS:-"Pendulum-v1 MountainCarContinuous-v0 InvertedPendulum-v5 InvertedDoublePendulum-v5"}
TUNED=${TUNED:-"Pendulum-v1 MountainCarContinuous-v0 InvertedPendulum-v5 InvertedDoublePendulum-v5"}
BASELINES=${BASELINES:-"zoo-ddpg,zoo-td3,zoo-sac"}
LADDER=${LADDER:-"ladder-ddpg,ladder-cdq,ladder-delay,ladder-smooth,ladder-td3"}
CONTRIB=${CONTRIB:-"zoo-tqc,zoo-crossq"}
CONTRIB_ENVS=${CONTRIB_ENVS:-"Pendulum-v1 MountainCarContinuous-v0"}
ROBOTICS=${ROBOTICS:-"ddpg-ext,sb3-ddpg-entry,zoo-tqc,zoo-sac"}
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

# fetch_tuned: whether FetchReach-v4's entry of hyperparams/ddpg_ext.yml is tuned (its comment says "status:
# tuned"); its cells would otherwise store the untuned entry, which the grid then holds to
fetch_tuned() {
  awk '/^#/ { block = block $0 "\n"; next } /^FetchReach-v4:/ { printf "%s", block; exit } { block = "" }' \
    hyperparams/ddpg_ext.yml | grep -q "^# status: tuned" && return 0
  echo "suite.sh: FetchReach-v4's entry is not tuned yet (tune_suite.sh with ENVS=FetchReach-v4): step 5 waits" >&2
  return 2
}

# shellcheck disable=SC2086
case ${STEP:-all} in
  1) compare "$BASELINES" $ENVS ;;
  2) compare ddpg-ext $TUNED ;;
  3) compare "$LADDER" $ENVS ;;
  4) compare "$CONTRIB" $CONTRIB_ENVS ;;
  5) fetch_tuned && compare "$ROBOTICS" FetchReach-v4 ;;
  all) compare "$BASELINES" $ENVS && compare ddpg-ext $TUNED && compare "$LADDER" $ENVS &&
    compare "$CONTRIB" $CONTRIB_ENVS && { fetch_tuned && compare "$ROBOTICS" FetchReach-v4 || true; } ;;
  *) echo "suite.sh: STEP is 1, 2, 3, 4, 5 or all" >&2; exit 2 ;;
esac
