# The arms of the noise ablation's second task (issue 30; sb3-ddpg-ext compare --variants
# benchmarks/experiments/noise_second.yml): our DDPG with the entry of benchmarks/experiments/noise_second_base.yml
# (FetchReach-v4 without HER) and only these keys changed, run as ddpg-ext@NAME; the same six arms as the
# MountainCarContinuous-v0 ablation (noise_powered.yml). sigma is the entry's noise_std, 0.2; OU keeps OUNoise's
# theta 0.15 and dt 0.01. The scheduled arms decay the scale linearly from 1 to 0.2 over training.
#   gauss-const   Gaussian, std sigma
#   gauss-match   Gaussian with OU's stationary std, sigma / sqrt(theta * (2 - theta * dt)) = 0.3653, so that against
#                 ou-const only the correlation differs, not the size
#   ou-const      OU, constant;  ou-sched: OU with the schedule
#   pink-const    pink noise (colored, beta 1; a fresh sequence per episode, horizon 50: the task's time limit) with
#                 std sigma at every step, the size of gauss-const;  pink-sched: the same with the schedule
gauss-const:
  noise_type: 'normal'
gauss-match:
  noise_type: 'normal'
  noise_std: 0.3653
ou-const:
  noise_type: 'ornstein-uhlenbeck'
ou-sched:
  noise_type: 'ornstein-uhlenbeck'
  noise_schedule: 'lin_1_0.2'
pink-const:
  noise_type: 'pink'
pink-sched:
  noise_type: 'pink'
  noise_schedule: 'lin_1_0.2'
