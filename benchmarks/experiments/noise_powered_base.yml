# The entry the powered noise ablation starts from (benchmarks/experiments/noise_powered.sh, its arms in
# noise_powered.yml), frozen here so that retuning hyperparams/ddpg_ext.yml never changes the stored grid's cells: the
# tuned MountainCarContinuous-v0 entry of hyperparams/ddpg_ext.yml (search
# benchmarks/results/tune_MountainCarContinuous-v0, held-out 93.5 on seeds 2000..2004) at the suite's budget, 50,000
# steps. Every arm keeps all of it but the noise.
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
