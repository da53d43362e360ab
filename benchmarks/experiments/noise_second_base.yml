# The entry of the noise ablation's second task (issue 30; benchmarks/experiments/noise_second.sh, its arms in
# noise_second.yml): FetchReach-v4 WITHOUT hindsight replay, so that the sparse reward (-1 at every step away from the
# goal, 0 within 5 cm) is all the agent learns from and exploration decides whether a seed ever sees the goal. The
# untuned FetchReach-v4 entry of hyperparams/ddpg_ext.yml (the Zoo's TQC FetchReach setup: gamma 0.95, lr 1e-3,
# batch 256, normalised observations, [256, 256]) without its HerReplayBuffer, frozen here so that retuning the
# package's entry never changes the stored grid's cells. Every arm keeps all of it but the noise (sigma 0.2: the HER
# paper's Gaussian noise scale).
FetchReach-v4:
  n_timesteps: 20000
  policy: 'MultiInputPolicy'
  buffer_size: 1000000
  batch_size: 256
  gamma: 0.95
  learning_starts: 1000
  normalize: true
  noise_type: 'normal'
  noise_std: 0.2
  actor_learning_rate: !!float 1e-3
  critic_learning_rate: !!float 1e-3
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  policy_kwargs: "dict(net_arch=[256, 256])"
