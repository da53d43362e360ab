"""
Reproducible stratified-bootstrap confidence intervals (rliable, Agarwal et al. 2021).

``rliable.library.get_interval_estimates`` takes a ``random_state`` and hands it to ``arch``'s bootstrap, but
rliable's own resampling (``StratifiedBootstrap.update_indices``, ``StratifiedIndependentBootstrap._get_indices``)
draws from NumPy's global generator (``np.random.choice``), so the same scores, reps and seed gave intervals that
differed in their last digits from one call to the next, and a report regenerated from the same stored grid was not
the same page. :func:`interval_estimate` seeds that global generator for the call and puts its state back after: it
is the one place the package calls rliable's interval estimates, and :func:`interval` its one-aggregate form, which
``compare``'s report and ``tune``'s final check both use.
"""

import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["DEFAULT_REPS", "interval", "interval_estimate"]

#: Bootstrap replications of an interval, unless told otherwise (``sb3-ddpg-ext compare --bootstrap-reps``)
DEFAULT_REPS = 2000


def interval_estimate(
    scores: "np.ndarray | tuple[np.ndarray, ...]",
    func: Callable[..., np.ndarray],
    reps: int,
    seed: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    The point estimate and 95% percentile-bootstrap CI of ``func``, the same for the same arguments.

    :param scores: a (runs, tasks, ...) score array (stratified bootstrap over runs), or a tuple of such arrays,
        each its own independent sample (``func`` then takes one argument per array)
    :param func: the aggregate, returning a 1D array (``lambda x: np.array([metrics.aggregate_iqm(x)])``)
    :param reps: bootstrap replications
    :param seed: the bootstrap's seed
    :return: the point estimate, the lower and the upper bound, each a 1D array of ``func``'s length
    """
    from rliable import library

    value: Any = list(scores) if isinstance(scores, tuple) else scores
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        with warnings.catch_warnings():  # arch's notice that RandomState is deprecated (rliable passes one)
            warnings.simplefilter("ignore", FutureWarning)
            point, ci = library.get_interval_estimates(
                {"x": value}, func, reps=reps, random_state=np.random.RandomState(seed)
            )
    finally:
        np.random.set_state(state)
    return np.asarray(point["x"]), np.asarray(ci["x"][0]), np.asarray(ci["x"][1])


def interval(
    scores: np.ndarray, func: Callable[[np.ndarray], Any], reps: int = DEFAULT_REPS, seed: int = 0
) -> tuple[float, float, float]:
    """
    :param scores: (runs, tasks) scores
    :param func: the aggregate (``rliable.metrics.aggregate_iqm``...)
    :param reps: bootstrap replications
    :param seed: the bootstrap's seed
    :return: point estimate, lower and upper bound of the 95% stratified-bootstrap CI
    """
    point, low, high = interval_estimate(scores, lambda x: np.array([func(x)]), reps, seed)
    return float(point[0]), float(low[0]), float(high[0])
