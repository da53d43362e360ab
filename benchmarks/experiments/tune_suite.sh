#!/bin/sh
# Tuned entries for the suite's envs (issue 19; FetchReach-v4 with HER, issue 31): one search per env, 3 seeds per trial (100, 101, 102: not the suite's
# seeds 0..4), then the best entry retrained on 5 held-out seeds (1000..1004) and written with that result as
# "status: tuned" in benchmarks/results/tune_<ENV>/best_hyperparams.yml (copy it into hyperparams/ddpg_ext.yml and
# sb3_ddpg_ext/hyperparams/ddpg_ext.yml with its comment; python benchmarks/experiments/check_tuned.py then trains it
# with `sb3-ddpg-ext train` on seeds 2000.. and checks the result against the held-out CI).
# Each search starts from the env's entry of benchmarks/experiments/tune_suite_base.yml (the entries before the searches
# tuned them: a stored study resumes only from the entry it was made for).
# The space of an env is benchmarks/experiments/tune_spaces/<ENV>.yml where that file exists (a narrowed default space,
# the file says why), else the package's default space fitted to the budget.
# Resumable: each search's Optuna storage is benchmarks/results/tune_<ENV>/study.db; rerunning finishes the missing
# trials and the missing held-out seeds only (a larger TRIALS continues the search, and the check reruns for a new
# best).
# CANDIDATES: how many of the best trials take the held-out check (--final-candidates; the one that holds best there
# is written). InvertedDoublePendulum-v5's best trial scored 9357 on its 3 seeds and fell at once on 2 of 5 held-out
# seeds, so its check takes the 3 best trials; the others keep the best trial only.
# Usage: sh benchmarks/experiments/tune_suite.sh [N_JOBS]
#   (ENVS / STEPS / TRIALS / CANDIDATES override the lists, same order)
cd "$(dirname "$0")/../.." || exit 2
ENVS=${ENVS:-"Pendulum-v1 MountainCarContinuous-v0 InvertedPendulum-v5 InvertedDoublePendulum-v5 FetchReach-v4"}
STEPS=${STEPS:-"20000 50000 20000 50000 3000"}
TRIALS=${TRIALS:-"12 12 12 12 12"}
CANDIDATES=${CANDIDATES:-"1 1 1 3 1"}
set -- "${1:-2}"
i=1
for ENV in $ENVS; do
  N=$(echo "$STEPS" | cut -d' ' -f$i)
  T=$(echo "$TRIALS" | cut -d' ' -f$i)
  K=$(echo "$CANDIDATES" | cut -d' ' -f$i)
  SPACE=""
  SPACE_FILE="benchmarks/experiments/tune_spaces/$ENV.yml"
  [ -f "$SPACE_FILE" ] && SPACE="--space $SPACE_FILE"
  # A sparse reward: a seed's curve stays flat until its exploration reaches the goal, so the first seed's early
  # evaluations say nothing of the trial; no pruning, one evaluation at the end
  EXTRA=""
  [ "$ENV" = MountainCarContinuous-v0 ] && EXTRA="--pruner none --eval-freq $N"
  # shellcheck disable=SC2086
  sb3-ddpg-ext tune --env "$ENV" --n-trials "$T" --n-timesteps "$N" \
    --hyperparams benchmarks/experiments/tune_suite_base.yml $SPACE $EXTRA --seed 100 --seeds-per-trial 3 \
    --final-seeds 5 --final-candidates "${K:-1}" --n-jobs "$1" --no-progress-bar --output "benchmarks/results/tune_$ENV" || exit $?
  i=$((i + 1))
done
