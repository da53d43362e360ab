# status: tuned. Held-out check: retrained on seeds 1000..1004, which the search never used,
# 20000 steps each, final evaluation of 5 deterministic episode(s):
#   mean return -158.71 [-193.71, -122.77], IQM -157.39 [-210.40, -112.52] (95% stratified-bootstrap CIs, 5 finite seeds, 0 diverged)
#   per seed: 1000: -180.4, 1001: -146.1, 1002: -95.9, 1003: -145.7, 1004: -225.4
# Not the search's value: search value -127.49 (mean of the final returns of seeds [100, 101, 102]) of trial 2, the best of 7 complete trials of the study 'ddpg_ext-Pendulum-v1'.
# Search command:
#   sb3-ddpg-ext tune --env Pendulum-v1 --n-trials 12 --n-timesteps 20000 --hyperparams benchmarks/tune_suite_base.yml --space benchmarks/tune_spaces/Pendulum-v1.yml --seed 100
# Train it with
#   sb3-ddpg-ext train --env Pendulum-v1 --hyperparams best_hyperparams.yml --seed 1000
Pendulum-v1:
  n_timesteps: 20000
  policy: MlpPolicy
  gamma: 0.99
  buffer_size: 200000
  learning_starts: 2000
  noise_type: ornstein-uhlenbeck
  noise_std: 0.1644372158806811
  gradient_steps: 1
  train_freq: 1
  batch_size: 128
  actor_learning_rate: 0.0029168374133365354
  critic_learning_rate: 0.0005290757118877556
  policy_kwargs: dict(net_arch=[256, 256])
  tau: 0.0036632064055873615
  noise_theta: 0.372299617372156
  noise_schedule: lin_1_0.3752056931124748
