"""
Pure estimators of the diagnostics: Monte-Carlo discounted returns and the critic's bias against them.

The overestimation bias follows Fujimoto et al. 2018 (Addressing function approximation error in actor-critic
methods, figure 1): along episodes of the current (deterministic) policy, the critic's estimate ``Q(s_t, a_t)`` is put
beside the discounted return actually observed from ``s_t``, ``G_t = sum_k gamma^k r_{t+k}``; their mean difference
is the bias (positive: the critic overestimates).

An episode cut by a time limit (truncated, not terminated) has no observed return beyond its last step, so ``G_t``
of its last states misses the rest of the discounted sum. Those states are left out: the last ``tail`` states of each
truncated episode (at most ``max_tail_fraction`` of it, so that short episodes still count); :func:`default_tail`
chooses ``tail`` so that the missing part weighs at most 10% of the discounted sum.
"""

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["OverestimationEstimate", "default_tail", "discounted_returns", "overestimation_bias"]


def discounted_returns(rewards: ArrayLike, gamma: float, episode_ends: ArrayLike) -> np.ndarray:
    """
    Discounted return from every step, ``G_t = r_t + gamma * G_{t+1}``, restarting at each episode's end.

    :param rewards: rewards of consecutive steps, shape (N,)
    :param gamma: discount factor in [0, 1]
    :param episode_ends: True at the last step of each episode, shape (N,); the last step always ends one
    :return: the returns, shape (N,)
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    ends = np.asarray(episode_ends, dtype=bool)
    if rewards.shape != ends.shape or rewards.ndim != 1:
        raise ValueError(f"rewards and episode_ends must be 1-D of the same length, got {rewards.shape}, {ends.shape}")
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma must be in [0, 1], got {gamma}")
    returns = np.zeros_like(rewards)
    following = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        if ends[t] or t == len(rewards) - 1:
            following = 0.0
        following = rewards[t] + gamma * following
        returns[t] = following
    return returns


def default_tail(gamma: float, weight: float = 0.1) -> int:
    """
    :param gamma: discount factor
    :param weight: the largest part of the discounted sum that may be missing
    :return: the number of steps ``k`` with ``gamma^k <= weight`` (0 for ``gamma`` 0)
    """
    if gamma <= 0.0:
        return 0
    if gamma >= 1.0:
        raise ValueError("gamma 1 has no finite horizon: give tail explicitly")
    return math.ceil(math.log(weight) / math.log(gamma))


@dataclass(frozen=True)
class OverestimationEstimate:
    """
    The critic's bias on the states an estimate kept.

    :param bias: mean of ``Q(s_t, a_t) - G_t``
    :param normalised_bias: ``bias / |mean G_t|`` (NaN when the mean return is 0)
    :param mean_q: mean of ``Q(s_t, a_t)``
    :param mean_return: mean of ``G_t``
    :param n_states: states kept
    """

    bias: float
    normalised_bias: float
    mean_q: float
    mean_return: float
    n_states: int


def overestimation_bias(
    q_values: ArrayLike,
    rewards: ArrayLike,
    gamma: float,
    episode_ends: ArrayLike,
    truncated: ArrayLike | None = None,
    tail: int = 0,
    max_tail_fraction: float = 0.5,
) -> OverestimationEstimate:
    """
    The critic's overestimation along episodes (see the module's documentation).

    :param q_values: ``Q(s_t, a_t)`` of the action taken at each step, shape (N,)
    :param rewards: the reward of each step, shape (N,)
    :param gamma: the discount factor the critic was trained with
    :param episode_ends: True at the last step of each episode (terminated or truncated)
    :param truncated: True at the last step of an episode cut by a time limit (None: no episode was)
    :param tail: states left out at the end of each truncated episode
    :param max_tail_fraction: at most this part of a truncated episode is left out
    :return: the estimate (NaN values and ``n_states`` 0 when nothing is left)
    """
    q_values = np.asarray(q_values, dtype=np.float64).reshape(-1)
    ends = np.asarray(episode_ends, dtype=bool).reshape(-1)
    returns = discounted_returns(rewards, gamma, ends)
    if q_values.shape != returns.shape:
        raise ValueError(f"q_values has shape {q_values.shape}, rewards {returns.shape}")
    cut = np.zeros_like(ends) if truncated is None else np.asarray(truncated, dtype=bool).reshape(-1)
    if cut.shape != ends.shape:
        raise ValueError(f"truncated has shape {cut.shape}, episode_ends {ends.shape}")
    if tail < 0:
        raise ValueError(f"tail must be >= 0, got {tail}")
    keep = np.ones_like(ends)
    start = 0
    for t in range(len(ends)):
        if ends[t] or t == len(ends) - 1:
            length = t + 1 - start
            if cut[t] and tail > 0:
                dropped = min(tail, int(length * max_tail_fraction))
                if dropped > 0:
                    keep[t + 1 - dropped : t + 1] = False
            start = t + 1
    if not keep.any():
        nan = float("nan")
        return OverestimationEstimate(nan, nan, nan, nan, 0)
    mean_q = float(q_values[keep].mean())
    mean_return = float(returns[keep].mean())
    bias = float((q_values[keep] - returns[keep]).mean())
    normalised = bias / abs(mean_return) if mean_return != 0 else float("nan")
    return OverestimationEstimate(bias, normalised, mean_q, mean_return, int(keep.sum()))
