# status: tuned. Held-out check: retrained on seeds 1000..1004, which the search never used,
# 3000 steps each, final evaluation of 5 deterministic episode(s):
#   mean return -1.80 [-2.08, -1.52], IQM -1.80 [-2.20, -1.47] (95% stratified-bootstrap CIs, 5 finite seeds, 0 diverged)
#   per seed: 1000: -2.2, 1001: -1.6, 1002: -1.6, 1003: -1.4, 1004: -2.2
# Not the search's value: search value -1.40 (mean of the final returns of seeds [100, 101, 102]) of trial 1, the best of 6 complete trials of the study 'ddpg_ext-FetchReach-v4'.
# Search command:
#   sb3-ddpg-ext tune --env FetchReach-v4 --n-trials 12 --n-timesteps 3000 --hyperparams benchmarks/experiments/tune_suite_base.yml --space benchmarks/experiments/tune_spaces/FetchReach-v4.yml --seed 100
# Train it with
#   sb3-ddpg-ext train --env FetchReach-v4 --hyperparams best_hyperparams.yml --seed 1000
FetchReach-v4:
  n_timesteps: 3000
  policy: MultiInputPolicy
  buffer_size: 1000000
  batch_size: 512
  gamma: 0.98
  learning_starts: 1000
  normalize: true
  noise_type: normal
  noise_std: 0.2102057015783106
  actor_learning_rate: 0.001
  critic_learning_rate: 0.001
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs: dict(n_sampled_goal=4, goal_selection_strategy='future')
  monitor_kwargs: dict(info_keywords=('is_success',))
  policy_kwargs: dict(net_arch=[64, 64])
  tau: 0.009135545772620312
  train_freq: 1
  gradient_steps: 1
