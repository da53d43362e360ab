# The search space of FetchReach-v4's tuned entry (benchmarks/experiments/tune_suite.sh, issue 31), narrowed from the
# default space with HER (docs/tuning) to what a dozen trials of three 3k-step seeds search on one core in about half an
# hour (a 3k-step run: under a minute on one AMD EPYC core). The budget is the smallest at which the untuned entry
# reached a success rate of 1.0 (3,000 steps, learning from step 1,000): a first search at 10,000 steps tied three of
# its four trials at one value (a mean return of -1.87, every evaluation succeeding; the fourth -3.0), so it could rank
# little. At 3,000 steps the search ranks entries by the return (minus the steps spent away from the goal), that is by
# how soon and how surely each reaches the goal: tau, gamma, the batch, when learning starts, the HER relabelling ratio,
# the network and the exploration noise (Gaussian or Ornstein-Uhlenbeck, and its scale). The suite's robotics row runs
# the tuned entry on SB3's own DDPG too (method sb3-ddpg-entry), so that the difference is the implementation: the space
# keeps to what SB3's DDPG can run. One learning rate for the actor and the critic (the entry's 1e-3, the Zoo's and the
# HER paper's value: SB3's DDPG has one), and constant noise (SB3's DDPG has no schedule). The strategy stays 'future'
# (the HER paper's best), the buffer holds the whole budget, and there is no weight decay (SB3's DDPG has none); one
# gradient step per env step.
actor_learning_rate: {fixed: true}
critic_learning_rate: {fixed: true}
noise_type: {choices: [normal, ornstein-uhlenbeck]}
noise_schedule: {choices: [constant]}
tau: {low: 5.0e-3, high: 5.0e-2}
gamma: {choices: [0.95, 0.98]}
batch_size: {choices: [128, 256, 512]}
buffer_size: {fixed: true}
learning_starts: {choices: [500, 1000]}
train_freq: {choices: [1]}
net_arch: {choices: [[64, 64], [256, 256]]}
critic_weight_decay: {fixed: true}
n_sampled_goal: {choices: [2, 4]}
goal_selection_strategy: {choices: [future]}
noise_std: {low: 0.05, high: 0.3}
