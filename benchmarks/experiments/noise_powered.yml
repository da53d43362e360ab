# The powered noise ablation's arms (issue 30; sb3-ddpg-ext compare --variants
# benchmarks/experiments/noise_powered.yml): each is our DDPG with the entry of
# benchmarks/experiments/noise_powered_base.yml and only these keys changed, run as the method ddpg-ext@NAME. sigma is
# the entry's noise_std, 0.7557 (for OU the scale of its increments, theta 0.2085, dt 0.01). The scheduled arms use the
# tuned entry's schedule (linear from 1 to 0.279 of the scale over training); the constant arms remove it (null).
#   gauss-const   Gaussian, std sigma (the Zoo's reading of noise_std for both types)
#   gauss-match   Gaussian with OU's stationary std, sigma / sqrt(theta * (2 - theta * dt)) = 1.1709, so that against
#                 ou-const only the correlation differs, not the size
#   ou-const      OU, constant;  ou-sched: OU with the schedule (the tuned entry itself)
#   pink-const    pink noise (colored, beta 1; a fresh sequence per episode, horizon 999: MountainCar's time limit)
#                 with std sigma at every step, the size of gauss-const;  pink-sched: the same with the schedule
gauss-const:
  noise_type: 'normal'
  noise_theta: null
  noise_schedule: null
gauss-match:
  noise_type: 'normal'
  noise_theta: null
  noise_std: 1.1709
  noise_schedule: null
ou-const:
  noise_type: 'ornstein-uhlenbeck'
  noise_schedule: null
ou-sched:
  noise_type: 'ornstein-uhlenbeck'
  noise_schedule: 'lin_1_0.27898380333790196'
pink-const:
  noise_type: 'pink'
  noise_theta: null
  noise_schedule: null
pink-sched:
  noise_type: 'pink'
  noise_theta: null
