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

__all__ = [
    "FALLBACK_THRESHOLDS",
    "MARGINS",
    "RANDOM_RETURNS",
    "SUCCESS_MARGIN",
    "SUCCESS_RATE_THRESHOLD",
    "margin_of",
    "parse_threshold",
    "success_rate_threshold_of",
    "threshold_of",
    "time_to_threshold",
]

#: The mean return of uniformly random actions over 20 episodes (env seeds 0..19, action space seeded 0;
#: measured with Gymnasium 1.4): the bottom of the range an equivalence margin is a fraction of
RANDOM_RETURNS: dict[str, float] = {
    "Pendulum-v1": -1245.9,
    "MountainCarContinuous-v0": -33.1,
    "InvertedPendulum-v5": 4.5,
    "InvertedDoublePendulum-v5": 52.4,
}
#: The fraction of the range from a random policy's return to the threshold within which two final scores count as
#: equivalent: 2% (Pendulum-v1 about ±21, MountainCarContinuous-v0 ±2.5, InvertedPendulum-v5 ±19,
#: InvertedDoublePendulum-v5 ±181). Smaller than the differences a user would choose by (on MountainCar 2.5 points is
#: the action cost of a slightly wasteful solved run; on InvertedDoublePendulum 181 is 2% of a score whose ceiling is
#: about 9,360) and larger than the evaluation noise of one seed's last three evaluations.
MARGIN_FRACTION = 0.02
#: Equivalence margins of a return set by hand, by env, where the rule above has no threshold to measure from:
#: FetchReach-v4's return is minus the steps of its 50 spent away from the goal (a solved run about -1.4 to -2;
#: uniformly random actions -49.7 over 20 episodes, env seeds 0..19), so 1.0 is one step. Its ``compare`` verdicts
#: read the success rate (margin
#: :data:`SUCCESS_MARGIN`); this margin serves the return-based checks, such as a tuned entry's reproduction
#: (``benchmarks/experiments/check_tuned.py``).
MARGINS: dict[str, float] = {"FetchReach-v4": 1.0}
#: The equivalence margin of a difference of two success rates: 10 percentage points
SUCCESS_MARGIN = 0.1
#: The success rate of the evaluation episodes at or above which a goal-conditioned run (an ``is_success`` key, such
#: as the Fetch tasks) counts as solving its task: 0.9, nine episodes in ten reach the goal, the level the HER and
#: Fetch papers' curves plateau at on FetchReach and the one a user deploying a policy would ask for
SUCCESS_RATE_THRESHOLD = 0.9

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


def margin_of(env_id: str, overrides: "Mapping[str, float] | None" = None) -> float | None:
    """
    :param env_id: the env
    :param overrides: margins given on the command line (``compare --margin ENV=VALUE``), by env
    :return: the equivalence margin of a final score on the env: the override, else :data:`MARGINS`, else
        :data:`MARGIN_FRACTION` of the distance from :data:`RANDOM_RETURNS` to the env's threshold; None where
        neither is known (no "equivalent" verdict is then given)
    """
    if overrides and env_id in overrides:
        return float(overrides[env_id])
    if env_id in MARGINS:
        return MARGINS[env_id]
    found = threshold_of(env_id)
    if found is None or env_id not in RANDOM_RETURNS:
        return None
    return round(MARGIN_FRACTION * abs(found[0] - RANDOM_RETURNS[env_id]), 1)


def success_rate_threshold_of(env_id: str, overrides: "Mapping[str, float] | None" = None) -> tuple[float, str]:
    """:return: the success rate at or above which a run of a goal-conditioned env counts as solved, and its source
    (``--threshold`` where given: a rate in [0, 1])"""
    if overrides and env_id in overrides:
        return float(overrides[env_id]), "--threshold"
    return SUCCESS_RATE_THRESHOLD, "success rate of the evaluation episodes (is_success)"
