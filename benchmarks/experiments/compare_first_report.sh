#!/bin/sh
# The first comparison report (docs/results.rst): our DDPG (hyperparams/ddpg_ext.yml), SB3's DDPG with the RL Zoo's
# settings, the td3 and sac presets, 5 seeds, small budgets sized to ~1 hour on 2 shared cores (see the docs).
# Rerun it longer with the same command and larger --n-timesteps / --eval-freq (and a new --output).
OUT=${1:-compare_report}
exec sb3-ddpg-ext compare \
  --env Pendulum-v1 MountainCarContinuous-v0 LunarLanderContinuous-v3 HalfCheetah-v5 \
  --presets ddpg-ext,zoo-ddpg,td3,sac \
  --seeds 5 \
  --n-timesteps 4000 1500 1500 1500 \
  --eval-freq 500 750 750 750 \
  --n-eval-episodes 5 \
  --override learning_starts=500 \
  --n-jobs 2 \
  --output "$OUT"
