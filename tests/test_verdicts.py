"""
Known-answer tests of the verdicts (issue 27), through the report's own code (``summarise`` and ``markdown`` of
:mod:`sb3_ddpg_ext.compare.report`, which ``compare`` and ``benchmarks/report/results_report.py`` both use).
"""

import math

import numpy as np
import pytest

from sb3_ddpg_ext.compare.report import RunRecord, markdown, summarise
from sb3_ddpg_ext.compare.verdicts import (
    compare_continuous,
    compare_success,
    final_score,
    holm,
    newcombe,
    seeds_for_means,
    seeds_for_proportions,
    wilson,
)

pytest.importorskip("rliable")


def _run(method: str, env_id: str, seed: int, curve: "list[float]", step: int = 1000) -> RunRecord:
    evaluations = [
        {"step": step * (i + 1), "mean_return": float(v), "bias": math.nan, "train_wall_time": float(i + 1)}
        for i, v in enumerate(curve)
    ]
    results = {
        "final_return": float(curve[-1]),
        "wall_time": 10.0,
        "steps_per_s": 100.0,
        "train_time": float(len(curve)),
        "n_timesteps": step * len(curve),
    }
    return RunRecord(method, env_id, seed, seed, results, evaluations)


def _verdict(summary: dict, env_id: str, a: str, b: str, metric: str) -> dict:
    (found,) = [v for v in summary[env_id]["verdicts"] if (v["a"], v["b"], v["metric"]) == (a, b, metric)]
    return found


MC = "MountainCarContinuous-v0"  # threshold 90 (Gymnasium's reward_threshold)


def test_six_of_ten_against_none_is_better_on_success():
    # OU solves 6 of 10 seeds (about 93) and fails the others at -1.4 (action cost spent); Gaussian learns to do
    # nothing on every seed (-0.05): the ranking statistic P(OU > Gaussian) of the final return is below 0.5, yet
    # the question a user asks ("how often does it solve it") has a clear answer
    ou = [_run("ou", MC, s, [-5.0, 93.0, 93.0, 93.0] if s < 6 else [-5.0, -1.4, -1.4, -1.4]) for s in range(10)]
    gauss = [_run("gauss", MC, s, [-5.0, -0.05, -0.05, -0.05]) for s in range(10)]
    summary = summarise(ou + gauss, ["ou", "gauss"], reps=500)
    for metric in ("solved at the end", "reached the threshold"):
        verdict = _verdict(summary, MC, "ou", "gauss", metric)
        assert verdict["word"] == "better", verdict
        assert verdict["p_value"] == pytest.approx(0.0108, abs=1e-3)  # Fisher's exact test
        assert verdict["difference"][0] == pytest.approx(0.6)
        assert verdict["difference"][1] == pytest.approx(0.2005, abs=2e-3)  # Newcombe
        assert verdict["difference"][2] == pytest.approx(0.8318, abs=2e-3)
    assert summary[MC]["table"]["ou"]["success"]["final"][:2] == [6, 10]
    _, low, high = summary[MC]["probability_of_improvement"]["ou"]["gauss"]
    assert low < 0.5 < high  # the statistic that read it as "no measurable difference"
    page = markdown(summary, 500, 0)
    assert "level" not in page.lower()


def test_five_of_five_each_is_inconclusive_and_no_spread_is_not_certainty():
    env_id = "InvertedPendulum-v5"  # threshold 950
    a = [_run("a", env_id, s, [500.0, 1000.0, 1000.0, 1000.0]) for s in range(5)]
    b = [_run("b", env_id, s, [300.0, 1000.0, 1000.0, 1000.0]) for s in range(5)]
    summary = summarise(a + b, ["a", "b"], reps=500)
    success = _verdict(summary, env_id, "a", "b", "solved at the end")
    assert success["word"] == "inconclusive"
    assert success["difference"][1] == pytest.approx(-0.434, abs=0.01)  # Newcombe: about ±0.43 at 5 of 5 each
    assert success["difference"][2] == pytest.approx(0.434, abs=0.01)
    score = _verdict(summary, env_id, "a", "b", "final score")
    assert score["word"] == "inconclusive" and score["degenerate"]
    assert "no spread" in score["phrase"]
    page = markdown(summary, 500, 0)
    assert "[1000.0, 1000.0]" not in page and "1000.0 (no spread)" in page
    assert "0.50 [0.50, 0.50]" not in page


def test_consistent_paired_effect_is_better_paired_only():
    # the seed explains most of the variance (as on Pendulum-v1); b is a by one std of the scores on every seed,
    # give or take a tenth of it
    rng = np.random.default_rng(3)
    seed_effect = rng.normal(-300.0, 60.0, size=10)
    sd = float(np.std(seed_effect, ddof=1))
    env_id = "Pendulum-v1"
    b = [_run("b", env_id, s, [-900.0, v, v, v]) for s, v in enumerate(seed_effect)]
    shifted = seed_effect + sd + rng.normal(0.0, 0.1 * sd, size=10)
    a = [_run("a", env_id, s, [-900.0, v, v, v]) for s, v in enumerate(shifted)]
    summary = summarise(a + b, ["a", "b"], reps=1000)
    score = _verdict(summary, env_id, "a", "b", "final score")
    assert score["word"] == "better" and score["n_pairs"] == 10
    assert score["p_value"] < 0.01  # every sign positive: 2 / 2**10
    assert score["unpaired"]["p_value"] > score["p_value"]
    # the same scores with the seeds unmatched (no shared seed): only the unpaired reading remains
    unmatched = [_run("a", env_id, s + 100, [-900.0, v, v, v]) for s, v in enumerate(shifted)]
    alone = _verdict(summarise(unmatched + b, ["a", "b"], reps=1000), env_id, "a", "b", "final score")
    assert alone["n_pairs"] == 0 and alone["p_value"] > score["p_value"]


def test_equivalent_only_inside_the_margin():
    close = compare_continuous(
        "final score",
        "a",
        "b",
        {i: 90.0 + 0.3 * i for i in range(8)},
        {i: 90.0 + 0.3 * i + 0.05 * (-1) ** i + 0.01 * i for i in range(8)},
        margin=2.5,
    )
    assert close.word == "equivalent" and close.phrase() == "equivalent within ±2.50"
    wide = compare_continuous(
        "final score",
        "a",
        "b",
        {i: 91.0 + 10 * (-1) ** i for i in range(8)},
        {i: 90.0 - 10 * (-1) ** i for i in range(8)},
        margin=2.5,
    )
    assert wide.word == "inconclusive" and "per method would detect" in wide.phrase()


def test_statistics_known_values():
    assert wilson(6, 10)[1:] == pytest.approx((0.3127, 0.8318), abs=1e-3)
    assert newcombe(6, 10, 0, 10) == pytest.approx((0.6, 0.2005, 0.8318), abs=2e-3)
    assert compare_success("a", "b", 6, 10, 0, 10).word == "better"
    assert compare_success("a", "b", 3, 10, 6, 10).word == "inconclusive"
    assert seeds_for_proportions(0.6, 0.3) == pytest.approx(42, abs=2)  # "about 40 seeds per arm would tell"
    assert seeds_for_proportions(0.5, 0.5) is None
    assert seeds_for_means(1.0, 1.0, paired=True) == 9  # (1.96 + 0.84)**2 + 1, rounded up
    assert seeds_for_means(1.0, 1.0, paired=False) == 17
    assert holm([0.01, 0.04, 0.03, math.nan]) == [True, False, False, False]
    assert holm([0.001, 0.02]) == [True, True]
    assert final_score([{"mean_return": v} for v in (0.0, 1.0, 2.0, 3.0)], 3) == 2.0
    with pytest.raises(ValueError, match="last_k"):
        final_score([{"mean_return": 1.0}], 0)
