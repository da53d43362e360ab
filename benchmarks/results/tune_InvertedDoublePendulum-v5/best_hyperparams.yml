# status: tuned. Held-out check: retrained on seeds 1000..1004, which the search never used,
# 50000 steps each, final evaluation of 5 deterministic episode(s):
#   mean return 5619.30 [1883.55, 9355.06], IQM 6240.47 [17.45, 9357.48] (95% stratified-bootstrap CIs, 5 finite seeds, 0 diverged)
#   per seed: 1000: 9346.8, 1001: 9358.2, 1002: 16.9, 1003: 18.6, 1004: 9356.0
# Not the search's value: search value 9357.54 (mean of the final returns of seeds [100, 101, 102]) of trial 9, the best of 10 complete trials of the study 'ddpg_ext-InvertedDoublePendulum-v5'.
# Search command:
#   sb3-ddpg-ext tune --env InvertedDoublePendulum-v5 --n-trials 12 --n-timesteps 50000 --space benchmarks/tune_spaces/InvertedDoublePendulum-v5.yml --seed 100
# Train it with
#   sb3-ddpg-ext train --env InvertedDoublePendulum-v5 --hyperparams best_hyperparams.yml --seed 1000
InvertedDoublePendulum-v5:
  n_timesteps: 50000
  policy: MlpPolicy
  learning_starts: 5000
  noise_type: normal
  noise_std: 0.24484540640713687
  train_freq: 1
  gradient_steps: 1
  batch_size: 256
  actor_learning_rate: 0.002519290953970531
  critic_learning_rate: 0.0004445650449999203
  critic_weight_decay: 0.0
  policy_kwargs: dict(net_arch=[64, 64])
  tau: 0.006386009347072664
  gamma: 0.99
  noise_schedule: lin_1_0.10495399352633261
