"""
The statistics that ``tune`` and ``compare`` share, below both (neither command's package imports the other):

* :mod:`~sb3_ddpg_ext.stats.bootstrap`: rliable's stratified-bootstrap intervals, the same for the same scores
  (:func:`interval_estimate`, and :func:`interval` for one aggregate).

The verdicts of a comparison (success rates, paired differences, exact tests) are ``compare``'s own
(:mod:`sb3_ddpg_ext.compare.verdicts`).
"""

from sb3_ddpg_ext.stats.bootstrap import DEFAULT_REPS, interval, interval_estimate

__all__ = ["DEFAULT_REPS", "interval", "interval_estimate"]
