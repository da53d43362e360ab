# status: tuned. Held-out check: retrained on seeds 1000..1004, which the search never used,
# 20000 steps each, final evaluation of 5 deterministic episode(s):
#   mean return 1000.00 [1000.00, 1000.00], IQM 1000.00 [1000.00, 1000.00] (95% stratified-bootstrap CIs, 5 finite seeds, 0 diverged)
#   per seed: 1000: 1000.0, 1001: 1000.0, 1002: 1000.0, 1003: 1000.0, 1004: 1000.0
# Not the search's value: search value 1000.00 (mean of the final returns of seeds [100, 101, 102]) of trial 4, the best of 9 complete trials of the study 'ddpg_ext-InvertedPendulum-v5'.
# Search command:
#   sb3-ddpg-ext tune --env InvertedPendulum-v5 --n-trials 12 --n-timesteps 20000 --hyperparams benchmarks/tune_suite_base.yml --space benchmarks/tune_spaces/InvertedPendulum-v5.yml --seed 100
# Train it with
#   sb3-ddpg-ext train --env InvertedPendulum-v5 --hyperparams best_hyperparams.yml --seed 1000
InvertedPendulum-v5:
  n_timesteps: 20000
  policy: MlpPolicy
  learning_starts: 1000
  noise_type: ornstein-uhlenbeck
  noise_std: 0.2489559545414426
  train_freq: 1
  gradient_steps: 1
  batch_size: 256
  actor_learning_rate: 0.0005495489345134024
  critic_learning_rate: 0.002318906664729225
  critic_weight_decay: 0.0
  policy_kwargs: dict(net_arch=[256, 256])
  tau: 0.01145122331084624
  gamma: 0.99
  noise_theta: 0.3423853215435185
  noise_schedule: cos_1_0.388359775080587
