# status: tuned. Held-out check: retrained on seeds 1000..1004, which the search never used,
# 50000 steps each, final evaluation of 5 deterministic episode(s):
#   mean return 93.11 [92.95, 93.27], IQM 93.09 [92.91, 93.31] (95% stratified-bootstrap CIs, 5 finite seeds, 0 diverged)
#   per seed: 1000: 93.4, 1001: 93.0, 1002: 93.2, 1003: 92.9, 1004: 93.1
# Not the search's value: search value 93.70 (mean of the final returns of seeds [100, 101, 102]) of trial 4, the best of 12 complete trials of the study 'ddpg_ext-MountainCarContinuous-v0'.
# Search command:
#   sb3-ddpg-ext tune --env MountainCarContinuous-v0 --n-trials 12 --n-timesteps 50000 --hyperparams benchmarks/tune_suite_base.yml --space benchmarks/tune_spaces/MountainCarContinuous-v0.yml --pruner none --eval-freq 50000 --seed 100
# Train it with
#   sb3-ddpg-ext train --env MountainCarContinuous-v0 --hyperparams best_hyperparams.yml --seed 1000
MountainCarContinuous-v0:
  n_timesteps: 50000
  policy: MlpPolicy
  noise_type: ornstein-uhlenbeck
  noise_std: 0.7556945141212557
  noise_schedule: lin_1_0.27898380333790196
  gradient_steps: 1
  train_freq: 1
  batch_size: 256
  actor_learning_rate: 0.001404603283768372
  critic_learning_rate: 0.00020696687515605081
  policy_kwargs: dict(net_arch=[64, 64])
  tau: 0.0418315468370557
  gamma: 0.99
  learning_starts: 1000
  noise_theta: 0.2084603678476493
