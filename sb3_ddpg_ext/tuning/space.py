"""
Alias of :mod:`sb3_ddpg_ext.config.space`, the search space's path in 0.2.0 (``docs/tuning.rst`` and
``docs/zoo.rst`` named it): the space moved below ``tune`` and the Zoo's sampler, which both use it.
"""

from sb3_ddpg_ext.config.space import (
    COLORED_DIMENSIONS,
    DEFAULT_NET_ARCHS,
    LEARNING_STARTS_FRACTION,
    Dimension,
    SearchSpace,
    default_space,
    fit_to_budget,
)

__all__ = [
    "COLORED_DIMENSIONS",
    "DEFAULT_NET_ARCHS",
    "LEARNING_STARTS_FRACTION",
    "Dimension",
    "SearchSpace",
    "default_space",
    "fit_to_budget",
]
