#!/bin/sh
# The FetchPush-v4 pilot of the robotics row (issue 31): our DDPG + HER with its entry of hyperparams/ddpg_ext.yml
# (the HER paper's settings on one env; untuned) and SB3's own DDPG with the same entry (sb3-ddpg-entry), 2 seeds,
# 50,000 steps, the largest budget that fits these machines: 26 to 68 env steps/s for ours on one AMD EPYC core beside
# other processes (benchmarks/perf/contrib_throughput.py, docs/compare.rst; 68 in the stored pilot, SB3's 47), so 12 to
# 35 min a run. The Zoo's TQC is left out: its FetchPush-v1 entry (batch 2048, [512, 512, 512]) trained 0.8 env
# steps/s here, 17 hours for one such run.
# The HER paper's DDPG needed about 10^6 steps of 38 workers: a pilot at 50k steps that learns nothing says so, and its
# stored cells let a longer --n-timesteps run in another --output later. Resumable (the grid's Optuna storage is
# benchmarks/results/fetchpush_pilot/study.db; rerunning runs only the missing cells).
# Usage: sh benchmarks/experiments/fetchpush_pilot.sh [N_JOBS]   (default 1)
cd "$(dirname "$0")/../.." || exit 2
sb3-ddpg-ext compare --env FetchPush-v4 --presets ddpg-ext,sb3-ddpg-entry --seeds 2 --n-timesteps 50000 \
  --eval-freq 5000 --n-eval-episodes 10 --n-jobs "${1:-1}" --no-progress --output benchmarks/results/fetchpush_pilot
