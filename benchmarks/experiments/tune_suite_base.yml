# The entries the suite's searches (benchmarks/experiments/tune_suite.sh) started from: each env's entry of
# hyperparams/ddpg_ext.yml before its search replaced it with the tuned one. A stored study resumes only from the
# entry it was made for (its user attribute holds it), so the searches read these frozen copies and rerunning
# tune_suite.sh still finishes a stored search (missing trials or held-out seeds) after its entry was tuned.
# Each search's --n-timesteps sets n_timesteps.
Pendulum-v1:
  n_timesteps: 20000
  policy: 'MlpPolicy'
  gamma: 0.98
  buffer_size: 200000
  learning_starts: 1000
  noise_type: 'normal'
  noise_std: 0.1
  gradient_steps: 1
  train_freq: 1
  batch_size: 256
  actor_learning_rate: 0.001
  critic_learning_rate: 0.001
  policy_kwargs: "dict(net_arch=[64, 64])"

MountainCarContinuous-v0:
  n_timesteps: 50000
  policy: 'MlpPolicy'
  noise_type: 'ornstein-uhlenbeck'
  noise_std: 0.5
  noise_schedule: 'lin_1_0.2'
  gradient_steps: 1
  train_freq: 1
  batch_size: 256
  actor_learning_rate: 0.001
  critic_learning_rate: 0.001
  policy_kwargs: "dict(net_arch=[400, 300])"

InvertedPendulum-v5:
  n_timesteps: 20000
  policy: 'MlpPolicy'
  learning_starts: 1000
  noise_type: 'normal'
  noise_std: 0.1
  train_freq: 1
  gradient_steps: 1
  batch_size: 256
  actor_learning_rate: 0.0001
  critic_learning_rate: 0.001
  critic_weight_decay: 0.0
  policy_kwargs: "dict(net_arch=[256, 256])"

InvertedDoublePendulum-v5:
  n_timesteps: 50000
  policy: 'MlpPolicy'
  learning_starts: 10000
  noise_type: 'normal'
  noise_std: 0.1
  train_freq: 1
  gradient_steps: 1
  batch_size: 256
  actor_learning_rate: 0.001
  critic_learning_rate: 0.001
  critic_weight_decay: 0.0
  policy_kwargs: "dict(net_arch=[400, 300])"

# FetchReach-v4's entry of hyperparams/ddpg_ext.yml before its search (issue 31): HER ('future', 4 sampled goals) and
# the Zoo's TQC FetchReach setup (gamma 0.95, lr 1e-3, batch 256, normalised observations) for DDPG.
FetchReach-v4:
  n_timesteps: 3000
  policy: 'MultiInputPolicy'
  buffer_size: 1000000
  batch_size: 256
  gamma: 0.95
  learning_starts: 1000
  normalize: true
  noise_type: 'normal'
  noise_std: 0.1
  actor_learning_rate: !!float 1e-3
  critic_learning_rate: !!float 1e-3
  replay_buffer_class: 'HerReplayBuffer'
  replay_buffer_kwargs: "dict(goal_selection_strategy='future', n_sampled_goal=4)"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  policy_kwargs: "dict(net_arch=[256, 256])"
