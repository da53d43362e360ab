# The search space of InvertedPendulum-v5's tuned entry (benchmarks/experiments/tune_suite.sh), narrowed from the
# default space (docs/tuning) to what a dozen trials of three 20k-step seeds can search on one core in about an hour:
# the learning rates, tau, gamma, the batch, when learning starts (the default space's 10k would leave half the budget),
# the network (the two smaller of the default three: [400, 300] costs 2.5x the time; SB3's DDPG reaches 1000 at 20k
# steps with the Zoo's [400, 300], so the search says whether a smaller one does too) and the exploration noise with its
# schedule. buffer_size (more than the budget) and the critic's weight decay keep the entry's values; one gradient step
# per env step.
actor_learning_rate: {low: 1.0e-4, high: 3.0e-3}
critic_learning_rate: {low: 3.0e-4, high: 3.0e-3}
tau: {low: 2.0e-3, high: 2.0e-2}
gamma: {choices: [0.98, 0.99]}
batch_size: {choices: [128, 256]}
buffer_size: {fixed: true}
learning_starts: {choices: [1000, 2000]}
train_freq: {choices: [1]}
net_arch: {choices: [[64, 64], [256, 256]]}
critic_weight_decay: {fixed: true}
noise_std: {low: 0.05, high: 0.3}
