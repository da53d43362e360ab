"""
Choices shared by the algorithm, the noise and the configuration reader, in a module that imports nothing, so that
each of them can name the same tuple without importing the others.
"""

__all__ = ["CRITIC_LOSSES", "MAX_BUFFER_SIZE", "NOISE_KEYS", "NOISE_TYPES", "TRAIN_IMPLS"]

#: Values of ``DDPG(critic_loss=...)``.
CRITIC_LOSSES = ("mse", "huber")
#: Values of ``DDPG(train_impl=...)``: the fast update (:mod:`sb3_ddpg_ext.fast`) or the reference one.
TRAIN_IMPLS = ("fast", "reference")
#: Values of ``noise_type`` in hyperparameter files and of :func:`sb3_ddpg_ext.noise.make_action_noise`.
#: ``colored`` takes ``noise_beta``; ``pink`` is colored noise with beta 1.
NOISE_TYPES = ("normal", "ornstein-uhlenbeck", "colored", "pink")
#: The hyperparameter-file keys of one noise type only, and the types they apply to (others refuse them).
NOISE_KEYS = {
    "noise_theta": ("ornstein-uhlenbeck",),
    "noise_beta": ("colored",),
    "noise_horizon": ("colored", "pink"),
}
#: The largest ``buffer_size`` a hyperparameter file or a search space may ask for (the reader's bound): a replay
#: buffer is allocated whole, and a larger one (``buffer_size: 1e12`` asks for terabytes) cannot be a real run's.
MAX_BUFFER_SIZE = 100_000_000
