# Hyperparameters of sb3_ddpg_ext.DDPG, in the RL Baselines3 Zoo's format (algorithm key: ddpg_ext).
#
# Read by `sb3-ddpg-ext train` (safely: sb3_ddpg_ext.config never calls eval) and by the Zoo through
# `python -m sb3_ddpg_ext.zoo train --algo ddpg_ext --env ENV`, which finds this file by itself.
# This file is package data (sb3_ddpg_ext/hyperparams/ddpg_ext.yml); hyperparams/ddpg_ext.yml at the top of the
# repository is a symbolic link to it: edit either, there is one file.
#
# Besides the Zoo's keys, entries use the DDPG keys of this package:
#   actor_learning_rate, critic_learning_rate   separate Adam step sizes (number or schedule string, "lin_1e-3")
#   critic_weight_decay                          L2 weight decay of the critic's optimiser (DDPG paper: 1e-2)
#   noise_schedule                               multiplies noise_std over training ("lin_1_0.1": full to a tenth)
#   policy_kwargs: critic_action_layer, layer_norm, output_layer_init
#
# Each entry is marked "status: tuned" (the result it was tuned to and the command that reproduces it are in
# docs/hyperparams.rst) or "status: untuned" (a starting point, with where its values come from).

# status: untuned. Fallback for envs without an entry: the Zoo's DDPG default with separate learning rates.
default:
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  train_freq: 1
  gradient_steps: 1
  noise_type: 'normal'
  noise_std: 0.1
  actor_learning_rate: !!float 1e-3
  critic_learning_rate: !!float 1e-3

# status: tuned. Held-out check: retrained on seeds 1000..1004, which the search never used, 20000 steps each,
# final evaluation of 5 deterministic episodes: mean return -158.71 [-193.71, -122.77], IQM -157.39 [-210.40, -112.52]
# (95% stratified-bootstrap CIs); per seed: 1000: -180.4, 1001: -146.1, 1002: -95.9, 1003: -145.7, 1004: -225.4.
# Not the search's value (-127.49, the mean over its seeds 100..102 of the best of 7 complete trials of 12).
# Search command (benchmarks/experiments/tune_suite.sh; its study is benchmarks/results/tune_Pendulum-v1/study.db):
#   sb3-ddpg-ext tune --env Pendulum-v1 --n-trials 12 --n-timesteps 20000 --hyperparams benchmarks/experiments/tune_suite_base.yml --space benchmarks/experiments/tune_spaces/Pendulum-v1.yml --seed 100
# Check it again: python benchmarks/experiments/check_tuned.py --env Pendulum-v1 --final-check benchmarks/results/tune_Pendulum-v1/final_check.json
# Trained again with `sb3-ddpg-ext train` on seeds 2000..2004: mean -128.7 [-154.2, -100.1], the difference from the
# held-out mean 30.0 [-18.2, 78.0] (benchmarks/results/tune_Pendulum-v1/check_tuned.txt).
# Against SB3's DDPG with the Zoo's settings at the same budget: docs/results.rst (grid "suite").
Pendulum-v1:
  n_timesteps: 20000
  policy: 'MlpPolicy'
  gamma: 0.99
  buffer_size: 200000
  learning_starts: 2000
  noise_type: 'ornstein-uhlenbeck'
  noise_std: 0.1644372158806811
  noise_theta: 0.372299617372156
  noise_schedule: 'lin_1_0.3752056931124748'
  gradient_steps: 1
  train_freq: 1
  batch_size: 128
  actor_learning_rate: 0.0029168374133365354
  critic_learning_rate: 0.0005290757118877556
  tau: 0.0036632064055873615
  policy_kwargs: "dict(net_arch=[256, 256])"

# status: tuned. Held-out check: retrained on seeds 1000..1004, which the search never used, 50000 steps each,
# final evaluation of 5 deterministic episodes: mean return 93.11 [92.95, 93.27], IQM 93.09 [92.91, 93.31]
# (95% stratified-bootstrap CIs); per seed: 1000: 93.4, 1001: 93.0, 1002: 93.2, 1003: 92.9, 1004: 93.1.
# Not the search's value (93.70, the mean over its seeds 100..102 of the best of 12 complete trials of 12).
# OU noise of scale 0.76 decaying linearly to 28% of it: large enough to get over the hill in 50k steps (the Zoo's
# DDPG entry takes 300k).
# Search command (benchmarks/experiments/tune_suite.sh; its study is benchmarks/results/tune_MountainCarContinuous-v0/study.db):
#   sb3-ddpg-ext tune --env MountainCarContinuous-v0 --n-trials 12 --n-timesteps 50000 --hyperparams benchmarks/experiments/tune_suite_base.yml --space benchmarks/experiments/tune_spaces/MountainCarContinuous-v0.yml --pruner none --eval-freq 50000 --seed 100
# Check it again: python benchmarks/experiments/check_tuned.py --env MountainCarContinuous-v0 --final-check benchmarks/results/tune_MountainCarContinuous-v0/final_check.json
# Trained again with `sb3-ddpg-ext train` on seeds 2000..2004: mean 93.5 [93.0, 93.9], five of five solved, the
# difference from the held-out mean 0.3 [-0.1, 0.8]; in the suite (seeds 0..4) seed 3 never found the flag (-99.9).
# Against SB3's DDPG with the Zoo's settings at the same budget: docs/results.rst (grid "suite").
MountainCarContinuous-v0:
  n_timesteps: 50000
  policy: 'MlpPolicy'
  gamma: 0.99
  learning_starts: 1000
  noise_type: 'ornstein-uhlenbeck'
  noise_std: 0.7556945141212557
  noise_theta: 0.2084603678476493
  noise_schedule: 'lin_1_0.27898380333790196'
  gradient_steps: 1
  train_freq: 1
  batch_size: 256
  actor_learning_rate: 0.001404603283768372
  critic_learning_rate: 0.00020696687515605081
  tau: 0.0418315468370557
  policy_kwargs: "dict(net_arch=[64, 64])"

# status: untuned. The Zoo's tuned DDPG entry for LunarLanderContinuous (Zoo benchmark: 230 +/- 92 on v2, 300k).
LunarLanderContinuous-v3:
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  gamma: 0.98
  buffer_size: 200000
  learning_starts: 10000
  noise_type: 'normal'
  noise_std: 0.1
  gradient_steps: 1
  train_freq: 1
  actor_learning_rate: !!float 1e-3
  critic_learning_rate: !!float 1e-3
  policy_kwargs: "dict(net_arch=[400, 300])"

# status: untuned. The Zoo's tuned DDPG entry (Zoo benchmark: 197 +/- 142 at 1M), a slower actor as in the paper.
BipedalWalker-v3:
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  gamma: 0.98
  buffer_size: 200000
  learning_starts: 10000
  noise_type: 'normal'
  noise_std: 0.1
  gradient_steps: 1
  train_freq: 1
  actor_learning_rate: !!float 5e-4
  critic_learning_rate: !!float 1e-3
  policy_kwargs: "dict(net_arch=[400, 300])"

# === MuJoCo (v5) ===
# status: untuned. The Zoo's DDPG MuJoCo defaults (tuned on v4 for TD3/DDPG): 10k random steps, Gaussian 0.1,
# lr 1e-3, batch 256, [400, 300]; TD3 paper "Our DDPG" got 8577 on HalfCheetah-v1 at 1M.
HalfCheetah-v5: &mujoco-defaults
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  learning_starts: 10000
  noise_type: 'normal'
  noise_std: 0.1
  train_freq: 1
  gradient_steps: 1
  batch_size: 256
  actor_learning_rate: !!float 1e-3
  critic_learning_rate: !!float 1e-3
  critic_weight_decay: 0.0
  policy_kwargs: "dict(net_arch=[400, 300])"

# status: untuned. MuJoCo defaults.
Ant-v5:
  <<: *mujoco-defaults

# status: untuned. MuJoCo defaults, the noise halving over training (Hopper falls easily late in training).
Hopper-v5:
  <<: *mujoco-defaults
  noise_schedule: 'lin_1_0.5'

# status: untuned. MuJoCo defaults, the noise halving over training.
Walker2d-v5:
  <<: *mujoco-defaults
  noise_schedule: 'lin_1_0.5'

# status: untuned. MuJoCo defaults with 2M steps, as the Zoo's Humanoid entries.
Humanoid-v5:
  <<: *mujoco-defaults
  n_timesteps: !!float 2e6

# status: untuned. MuJoCo defaults with the Zoo's gamma for Swimmer.
Swimmer-v5:
  <<: *mujoco-defaults
  gamma: 0.9999

# status: tuned. Held-out check: retrained on seeds 1000..1004, which the search never used, 20000 steps each,
# final evaluation of 5 deterministic episodes: mean return 1000.00 [1000.00, 1000.00], IQM 1000.00 [1000.00, 1000.00]
# (95% stratified-bootstrap CIs); per seed: 1000: 1000.0, 1001: 1000.0, 1002: 1000.0, 1003: 1000.0, 1004: 1000.0.
# Not the search's value (1000.00, the mean over its seeds 100..102 of the best of 9 complete trials of 12; three
# trials scored 1000 on every seed, all three OU noise with a cosine schedule and [256, 256]).
# Search command (benchmarks/experiments/tune_suite.sh; its study is benchmarks/results/tune_InvertedPendulum-v5/study.db):
#   sb3-ddpg-ext tune --env InvertedPendulum-v5 --n-trials 12 --n-timesteps 20000 --hyperparams benchmarks/experiments/tune_suite_base.yml --space benchmarks/experiments/tune_spaces/InvertedPendulum-v5.yml --seed 100
# Check it again: python benchmarks/experiments/check_tuned.py --env InvertedPendulum-v5 --final-check benchmarks/results/tune_InvertedPendulum-v5/final_check.json
# Trained again with `sb3-ddpg-ext train` on seeds 2000..2004: four at 1000, seed 2004 at 50 (mean 810.0
# [430.0, 1000.0]): check_tuned's verdict is "does NOT reproduce" (the mean is 190 below the held-out 1000, beyond the
# margin of 18.9); the held-out [1000.00, 1000.00] has no spread over five seeds and was not certainty: expect about
# a seed to fall now and then (1 of the 10 seeds outside the search; the suite's 5 seeds all held 1000).
# Against SB3's DDPG with the Zoo's settings at the same budget: docs/results.rst (grid "suite").
InvertedPendulum-v5:
  n_timesteps: 20000
  policy: 'MlpPolicy'
  gamma: 0.99
  learning_starts: 1000
  noise_type: 'ornstein-uhlenbeck'
  noise_std: 0.2489559545414426
  noise_theta: 0.3423853215435185
  noise_schedule: 'cos_1_0.388359775080587'
  gradient_steps: 1
  train_freq: 1
  batch_size: 256
  actor_learning_rate: 0.0005495489345134024
  critic_learning_rate: 0.002318906664729225
  critic_weight_decay: 0.0
  tau: 0.01145122331084624
  policy_kwargs: "dict(net_arch=[256, 256])"

# status: tuned. Held-out check: retrained on seeds 1000..1004, which the search never used, 50000 steps each,
# final evaluation of 5 deterministic episodes: mean return 9256.80 [9243.67, 9270.32], IQM 9255.50 [9240.78, 9274.89]
# (95% stratified-bootstrap CIs); per seed: 1000: 9239.4, 1001: 9268.4, 1002: 9256.6, 1003: 9241.5, 1004: 9278.2.
# Chosen by that check among the 3 best trials of the search (--final-candidates 3), so the check is the best of
# three and biased upwards: trial 9 (search value 9357.54, Gaussian 0.24 decaying, [64, 64]) fell at once on seeds
# 1002 and 1003 (held-out mean 5619.30 [1883.55, 9355.50]), trial 5 (9314.06) reached 4756 on seed 1001 (8419.93
# [6581.04, 9353.88]); this one, trial 3 (search value 9257.47, the 3rd of 10 complete trials), held on all five.
# Search command (benchmarks/experiments/tune_suite.sh; its study is benchmarks/results/tune_InvertedDoublePendulum-v5/study.db):
#   sb3-ddpg-ext tune --env InvertedDoublePendulum-v5 --n-trials 12 --n-timesteps 50000 --hyperparams benchmarks/experiments/tune_suite_base.yml --space benchmarks/experiments/tune_spaces/InvertedDoublePendulum-v5.yml --seed 100 --final-candidates 3
# Check it again: python benchmarks/experiments/check_tuned.py --env InvertedDoublePendulum-v5 --final-check benchmarks/results/tune_InvertedDoublePendulum-v5/final_check.json
# Trained again with `sb3-ddpg-ext train` on seeds 2000..2004 (free of the choice): mean 9258.4 [9248.6, 9271.2],
# the difference from the held-out mean 1.6 [-15.1, 19.8] (benchmarks/results/tune_InvertedDoublePendulum-v5/check_tuned.txt).
# Against SB3's DDPG with the Zoo's settings at the same budget: docs/results.rst (grid "suite").
InvertedDoublePendulum-v5:
  n_timesteps: 50000
  policy: 'MlpPolicy'
  learning_starts: 5000
  noise_type: 'normal'
  noise_std: 0.11871360094519155
  train_freq: 1
  gradient_steps: 1
  batch_size: 256
  actor_learning_rate: 0.0001022539217584995
  critic_learning_rate: 0.0017553326737686109
  critic_weight_decay: 0.0
  policy_kwargs: "dict(net_arch=[256, 256])"
  tau: 0.018679217507599658
  gamma: 0.98

# status: untuned. MuJoCo defaults with a shorter budget and a small critic weight decay.
Reacher-v5:
  <<: *mujoco-defaults
  n_timesteps: !!float 3e5
  critic_weight_decay: !!float 1e-4

# === Fetch robotics tasks (gymnasium-robotics) with HER ===
# status: tuned. Held-out check: retrained on seeds 1000..1004, which the search never used, 3000 steps each,
# final evaluation of 5 deterministic episodes: mean return -1.80 [-2.08, -1.52], IQM -1.80 [-2.20, -1.47]
# (95% stratified-bootstrap CIs); per seed: 1000: -2.2, 1001: -1.6, 1002: -1.6, 1003: -1.4, 1004: -2.2.
# Not the search's value (-1.40, the mean over its seeds 100..102 of the best of 6 complete trials of 12).
# HER ('future', 4 sampled goals) from the Zoo's TQC FetchReach setup; 3,000 steps, the smallest budget at which the
# untuned entry solved the task (at 10,000 every trial of a search tied). One learning rate and constant noise, so that
# SB3's own DDPG runs the same entry (compare's sb3-ddpg-entry).
# Search command (benchmarks/experiments/tune_suite.sh; its study is benchmarks/results/tune_FetchReach-v4/study.db):
#   sb3-ddpg-ext tune --env FetchReach-v4 --n-trials 12 --n-timesteps 3000 --hyperparams benchmarks/experiments/tune_suite_base.yml --space benchmarks/experiments/tune_spaces/FetchReach-v4.yml --seed 100
# Check it again: python benchmarks/experiments/check_tuned.py --env FetchReach-v4 --final-check benchmarks/results/tune_FetchReach-v4/final_check.json
# Against SB3's DDPG with the same entry, the Zoo's TQC and SAC at the same budget: docs/results.rst (grid "suite").
FetchReach-v4:
  n_timesteps: 3000
  policy: 'MultiInputPolicy'
  buffer_size: 1000000
  batch_size: 512
  gamma: 0.98
  learning_starts: 1000
  normalize: true
  noise_type: 'normal'
  noise_std: 0.2102057015783106
  actor_learning_rate: !!float 1e-3
  critic_learning_rate: !!float 1e-3
  tau: 0.009135545772620312
  train_freq: 1
  gradient_steps: 1
  replay_buffer_class: 'HerReplayBuffer'
  replay_buffer_kwargs: "dict(n_sampled_goal=4, goal_selection_strategy='future')"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  policy_kwargs: "dict(net_arch=[64, 64])"

# status: untuned. DDPG + HER as in Andrychowicz et al. 2017 / Plappert et al. 2018 (gamma 0.98, tau 0.05,
# Gaussian noise 0.2, [256, 256, 256], lr 1e-3, batch 256), on one env instead of their 38 workers.
FetchPush-v4: &fetch-defaults
  n_timesteps: !!float 1e6
  policy: 'MultiInputPolicy'
  buffer_size: 1000000
  batch_size: 256
  gamma: 0.98
  tau: 0.05
  learning_starts: 1000
  normalize: true
  noise_type: 'normal'
  noise_std: 0.2
  actor_learning_rate: !!float 1e-3
  critic_learning_rate: !!float 1e-3
  replay_buffer_class: 'HerReplayBuffer'
  replay_buffer_kwargs: "dict(goal_selection_strategy='future', n_sampled_goal=4)"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  policy_kwargs: "dict(net_arch=[256, 256, 256])"

# status: untuned. As FetchPush, 3M steps as the Zoo's FetchSlide entries.
FetchSlide-v4:
  <<: *fetch-defaults
  n_timesteps: !!float 3e6

# status: untuned. As FetchPush.
FetchPickAndPlace-v4:
  <<: *fetch-defaults
