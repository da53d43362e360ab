# status: tuned. Held-out check: retrained on seeds 1000..1004, which the search never used,
# 50000 steps each, final evaluation of 5 deterministic episode(s):
#   mean return 9256.80 [9243.67, 9270.32], IQM 9255.50 [9240.78, 9274.89] (95% stratified-bootstrap CIs, 5 finite seeds, 0 diverged)
#   per seed: 1000: 9239.4, 1001: 9268.4, 1002: 9256.6, 1003: 9241.5, 1004: 9278.2
# Not the search's value: search value 9257.47 (mean of the final returns of seeds [100, 101, 102]) of trial 3, the 3rd best of 10 complete trials of the study 'ddpg_ext-InvertedDoublePendulum-v5'.
# Chosen by the held-out mean among the 3 best trials of the search (fewest diverged seeds first); each candidate's held-out mean:
#   trial 9: 5619.30 [1883.55, 9355.50], trial 5: 8419.93 [6581.04, 9353.88], trial 3: 9256.80 [9243.67, 9270.32]
# The choice used these seeds, so this result is the best of several too (biased upwards, less than
# the search's value); benchmarks/check_tuned.py retrains it on fresh seeds.
# Search command:
#   sb3-ddpg-ext tune --env InvertedDoublePendulum-v5 --n-trials 12 --n-timesteps 50000 --hyperparams benchmarks/tune_suite_base.yml --space benchmarks/tune_spaces/InvertedDoublePendulum-v5.yml --seed 100 --final-candidates 3
# Train it with
#   sb3-ddpg-ext train --env InvertedDoublePendulum-v5 --hyperparams best_hyperparams.yml --seed 1000
InvertedDoublePendulum-v5:
  n_timesteps: 50000
  policy: MlpPolicy
  learning_starts: 5000
  noise_type: normal
  noise_std: 0.11871360094519155
  train_freq: 1
  gradient_steps: 1
  batch_size: 256
  actor_learning_rate: 0.0001022539217584995
  critic_learning_rate: 0.0017553326737686109
  critic_weight_decay: 0.0
  policy_kwargs: dict(net_arch=[256, 256])
  tau: 0.018679217507599658
  gamma: 0.98
