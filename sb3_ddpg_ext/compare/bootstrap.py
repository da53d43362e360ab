"""
Alias of :mod:`sb3_ddpg_ext.stats.bootstrap`, 0.2.0's path of :func:`interval_estimate` (benchmarks and user
scripts import it from here): the intervals moved below ``compare`` and ``tune``, which both use them.
"""

from sb3_ddpg_ext.stats.bootstrap import interval_estimate

__all__ = ["interval_estimate"]
