# The noise ablation's variants (sb3-ddpg-ext compare --variants benchmarks/experiments/noise_ablation.yml): each is our
# DDPG with the env's entry of benchmarks/experiments/noise_ablation_base.yml (its noise_std: 0.5 on
# MountainCarContinuous-v0, 0.1 on Pendulum-v1) and these keys, run as the method ddpg-ext@NAME. Constant noise removes
# the entry's schedule (null); the scheduled noise shrinks from the entry's noise_std to a tenth of it, linearly over
# training. Names ending in -const / -sched pair up in docs/results.rst (benchmarks/report/results_report.py): P(sched >
# const) per noise type.
gauss-const:
  noise_type: 'normal'
  noise_schedule: null
gauss-sched:
  noise_type: 'normal'
  noise_schedule: 'lin_1_0.1'
ou-const:
  noise_type: 'ornstein-uhlenbeck'
  noise_schedule: null
ou-sched:
  noise_type: 'ornstein-uhlenbeck'
  noise_schedule: 'lin_1_0.1'
