# The entries the noise ablation starts from (benchmarks/experiments/noise_ablation.sh, its variants in
# noise_ablation.yml), frozen here so that tuning hyperparams/ddpg_ext.yml never changes the stored grid's cells.
# Everything but the noise is held fixed: the Zoo's tuned values for Pendulum-v1 (gamma 0.98, buffer 200k, Gaussian std
# 0.1, lr 1e-3) and the Zoo's MountainCarContinuous-v0 noise scale (std 0.5), both with learning after 1k steps and a
# [64, 64] network (about 2.5x faster than the Zoo's [400, 300] on these CPUs, so that 80 runs fit a few hours on two
# cores).
Pendulum-v1:
  n_timesteps: 15000
  policy: 'MlpPolicy'
  gamma: 0.98
  buffer_size: 200000
  learning_starts: 1000
  noise_type: 'normal'
  noise_std: 0.1
  batch_size: 256
  actor_learning_rate: !!float 1e-3
  critic_learning_rate: !!float 1e-3
  policy_kwargs: "dict(net_arch=[64, 64])"

MountainCarContinuous-v0:
  n_timesteps: 30000
  policy: 'MlpPolicy'
  learning_starts: 1000
  noise_type: 'ornstein-uhlenbeck'
  noise_std: 0.5
  batch_size: 256
  actor_learning_rate: !!float 1e-3
  critic_learning_rate: !!float 1e-3
  policy_kwargs: "dict(net_arch=[64, 64])"
