# The search space of MountainCarContinuous-v0's tuned entry (benchmarks/experiments/tune_suite.sh), narrowed from the
# default space (docs/tuning) to what decides this task and what a dozen trials of three 50k-step seeds can search on
# one core in about an hour: the exploration noise (type, a larger scale than the default space's, its schedule), the
# learning rates, tau, a long horizon (the reward is behind a hill), the batch and when learning starts. The network is
# [64, 64] only: the noise ablation's MountainCar runs (benchmarks/results/noise_ablation) solve the task with it, and
# [400, 300] costs 2.5x the time. buffer_size and the critic's weight decay keep the entry's values; one gradient step
# per env step.
actor_learning_rate: {low: 1.0e-4, high: 3.0e-3}
critic_learning_rate: {low: 1.0e-4, high: 3.0e-3}
tau: {low: 2.0e-3, high: 5.0e-2}
gamma: {choices: [0.99, 0.999, 0.9999]}
batch_size: {choices: [128, 256]}
buffer_size: {fixed: true}
learning_starts: {choices: [1000, 5000]}
train_freq: {choices: [1]}
net_arch: {choices: [[64, 64]]}
critic_weight_decay: {fixed: true}
noise_std: {low: 0.3, high: 1.0}
