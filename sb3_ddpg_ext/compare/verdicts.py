"""
Verdicts that say what the data can say: the statistics behind ``compare``'s report and ``docs/results.rst``.

A comparison of two methods on one env gives one verdict per question, each in one of four words:

* **better** / **worse**: the 95% interval of the difference excludes no difference *and* the exact (or permutation)
  test rejects it at ``alpha`` (0.05). The two agree almost always; requiring both guards against the bootstrap's
  undercoverage at a handful of seeds (a percentile interval over 5 seeds covers about 85%, not 95%): the exact test
  has its stated size at any number of seeds;
* **equivalent within ±M**: the interval of the difference lies inside the margin ``M``
  (:func:`sb3_ddpg_ext.compare.thresholds.margin_of`);
* **inconclusive with N seeds**: anything else, with the seeds per method that would detect the observed difference
  at 80% power (a normal-approximation sample size, floored at the smallest number of seeds at which the exact test
  can reject at all; "no difference observed" when the estimate is 0).

There is no "level": an interval that contains 0 is not evidence of sameness.

The questions (:func:`pair_verdicts`):

* **success** (an env with a threshold): the runs whose final score is at or above the threshold, per method with a
  Wilson 95% interval; the difference of two methods' rates with Newcombe's hybrid-score interval (method 10 of
  Newcombe 1998, built from the two Wilson intervals) and Fisher's exact test. A solved/unsolved task is judged by how
  often it is solved: the ranking of the failed runs' returns says nothing a user acts on;
* **final score**: the mean of the last ``last_k`` evaluations of each run (:data:`DEFAULT_LAST_K`), goal-conditioned
  envs' success rate of the evaluation episodes in place of the return;
* **area under the curve**, **steps to the threshold** and **training seconds to the threshold** (sample
  efficiency; a run that never reached the threshold counts as its whole budget, a lower bound, so these differences
  are conservative for the method that reached it sooner).

The continuous questions are read twice. **Paired by seed**, where the two methods ran the same seeds: the grid gives
every method of a seed the same env seeds and evaluation start states, which on Pendulum-v1 explain most of the
variance of the final return, so the per-seed difference removes it: the mean difference with a bias-corrected and
accelerated (BCa) bootstrap interval (SciPy) and the exact sign-flip permutation test (SciPy's ``permutation_test``,
exact up to 2**16 sign patterns). **Unpaired**: the probability of improvement P(a > b) (Agarwal et al. 2021) with
rliable's stratified-bootstrap interval and the exact Mann-Whitney U test of P = 0.5, and the difference of the means
with a percentile bootstrap interval (for the equivalence margin). The verdict of record is the paired one where at
least two seeds are shared, else the unpaired one.

A sample with no spread (all seeds equal, as InvertedPendulum's 1000 on every seed) has a degenerate interval, which
is printed as "no spread over N seeds", never as certainty, and gives no equivalence.

Written here rather than taken whole from a library: SciPy supplies the tests, the Wilson interval and the bootstrap;
rliable the probability of improvement; neither has Newcombe's interval, a sample size for these tests or the
verdict rule, which are a few lines each (statsmodels has the first two but is not a dependency for so little).
"""

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from sb3_ddpg_ext.common.validation import is_number

__all__ = [
    "ALPHA",
    "DEFAULT_LAST_K",
    "POWER",
    "Verdict",
    "compare_continuous",
    "compare_success",
    "final_score",
    "holm",
    "newcombe",
    "probability_of_improvement",
    "probability_of_improvement_interval",
    "score_key_of",
    "seeds_for_means",
    "seeds_for_proportions",
    "wilson",
]

#: Test size and the power the "seeds that would tell" are computed for
ALPHA, POWER = 0.05, 0.8
#: Evaluations averaged into a run's final score. Three: one evaluation of 5-10 episodes is noisy (on
#: MountainCarContinuous-v0 a solved run's evaluations move by 1-3 points, on Pendulum-v1 by tens from the start
#: states alone), and the suite's grids evaluate 10-20 times a run, so the last three cover the last 10-30% of
#: training, where the runs have settled; more would average in the learning itself. ``compare --final-evals`` sets it.
DEFAULT_LAST_K = 3
#: Above this many seeds per method, "seeds that would tell" is written as "more than" it
MAX_SEEDS = 10_000
#: The smallest number of seeds per method at which each exact test can reject at ALPHA (two-sided): sign flips
#: 2 / 2**6 = 0.031; Mann-Whitney 4 against 4 gives 2 / 70 = 0.029; Fisher 4/4 against 0/4 gives 0.029
MIN_SEEDS = {"sign-flip": 6, "mann-whitney": 4, "fisher": 4}


def _z(q: float) -> float:
    from scipy.stats import norm

    return float(norm.ppf(q))


def wilson(successes: int, n: int) -> tuple[float, float, float]:
    """:return: the rate ``successes / n`` and its Wilson 95% interval (NaNs for no runs)"""
    if n <= 0:
        return (math.nan,) * 3
    from scipy.stats import binomtest

    ci = binomtest(int(successes), int(n)).proportion_ci(confidence_level=1 - ALPHA, method="wilson")
    return successes / n, float(ci.low), float(ci.high)


def newcombe(k1: int, n1: int, k2: int, n2: int) -> tuple[float, float, float]:
    """
    :return: the difference of two rates ``k1/n1 - k2/n2`` and Newcombe's 95% hybrid-score interval (method 10 of
        Newcombe 1998: ``d - sqrt((p1 - l1)**2 + (u2 - p2)**2)`` to ``d + sqrt((u1 - p1)**2 + (p2 - l2)**2)`` from
        the Wilson intervals ``[l, u]`` of each rate)
    """
    p1, l1, u1 = wilson(k1, n1)
    p2, l2, u2 = wilson(k2, n2)
    d = p1 - p2
    return d, d - math.hypot(p1 - l1, u2 - p2), d + math.hypot(u1 - p1, p2 - l2)


def seeds_for_proportions(p1: float, p2: float) -> int | None:
    """
    :return: seeds per method for a two-sided test of two rates at ALPHA to detect ``p1 - p2`` with POWER (the
        normal approximation of Fleiss et al.; at least :data:`MIN_SEEDS` ``["fisher"]``), None when they are equal
    """
    if not (math.isfinite(p1) and math.isfinite(p2)) or p1 == p2:
        return None
    za, zb = _z(1 - ALPHA / 2), _z(POWER)
    bar = (p1 + p2) / 2
    n = (za * math.sqrt(2 * bar * (1 - bar)) + zb * math.sqrt(p1 * (1 - p1) + p2 * (1 - p2))) ** 2 / (p1 - p2) ** 2
    return max(MIN_SEEDS["fisher"], math.ceil(n))


def seeds_for_means(delta: float, sd: float, paired: bool) -> int | None:
    """
    :param delta: the observed difference
    :param sd: the std of the per-seed differences (paired) or the pooled std of the two samples (unpaired)
    :param paired: the design
    :return: seeds per method for a two-sided test at ALPHA to detect ``delta`` with POWER (normal approximation,
        plus one seed for the t distribution's heavier tails; at least the exact test's minimum), None for no
        observed difference
    """
    if not (math.isfinite(delta) and math.isfinite(sd)) or delta == 0:
        return None
    za, zb = _z(1 - ALPHA / 2), _z(POWER)
    n = (1 if paired else 2) * ((za + zb) * sd / delta) ** 2 + 1
    return max(MIN_SEEDS["sign-flip" if paired else "mann-whitney"], math.ceil(n))


def holm(p_values: Sequence[float], alpha: float = ALPHA) -> list[bool]:
    """:return: for each p-value, whether it is rejected by Holm's step-down correction at ``alpha`` (NaN: never)"""
    order = sorted((p, i) for i, p in enumerate(p_values) if math.isfinite(p))
    rejected = [False] * len(p_values)
    m = len(order)
    for rank, (p, i) in enumerate(order):
        if p > alpha / (m - rank):
            break
        rejected[i] = True
    return rejected


def final_score(
    evaluations: Sequence[Mapping[str, Any]], last_k: int = DEFAULT_LAST_K, key: str = "mean_return"
) -> float:
    """:return: the mean of ``key`` over a run's last ``last_k`` evaluations (all of them if it has fewer)"""
    if last_k < 1:
        raise ValueError(f"last_k must be at least 1, got {last_k}")
    values = [float(e[key]) for e in list(evaluations)[-last_k:] if e.get(key) is not None]
    return float(np.mean(values)) if values else math.nan


@dataclass
class Verdict:
    """
    One question about two methods on one env: the statistics and the word they allow.

    ``difference`` is ``a - b`` in the metric's units (for success, of the rates); ``word`` is the verdict of record
    (paired where the seeds are shared), ``unpaired_word`` the unpaired reading beside it.
    """

    metric: str
    a: str
    b: str
    n_a: int
    n_b: int
    higher_is_better: bool = True
    difference: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    statistic: str = ""
    test: str = ""
    p_value: float = math.nan
    word: str = "inconclusive"
    seeds_needed: int | None = None
    margin: float | None = None
    degenerate: bool = False
    n_pairs: int = 0
    paired: dict[str, Any] | None = None
    unpaired: dict[str, Any] = field(default_factory=dict)
    unpaired_word: str = ""
    holm: bool | None = None
    note: str = ""

    @property
    def decisive(self) -> bool:
        """:return: whether the verdict is better or worse"""
        return self.word in ("better", "worse")

    def phrase(self) -> str:
        """:return: the verdict in words: "better", "equivalent within ±M", "inconclusive with N seeds (...)"."""
        if self.word == "equivalent":
            return f"equivalent within ±{_num(self.margin)}"
        if self.word in ("better", "worse"):
            return self.word
        n = min(self.n_a, self.n_b) if not self.n_pairs else self.n_pairs
        if self.degenerate:
            return f"inconclusive with {n} seeds (no spread: every seed gave the same value)"
        if self.seeds_needed is None:
            return f"inconclusive with {n} seeds (no difference observed)"
        need = f"more than {MAX_SEEDS}" if self.seeds_needed > MAX_SEEDS else f"about {self.seeds_needed}"
        return f"inconclusive with {n} seeds ({need} per method would detect this difference at 80% power)"

    def as_dict(self) -> dict[str, Any]:
        """:return: the verdict as JSON-ready data, with its phrase"""
        return {**asdict(self), "phrase": self.phrase()}


def _num(value: float | None) -> str:
    if value is None or not math.isfinite(value):
        return "—"
    return f"{value:.1f}" if abs(value) >= 100 else f"{value:.2f}" if abs(value) >= 1 else f"{value:.3g}"


def _word(low: float, high: float, p: float, zero: float, higher_is_better: bool) -> str:
    """better/worse when the interval excludes ``zero`` on one side and the test rejects, else inconclusive"""
    if not (math.isfinite(low) and math.isfinite(high) and math.isfinite(p)) or p >= ALPHA:
        return "inconclusive"
    if low > zero:
        return "better" if higher_is_better else "worse"
    if high < zero:
        return "worse" if higher_is_better else "better"
    return "inconclusive"


def _bootstrap(data: tuple[np.ndarray, ...], statistic: Any, reps: int, seed: int, method: str) -> tuple[float, float]:
    from scipy.stats import bootstrap

    with warnings.catch_warnings():  # SciPy warns of small or degenerate samples: the callers check the spread
        warnings.simplefilter("ignore")
        result = bootstrap(
            data, statistic, n_resamples=reps, method=method, rng=np.random.default_rng(seed), vectorized=True
        )
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


def _paired(diffs: np.ndarray, reps: int, seed: int) -> dict[str, Any]:
    """The per-seed differences: mean, BCa interval, exact sign-flip p, the std, and whether they have no spread."""
    from scipy.stats import permutation_test

    mean = float(np.mean(diffs))
    spread = bool(np.ptp(diffs) > 1e-12 * max(1.0, float(np.max(np.abs(diffs)))))
    if spread:
        low, high = _bootstrap((diffs,), lambda x, axis: np.mean(x, axis=axis), reps, seed, "BCa")
        if not (math.isfinite(low) and math.isfinite(high)):  # BCa undefined (e.g. one outlying value): percentile
            low, high = _bootstrap((diffs,), lambda x, axis: np.mean(x, axis=axis), reps, seed, "percentile")
    else:
        low = high = mean
    if np.all(diffs == 0):
        p = 1.0
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            p = float(
                permutation_test(
                    (diffs,),
                    lambda x, axis: np.mean(x, axis=axis),
                    permutation_type="samples",
                    n_resamples=2**16,
                    vectorized=True,
                    rng=np.random.default_rng(seed),
                ).pvalue
            )
    return {
        "mean": mean,
        "low": low,
        "high": high,
        "p_value": p,
        "sd": float(np.std(diffs, ddof=1)) if len(diffs) > 1 else math.nan,
        "degenerate": not spread,
        "test": "exact sign-flip permutation test",
    }


def probability_of_improvement(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    """
    P(x > y) of two samples along ``axis`` (ties count a half): the Mann-Whitney U statistic over ``n * m``, which
    is what ``rliable.metrics.probability_of_improvement`` computes for one task. Written vectorised here so that
    SciPy's bootstrap resamples it in one call (rliable's own interval takes seconds a pair: its resampling loops
    in Python).
    """
    x, y = np.moveaxis(np.asarray(x), axis, -1), np.moveaxis(np.asarray(y), axis, -1)
    greater = (x[..., :, None] > y[..., None, :]).mean(axis=(-2, -1))
    equal = (x[..., :, None] == y[..., None, :]).mean(axis=(-2, -1))
    return greater + 0.5 * equal


def probability_of_improvement_interval(
    a: np.ndarray, b: np.ndarray, reps: int = 2000, seed: int = 0
) -> tuple[float, float, float]:
    """:return: P(a > b) and its 95% percentile-bootstrap interval (the runs of each resampled independently, which
    is rliable's stratified bootstrap for one task); ``(P, P, P)`` for a sample of one run"""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    point = float(probability_of_improvement(a, b))
    if len(a) < 2 or len(b) < 2 or (np.ptp(a) == 0 and np.ptp(b) == 0):
        return point, point, point
    low, high = _bootstrap((a, b), probability_of_improvement, reps, seed, "percentile")
    return point, low, high


def _unpaired(a: np.ndarray, b: np.ndarray, reps: int, seed: int) -> dict[str, Any]:
    """P(a > b) with its bootstrap interval and the Mann-Whitney p; the difference of the means with its interval."""
    from scipy.stats import mannwhitneyu

    point, lo, hi = probability_of_improvement_interval(a, b, reps, seed)
    if np.ptp(np.concatenate([a, b])) == 0:
        p = 1.0
    else:
        p = float(mannwhitneyu(a, b, alternative="two-sided", method="auto").pvalue)
    spread = bool(np.ptp(a) > 0 or np.ptp(b) > 0)
    diff = float(np.mean(a) - np.mean(b))
    if spread:
        low, high = _bootstrap(
            (a, b), lambda x, y, axis: np.mean(x, axis=axis) - np.mean(y, axis=axis), reps, seed, "percentile"
        )
    else:
        low = high = diff
    pooled = math.sqrt((np.var(a, ddof=1) + np.var(b, ddof=1)) / 2) if min(len(a), len(b)) > 1 else math.nan
    return {
        "probability_of_improvement": (point, lo, hi),
        "p_value": p,
        "test": "exact Mann-Whitney U test" if len(a) + len(b) <= 16 else "Mann-Whitney U test",
        "mean_difference": (diff, low, high),
        "pooled_sd": pooled,
        "degenerate": not spread,
    }


def compare_continuous(
    metric: str,
    a: str,
    b: str,
    scores_a: Mapping[int, float],
    scores_b: Mapping[int, float],
    higher_is_better: bool = True,
    margin: float | None = None,
    reps: int = 2000,
    seed: int = 0,
) -> Verdict:
    """
    :param metric: what the scores are ("final score", "area under the curve", ...)
    :param a: the first method (the difference is ``a - b``)
    :param b: the second method
    :param scores_a: ``a``'s score by seed (non-finite scores are left out)
    :param scores_b: ``b``'s score by seed
    :param higher_is_better: False for times (steps, seconds)
    :param margin: the equivalence margin in the scores' units (None: no equivalence verdict)
    :param reps: bootstrap replications
    :param seed: the bootstrap's and the permutation test's seed
    :return: the verdict, paired by seed where at least two seeds are shared
    """
    sa = {int(s): float(v) for s, v in scores_a.items() if math.isfinite(float(v))}
    sb = {int(s): float(v) for s, v in scores_b.items() if math.isfinite(float(v))}
    verdict = Verdict(metric, a, b, len(sa), len(sb), higher_is_better=higher_is_better, margin=margin)
    if len(sa) < 2 or len(sb) < 2:
        verdict.note = "fewer than 2 runs of a method: no interval"
        verdict.seeds_needed = None
        return verdict
    x, y = np.asarray(list(sa.values())), np.asarray(list(sb.values()))
    unpaired = _unpaired(x, y, reps, seed)
    verdict.unpaired = unpaired
    diff, low, high = unpaired["mean_difference"]
    _, plow, phigh = unpaired["probability_of_improvement"]
    unpaired_word = _word(plow - 0.5, phigh - 0.5, unpaired["p_value"], 0.0, higher_is_better)
    if unpaired_word == "inconclusive" and _inside(low, high, margin) and not unpaired["degenerate"]:
        unpaired_word = "equivalent"
    verdict.unpaired_word = unpaired_word
    shared = sorted(set(sa) & set(sb))
    if len(shared) >= 2:
        diffs = np.asarray([sa[s] - sb[s] for s in shared])
        paired = _paired(diffs, reps, seed)
        verdict.paired, verdict.n_pairs = paired, len(shared)
        verdict.difference = (paired["mean"], paired["low"], paired["high"])
        verdict.statistic, verdict.test, verdict.p_value = "mean per-seed difference", paired["test"], paired["p_value"]
        verdict.degenerate = paired["degenerate"]
        word = _word(paired["low"], paired["high"], paired["p_value"], 0.0, higher_is_better)
        if word == "inconclusive" and not paired["degenerate"] and _inside(paired["low"], paired["high"], margin):
            word = "equivalent"
        verdict.word = word
        verdict.seeds_needed = seeds_for_means(paired["mean"], paired["sd"], paired=True)
    else:
        verdict.difference = (diff, low, high)
        verdict.statistic, verdict.test, verdict.p_value = (
            "difference of the means",
            unpaired["test"],
            unpaired["p_value"],
        )
        verdict.degenerate = unpaired["degenerate"]
        verdict.word = unpaired_word
        verdict.seeds_needed = seeds_for_means(diff, unpaired["pooled_sd"], paired=False)
    if verdict.degenerate:
        verdict.seeds_needed = None
    return verdict


def _inside(low: float, high: float, margin: float | None) -> bool:
    return margin is not None and math.isfinite(low) and math.isfinite(high) and -margin <= low and high <= margin


def compare_success(
    a: str, b: str, k_a: int, n_a: int, k_b: int, n_b: int, margin: float | None = 0.1, metric: str = "success"
) -> Verdict:
    """
    :param a: the first method
    :param b: the second method
    :param k_a: ``a``'s runs that succeeded, of ``n_a``
    :param k_b: ``b``'s runs that succeeded, of ``n_b``
    :param margin: the equivalence margin of the difference of the rates
    :param metric: the question's name
    :return: the difference of the success rates with Newcombe's interval and Fisher's exact test, and its verdict
    """
    from scipy.stats import fisher_exact

    verdict = Verdict(metric, a, b, n_a, n_b, margin=margin)
    if n_a < 1 or n_b < 1:
        verdict.note = "a method has no runs"
        return verdict
    verdict.difference = newcombe(k_a, n_a, k_b, n_b)
    verdict.statistic, verdict.test = "difference of the success rates (Newcombe)", "Fisher's exact test"
    verdict.p_value = float(fisher_exact([[k_a, n_a - k_a], [k_b, n_b - k_b]]).pvalue)
    _, low, high = verdict.difference
    word = _word(low, high, verdict.p_value, 0.0, True)
    if word == "inconclusive" and _inside(low, high, margin):
        word = "equivalent"
    verdict.word = verdict.unpaired_word = word
    verdict.seeds_needed = seeds_for_proportions(k_a / n_a, k_b / n_b)
    return verdict


def score_key_of(runs: Sequence[Any]) -> str:
    """
    The score a report judges a set of runs by.

    :param runs: run records (anything with an ``evaluations`` list of dicts)
    :return: ``success_rate`` where every evaluation of every run has a numeric one (a goal-conditioned env), else
        ``mean_return``
    """
    rated = bool(runs) and all(is_number(e.get("success_rate")) for r in runs for e in r.evaluations)
    return "success_rate" if rated else "mean_return"
