"""
Return thresholds of the report's **time to a threshold** column, and the time a run took to reach one.

A threshold is, in this order: the command's ``--threshold ENV=VALUE``; the env's registered
``gymnasium.spec(env_id).reward_threshold`` (Gymnasium's "solved" return: MountainCarContinuous-v0 90,
InvertedPendulum-v5 950, InvertedDoublePendulum-v5 9100, Reacher-v5 -3.75, Hopper-v5 3800, HalfCheetah-v5 4800,
LunarLanderContinuous-v3 200); else :data:`FALLBACK_THRESHOLDS`, for envs Gymnasium registers without one
(Pendulum-v1: -200, the level commonly called solved, e.g. the RL Zoo's tuned DDPG and TD3 reach about -150); else
none, and the column is left empty.

A run reaches the threshold at its first evaluation whose mean return is at or above it; the time is that
evaluation's env step and its ``train_wall_time`` (seconds of training since ``learn`` started, evaluations
excluded; runs recorded before it existed have none).
"""

from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["FALLBACK_THRESHOLDS", "parse_threshold", "threshold_of", "time_to_threshold"]

#: Thresholds of envs that Gymnasium registers without a ``reward_threshold``: value and source
FALLBACK_THRESHOLDS: dict[str, tuple[float, str]] = {
    "Pendulum-v1": (-200.0, "commonly used; the RL Zoo's DDPG and TD3 reach about -150"),
}


def threshold_of(env_id: str, overrides: Mapping[str, float] | None = None) -> tuple[float, str] | None:
    """
    :param env_id: the env
    :param overrides: thresholds given on the command line, by env
    :return: the env's threshold and its source, or None
    """
    if overrides and env_id in overrides:
        return float(overrides[env_id]), "--threshold"
    try:
        import gymnasium

        registered = gymnasium.spec(env_id).reward_threshold
    except Exception:  # an env this machine cannot make: only the tables apply
        registered = None
    if registered is not None:
        return float(registered), "gymnasium reward_threshold"
    return FALLBACK_THRESHOLDS.get(env_id)


def time_to_threshold(evaluations: Sequence[Mapping[str, Any]], threshold: float) -> tuple[float, float] | None:
    """
    :param evaluations: a run's evaluations (``step``, ``mean_return``, ``train_wall_time``)
    :param threshold: the return to reach
    :return: the env steps and training seconds (NaN when not recorded) of the first evaluation at or above the
        threshold, or None when no evaluation reached it
    """
    for evaluation in evaluations:
        if float(evaluation["mean_return"]) >= threshold:
            return float(evaluation["step"]), float(evaluation.get("train_wall_time", float("nan")))
    return None


def parse_threshold(text: str) -> tuple[str, float]:
    """
    :param text: ``ENV=VALUE``
    :return: the env and the value
    :raises ValueError: naming the problem
    """
    import math

    env_id, sep, value = text.partition("=")
    if not sep or not env_id.strip():
        raise ValueError(f"expected ENV=VALUE, got {text!r}")
    try:
        number = float(value)
    except ValueError:
        raise ValueError(f"the threshold of {env_id.strip()!r} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"the threshold of {env_id.strip()!r} must be finite, got {value!r}")
    return env_id.strip(), number
