"""
The comparison's report, from the study's COMPLETE trials (one per cell: the first, should a race have made two):

* ``evaluations.csv``: every evaluation (method, env, seed, step, mean and std return, the critic's bias...);
* ``runs.csv``: one row per run (final return, area under the curve, wall time, env steps/s, final bias, env steps
  and training seconds to the env's threshold, empty when not reached);
* ``report.md``: per env, a table of each method's final return, area under the curve, wall time and env steps per
  second, as interquartile mean (IQM) and mean across seeds with 95% stratified-bootstrap confidence intervals, the
  **time to the env's threshold** (:mod:`sb3_ddpg_ext.compare.thresholds`) in env steps and training seconds (IQM with
  CI over the runs that reached it, and how many did), the cells completed out of those planned, and
  the probability of improvement between methods (all with ``rliable``, Agarwal et al. 2021); ``summary.json`` holds
  the same numbers unrounded;
* ``learning_curves.png`` and ``overestimation.png`` (:mod:`sb3_ddpg_ext.compare.plots`).

**Area under the curve**: the trapezoidal integral of the mean evaluation return over the evaluation steps, divided by
the steps it spans: the return averaged over training, in the return's units. **Final return**: the mean return of
the last evaluation (at the end of training). **Env steps/s**: training steps over training time, evaluations
excluded; **wall time**: the whole run, evaluations included.

Each confidence interval is rliable's stratified bootstrap seeded with ``bootstrap_seed``
(:func:`sb3_ddpg_ext.compare.bootstrap.interval_estimate`), so the same stored grid gives the same page.
"""

import csv
import io
import json
import math
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState

from sb3_ddpg_ext.common.files import atomic_write_text
from sb3_ddpg_ext.common.validation import is_number
from sb3_ddpg_ext.compare.cell import CellError, check_cell_attrs
from sb3_ddpg_ext.compare.grid import cell_trials
from sb3_ddpg_ext.compare.thresholds import (
    SUCCESS_MARGIN,
    margin_of,
    success_rate_threshold_of,
    threshold_of,
    time_to_threshold,
)
from sb3_ddpg_ext.compare.verdicts import (
    DEFAULT_LAST_K,
    Verdict,
    compare_continuous,
    compare_success,
    final_score,
    holm,
    probability_of_improvement_interval,
    score_key_of,
    wilson,
)
from sb3_ddpg_ext.stats import DEFAULT_REPS, interval

__all__ = [
    "EVALUATION_COLUMNS",
    "METRICS",
    "RunRecord",
    "area_under_curve",
    "cell_counts",
    "collect_runs",
    "interval",
    "run_record",
    "write_report",
]

EVALUATION_COLUMNS = (
    "method",
    "env",
    "seed",
    "step",
    "mean_return",
    "std_return",
    "success_rate",
    "bias",
    "normalised_bias",
    "mean_q",
    "mean_discounted_return",
    "n_bias_states",
    "trial",
)
#: The table's metrics: column name and title.
METRICS = (
    ("final_return", "final return"),
    ("auc", "area under the curve"),
    ("wall_time", "wall time (s)"),
    ("steps_per_s", "env steps/s"),
)


@dataclass
class RunRecord:
    """One completed cell: its key fields, results and evaluations."""

    method: str
    env_id: str
    seed: int
    trial: int
    results: dict[str, Any]
    evaluations: list[dict[str, Any]]
    #: Where the run's entry came from (the cell's ``source``: file and entry, and for a ``zoo-*`` method on a Fetch
    #: ``-v4`` id the Zoo's ``-v1`` entry it was mapped to)
    source: str = ""

    @property
    def auc(self) -> float:
        """:return: the area under the learning curve (see the module's documentation)"""
        return area_under_curve([e["step"] for e in self.evaluations], [e["mean_return"] for e in self.evaluations])


def area_under_curve(steps: Sequence[float], returns: Sequence[float]) -> float:
    """:return: trapezoidal integral of ``returns`` over ``steps`` over the span (the value itself for one point)"""
    steps_array, returns_array = np.asarray(steps, dtype=float), np.asarray(returns, dtype=float)
    if len(steps_array) == 1 or steps_array[-1] == steps_array[0]:
        return float(returns_array.mean())
    area = float(np.sum((returns_array[1:] + returns_array[:-1]) * np.diff(steps_array)) / 2.0)
    return area / float(steps_array[-1] - steps_array[0])


#: Results a completed trial must hold as finite numbers, and each of its evaluations.
NEEDED_RESULTS = ("final_return", "wall_time", "steps_per_s")
NEEDED_EVALUATION = ("step", "mean_return")


def _number(value: Any) -> float:
    """A stored result as a float, NaN where it is missing (None) or not a number."""
    return float(value) if is_number(value) else math.nan


def _finite(name: str, value: Any) -> None:
    if not is_number(value) or not math.isfinite(float(value)):
        raise ValueError(f"{name} is not a finite number: {str(value)[:60]!r}")


def run_record(trial: FrozenTrial) -> RunRecord:
    """
    :param trial: a COMPLETE comparison trial
    :return: its record, its values checked (a shared database anyone may write to)
    :raises ValueError: naming what is missing or of the wrong type
    """
    attrs = trial.user_attrs
    try:
        cell = check_cell_attrs(attrs)
    except CellError as error:
        raise ValueError(str(error)) from None
    results = {key[len("result_") :]: value for key, value in attrs.items() if key.startswith("result_")}
    evaluations = results.pop("evaluations", None)
    for name in NEEDED_RESULTS:
        _finite(f"result_{name}", results.get(name))
    for name, value in results.items():
        if value is not None and not is_number(value):
            raise ValueError(f"result_{name} is not a number: {str(value)[:60]!r}")
    if not isinstance(evaluations, list) or not evaluations or not all(isinstance(e, dict) for e in evaluations):
        raise ValueError("result_evaluations is not a non-empty list of evaluations")
    for evaluation in evaluations:
        for name in NEEDED_EVALUATION:
            _finite(f"an evaluation's {name}", evaluation.get(name))
        if not is_number(evaluation.get("bias")):  # the bias plot's values (NaN where it could not be measured)
            raise ValueError(f"an evaluation's bias is not a number: {str(evaluation.get('bias'))[:60]!r}")
        for name in EVALUATION_COLUMNS[3:-1]:  # what the CSV writes, besides the cell and the trial
            value = evaluation.get(name)
            if value is not None and not is_number(value):
                raise ValueError(f"an evaluation's {str(name)[:40]} is not a number: {str(value)[:60]!r}")
    return RunRecord(cell["method"], cell["env_id"], cell["seed"], trial.number, results, evaluations, cell["source"])


def collect_runs(study: optuna.Study, log: Callable[[str], None] | None = None) -> list[RunRecord]:
    """
    :param study: the comparison's study
    :param log: where the line about a skipped trial goes (default: stderr)
    :return: one record per completed cell (the first COMPLETE trial of each whose results pass the checks; a trial
        whose do not is skipped with a warning line naming it), sorted by method, env and seed
    """
    say = log or (lambda text: print(text, file=sys.stderr, flush=True))
    records = []
    for trials in cell_trials(study).values():
        complete = [trial for trial in trials if trial.state == TrialState.COMPLETE]
        for trial in sorted(complete, key=lambda t: t.number):
            try:
                records.append(run_record(trial))
                break
            except ValueError as error:
                say(f"warning: trial {trial.number} of study {study.study_name!r} is left out of the report: {error}")
    return sorted(records, key=lambda r: (r.env_id, r.method, r.seed))


def cell_counts(study: optuna.Study) -> dict[str, dict[str, list[int]]]:
    """
    :return: per env and method, ``[completed, planned]`` cells: every cell ever enqueued in the study is planned
        (the study holds the grid; no run folder is needed), completed when one of its trials is COMPLETE
    """
    counts: dict[str, dict[str, list[int]]] = {}
    for trials in cell_trials(study).values():
        attrs = trials[0].user_attrs
        pair = counts.setdefault(str(attrs.get("env_id")), {}).setdefault(str(attrs.get("method")), [0, 0])
        pair[1] += 1
        pair[0] += any(t.state == TrialState.COMPLETE for t in trials)
    return counts


def threshold_row(
    runs: Sequence[RunRecord],
    threshold: float,
    source: str,
    reps: int = DEFAULT_REPS,
    seed: int = 0,
    key: str = "mean_return",
) -> dict[str, Any]:
    """
    :param key: the evaluation's score that must reach the threshold (``success_rate`` on a goal env)
    :return: the time-to-threshold cells of one method on one env: ``threshold``, ``source``, ``reached`` (runs that
        reached it), ``runs``, and ``steps``/``seconds`` as IQM with CI over the runs that reached it (NaN: none did,
        or no wall time was recorded)
    """
    from rliable import metrics

    times = [t for t in (_reached(r, threshold, key) for r in sorted(runs, key=lambda r: r.seed)) if t]
    row: dict[str, Any] = {"threshold": threshold, "source": source, "reached": len(times), "runs": len(runs)}
    nan = (float("nan"),) * 3
    steps = np.asarray([t[0] for t in times], dtype=float).reshape(-1, 1)
    seconds = np.asarray([t[1] for t in times if math.isfinite(t[1])], dtype=float).reshape(-1, 1)
    row["steps"] = interval(steps, metrics.aggregate_iqm, reps, seed) if len(steps) else nan
    row["seconds"] = interval(seconds, metrics.aggregate_iqm, reps, seed) if len(seconds) else nan
    return row


def _fmt(value: float) -> str:
    if not math.isfinite(value):
        return "nan"
    return f"{value:.1f}" if abs(value) >= 100 else f"{value:.2f}"


def fmt_interval(point: float, low: float, high: float) -> str:
    """:return: ``point [low, high]`` as the table writes it; ``point (no spread)`` for an interval of no width
    (every run gave the same value, or one run), which is not certainty and is never printed as ``[x, x]``"""
    if math.isfinite(point) and low == high:
        return f"{_fmt(point)} (no spread)"
    return f"{_fmt(point)} [{_fmt(low)}, {_fmt(high)}]"


def _write_csv(path: Path, columns: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> None:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(columns), extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, buffer.getvalue())


def _by_env(records: Sequence[RunRecord]) -> dict[str, dict[str, list[RunRecord]]]:
    grouped: dict[str, dict[str, list[RunRecord]]] = {}
    for record in records:
        grouped.setdefault(record.env_id, {}).setdefault(record.method, []).append(record)
    return grouped


def metric_scores(runs: Sequence[RunRecord], metric: str) -> np.ndarray:
    """:return: the runs' values of a metric as a (runs, 1) matrix, in seed order"""
    ordered = sorted(runs, key=lambda r: r.seed)
    values = [r.auc if metric == "auc" else float(r.results[metric]) for r in ordered]
    return np.asarray(values, dtype=float).reshape(-1, 1)


def summarise(
    records: Sequence[RunRecord],
    methods: Sequence[str] | None = None,
    reps: int = DEFAULT_REPS,
    seed: int = 0,
    thresholds: Mapping[str, float] | None = None,
    counts: Mapping[str, Mapping[str, Sequence[int]]] | None = None,
    last_k: int = DEFAULT_LAST_K,
    margins: Mapping[str, float] | None = None,
) -> dict[str, Any]:
    """
    :param records: the completed runs
    :param methods: the order of the methods
    :param reps: bootstrap replications
    :param seed: the bootstrap's seed
    :param thresholds: thresholds by env replacing the defaults (:mod:`sb3_ddpg_ext.compare.thresholds`)
    :param counts: :func:`cell_counts` (the cells completed and planned, per env and method)
    :param last_k: evaluations averaged into a run's final score
        (:data:`~sb3_ddpg_ext.compare.verdicts.DEFAULT_LAST_K`)
    :param margins: equivalence margins by env replacing the defaults
        (:func:`~sb3_ddpg_ext.compare.thresholds.margin_of`)
    :return: per env and method, each metric's IQM and mean with CIs, the final score, the success rates, the time to
        the env's threshold and the cells; per env, probabilities of improvement and the verdicts of every pair of
        methods (:func:`env_verdicts`, Holm-corrected over the whole summary)
    """
    from rliable import metrics

    summary: dict[str, Any] = {}
    for env_id, by_method in _by_env(records).items():
        names = [m for m in (methods or sorted(by_method)) if m in by_method]
        names += [m for m in sorted(by_method) if m not in names]
        score_key = score_key_of([r for runs in by_method.values() for r in runs])
        success_at = success_threshold_of(env_id, score_key, thresholds)
        table: dict[str, Any] = {}
        for method in names:
            runs = by_method[method]
            row: dict[str, Any] = {"runs": len(runs), "seeds": sorted(r.seed for r in runs)}
            for metric, _ in METRICS:
                scores = metric_scores(runs, metric)
                row[metric] = {
                    "iqm": interval(scores, metrics.aggregate_iqm, reps, seed),
                    "mean": interval(scores, metrics.aggregate_mean, reps, seed),
                }
            if success_at is not None:  # a goal env's time is to its success rate's threshold
                row["threshold"] = threshold_row(runs, success_at[0], success_at[1], reps, seed, score_key)
            planned = (counts or {}).get(env_id, {}).get(method)
            row["cells"] = list(planned) if planned is not None else [len(runs), len(runs)]
            biases = [_number(r.results.get("final_bias")) for r in runs]
            row["final_bias_mean"] = float(np.nanmean(biases)) if np.isfinite(biases).any() else float("nan")
            # runs stored before the twin-critic diagnostics have one critic's bias only: that is their minimum's
            lowest = [_number(r.results.get("final_min_critics_bias", r.results.get("final_bias"))) for r in runs]
            row["final_min_bias_mean"] = float(np.nanmean(lowest)) if np.isfinite(lowest).any() else float("nan")
            finite = np.asarray([b for b in biases if math.isfinite(b)], dtype=float).reshape(-1, 1)
            row["final_bias"] = (
                interval(finite, metrics.aggregate_mean, reps, seed) if len(finite) else (float("nan"),) * 3
            )
            row["final_score"] = {
                "last_k": last_k,
                "key": score_key,
                "iqm": interval(final_scores(runs, last_k, score_key), metrics.aggregate_iqm, reps, seed),
                "mean": interval(final_scores(runs, last_k, score_key), metrics.aggregate_mean, reps, seed),
            }
            if success_at is not None:
                row["success"] = success_row(runs, success_at[0], success_at[1], last_k, score_key)
            row["entries"] = sorted({r.source for r in runs if r.source})
            table[method] = row
        improvement: dict[str, dict[str, tuple[float, float, float]]] = {}
        for x in names:
            for y in names:
                if x == y:
                    continue
                # the probability of improvement of rliable (one task), resampled in one vectorised call: rliable's
                # own interval loops in Python, seconds a pair (verdicts.probability_of_improvement)
                sx, sy = metric_scores(by_method[x], "final_return"), metric_scores(by_method[y], "final_return")
                improvement.setdefault(x, {})[y] = probability_of_improvement_interval(
                    sx.ravel(), sy.ravel(), reps, seed
                )
        margin = margin_of(env_id, margins) if score_key == "mean_return" else SUCCESS_MARGIN
        verdicts = env_verdicts(by_method, names, success_at, margin, last_k, score_key, reps, seed)
        summary[env_id] = {
            "methods": names,
            "table": table,
            "probability_of_improvement": improvement,
            "score": score_key,
            "margin": margin,
            "verdicts": verdicts,
        }
    everything = [v for part in summary.values() for v in part["verdicts"]]
    # the family is every verdict of the report; only a better/worse verdict can survive it (its test rejected)
    for verdict, rejected in zip(everything, holm([v["p_value"] for v in everything])):
        verdict["holm"] = rejected and verdict["word"] in ("better", "worse")
    return summary


#: The names of the two success questions: the final score at or above the threshold; any evaluation at or above it
SOLVED, REACHED = "solved at the end", "reached the threshold"


def success_threshold_of(
    env_id: str, score_key: str, thresholds: Mapping[str, float] | None = None
) -> tuple[float, str] | None:
    """:return: the score at or above which a run counts as solving the env, and its source (None: no threshold)"""
    if score_key == "success_rate":
        return success_rate_threshold_of(env_id, thresholds)
    return threshold_of(env_id, thresholds)


def final_scores(runs: Sequence[RunRecord], last_k: int, key: str = "mean_return") -> np.ndarray:
    """:return: the runs' final scores (:func:`~sb3_ddpg_ext.compare.verdicts.final_score`) as a (runs, 1) matrix,
    in seed order"""
    ordered = sorted(runs, key=lambda r: r.seed)
    return np.asarray([final_score(r.evaluations, last_k, key) for r in ordered], dtype=float).reshape(-1, 1)


def _reached(run: RunRecord, threshold: float, key: str) -> tuple[float, float] | None:
    """The env steps and training seconds to the first evaluation whose ``key`` is at or above ``threshold``"""
    if key == "mean_return":
        return time_to_threshold(run.evaluations, threshold)
    renamed = [{**e, "mean_return": e[key]} for e in run.evaluations]
    return time_to_threshold(renamed, threshold)


def success_row(
    runs: Sequence[RunRecord], threshold: float, source: str, last_k: int, key: str = "mean_return"
) -> dict[str, Any]:
    """
    :return: the success cells of one method on one env: ``final`` (runs whose final score is at or above the
        threshold) and ``ever`` (runs with an evaluation at or above it), each as ``[k, n, rate, low, high]`` (Wilson
        95%), the threshold and its source, and the seeds that ended solved
    """
    scores = {r.seed: final_score(r.evaluations, last_k, key) for r in runs}
    final = sorted(seed for seed, value in scores.items() if math.isfinite(value) and value >= threshold)
    ever = sum(_reached(r, threshold, key) is not None for r in runs)
    n = len(runs)
    return {
        "threshold": threshold,
        "source": source,
        "final": [len(final), n, *wilson(len(final), n)],
        "ever": [ever, n, *wilson(ever, n)],
        "solved_seeds": final,
    }


def env_verdicts(
    by_method: Mapping[str, Sequence[RunRecord]],
    names: Sequence[str],
    success_at: tuple[float, str] | None,
    margin: float | None,
    last_k: int,
    key: str = "mean_return",
    reps: int = DEFAULT_REPS,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """
    :return: for every pair of methods (in the order of ``names``, the first of the pair first), the verdicts of
        :mod:`sb3_ddpg_ext.compare.verdicts`: success (with a threshold), final score, area under the curve, and
        with a threshold that some run reached, the env steps and training seconds to it (a run that never reached
        it counts as its whole budget)
    """
    # each method's per-run values once, then every pair reads them
    scores, aucs, rows, steps, seconds, reached_any = {}, {}, {}, {}, {}, {}
    for method in names:
        runs = by_method[method]
        scores[method] = {r.seed: final_score(r.evaluations, last_k, key) for r in runs}
        aucs[method] = {r.seed: r.auc for r in runs}
        if success_at is not None:
            rows[method] = success_row(runs, success_at[0], success_at[1], last_k, key)
            reached = {r.seed: _reached(r, success_at[0], key) for r in runs}
            # a run that never reached the threshold counts as its whole budget (a lower bound)
            budget = {r.seed: (float(r.results.get("n_timesteps") or math.nan), _number(r.results.get("train_time")))
                      for r in runs}  # fmt: skip
            steps[method] = {seed: (reached[seed] or budget[seed])[0] for seed in reached}
            seconds[method] = {seed: (reached[seed] or budget[seed])[1] for seed in reached}
            reached_any[method] = any(reached.values())
    out: list[dict[str, Any]] = []
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            found: list[Verdict] = []
            if success_at is not None:
                for which, metric in (("final", SOLVED), ("ever", REACHED)):
                    sa, sb = rows[a][which], rows[b][which]
                    found.append(compare_success(a, b, sa[0], sa[1], sb[0], sb[1], SUCCESS_MARGIN, metric))
            found.append(
                compare_continuous("final score", a, b, scores[a], scores[b], margin=margin, reps=reps, seed=seed)
            )
            if key == "mean_return":
                found.append(
                    compare_continuous(
                        "area under the curve", a, b, aucs[a], aucs[b], margin=margin, reps=reps, seed=seed
                    )
                )
            if success_at is not None and (reached_any[a] or reached_any[b]):
                found.append(
                    compare_continuous(
                        "env steps to the threshold", a, b, steps[a], steps[b], False, reps=reps, seed=seed
                    )
                )
                found.append(
                    compare_continuous(
                        "training seconds to the threshold", a, b, seconds[a], seconds[b], False, reps=reps, seed=seed
                    )
                )
            out += [verdict.as_dict() for verdict in found]
    return out


def _code(text: str) -> str:
    """A stored text as a Markdown code span: no backquote or line break can close it (the study may be shared)."""
    return "`" + " ".join(str(text).replace("`", "'").split())[:MAX_CODE_SPAN] + "`"


#: The longest stored text a report line quotes
MAX_CODE_SPAN = 300


def entry_lines(part: Mapping[str, Any]) -> list[str]:
    """:return: where each method's entry came from, as the cells recorded it (a ``zoo-*`` method on a Fetch ``-v4``
    id names the Zoo's ``-v1`` entry it was mapped to, :data:`sb3_ddpg_ext.compare.methods.ZOO_ENV_IDS`)"""
    rows = [(method, part["table"][method].get("entries", [])) for method in part["methods"]]
    if not any(entries for _, entries in rows):
        return []
    lines = ["Entries (each cell's hyperparameters, as stored with it):", ""]
    for method, entries in rows:
        lines += [f"- {method}: " + "; ".join(_code(entry) for entry in entries)] if entries else []
    return [*lines, ""]


def markdown(summary: Mapping[str, Any], reps: int, seed: int) -> str:
    """:return: the report's Markdown: one table per env, then its probabilities of improvement"""
    lines = [
        "# Comparison",
        "",
        f"IQM and mean across seeds, each with its 95% stratified-bootstrap CI ({reps} replications, seed {seed}; "
        "rliable). Final return: last deterministic evaluation; area under the curve: evaluation return averaged "
        "over training; env steps/s: training only.",
        "",
    ]
    for env_id, part in summary.items():
        lines += [f"## {env_id}", ""]
        first: Mapping[str, Any] = next(iter(part["table"].values()), {})
        if "threshold" in first:
            lines += [
                f"Time to the threshold {first['threshold']['threshold']:g} ({first['threshold']['source']}): "
                "env steps and training seconds to the first evaluation at or above it, IQM [95% CI] over the runs "
                "that reached it (reached: runs that did / runs). Cells: runs completed / planned.",
                "",
            ]
        header = ["method", "runs"]
        for _, title in METRICS:
            header += [f"{title} IQM", f"{title} mean"]
        header += ["final Q bias (mean)", "final bias of min Q (mean)"]
        rows = [part["table"][m] for m in part["methods"]]
        threshold = next((r["threshold"] for r in rows if "threshold" in r), None)
        if threshold is not None:
            header += [
                f"steps to {threshold['threshold']:g} IQM",
                f"train s to {threshold['threshold']:g} IQM",
                "reached",
            ]
        header.append("cells")
        lines.append("| " + " | ".join(header) + " |")
        lines.append("|" + "|".join(["---"] * 2 + ["---:"] * (len(header) - 2)) + "|")
        for method in part["methods"]:
            row = part["table"][method]
            cells = [method, str(row["runs"])]
            for metric, _ in METRICS:
                cells += [fmt_interval(*row[metric]["iqm"]), fmt_interval(*row[metric]["mean"])]
            cells += [_fmt(row["final_bias_mean"]), _fmt(row.get("final_min_bias_mean", math.nan))]
            if threshold is not None:
                t = row.get("threshold")
                cells += [fmt_interval(*t["steps"]), fmt_interval(*t["seconds"]), f"{t['reached']}/{t['runs']}"]
            cells.append(f"{row['cells'][0]}/{row['cells'][1]}")
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
        lines += entry_lines(part)
        lines += success_lines(part)
        lines += verdict_lines(part)
        names = part["methods"]
        if len(names) > 1:
            lines += [
                f"Probability of improvement of the final return, P(row > column) [95% CI], on {env_id}:",
                "",
                "| | " + " | ".join(names) + " |",
                "|---|" + "|".join(["---:"] * len(names)) + "|",
            ]
            poi = part["probability_of_improvement"]
            for x in names:
                cells = ["—" if x == y else fmt_interval(*poi[x][y]) for y in names]
                lines.append(f"| {x} | " + " | ".join(cells) + " |")
            lines.append("")
    return "\n".join(lines)


def fmt_rate(cell: Sequence[float]) -> str:
    """:return: ``k/n = rate [low, high]`` of a :func:`success_row` cell"""
    k, n, rate, low, high = cell
    return f"{int(k)}/{int(n)} = {rate:.2f} [{low:.2f}, {high:.2f}]"


def fmt_difference(verdict: Mapping[str, Any]) -> str:
    """:return: a verdict's difference and interval, "no spread over N seeds" for a degenerate one"""
    point, low, high = verdict["difference"]
    if verdict.get("degenerate"):
        return f"{_fmt(point)} (no spread over {verdict['n_pairs'] or min(verdict['n_a'], verdict['n_b'])} seeds)"
    return fmt_interval(point, low, high)


def fmt_p(p: float) -> str:
    """:return: a p-value as the tables write it"""
    if not math.isfinite(p):
        return "—"
    return f"{p:.2g}" if p >= 0.001 else "<0.001"


def success_lines(part: Mapping[str, Any]) -> list[str]:
    """:return: the Markdown table of each method's success rates on one env (none without a threshold)"""
    rows = [(m, part["table"][m]["success"]) for m in part["methods"] if "success" in part["table"][m]]
    if not rows:
        return []
    first = rows[0][1]
    what = "success rate" if part.get("score") == "success_rate" else "final score"
    lines = [
        f"Success: runs whose {what} (mean of the last {part['table'][rows[0][0]]['final_score']['last_k']} "
        f"evaluations) is at or above {first['threshold']:g} ({first['source']}), and runs that ever reached it, "
        "each with its Wilson 95% interval:",
        "",
        "| method | final score IQM | solved at the end | ever reached | seeds solved |",
        "|---|---:|---:|---:|---|",
    ]
    for method, row in rows:
        score = part["table"][method]["final_score"]["iqm"]
        seeds = ", ".join(str(s) for s in row["solved_seeds"]) or "none"
        lines.append(
            f"| {method} | {fmt_interval(*score)} | {fmt_rate(row['final'])} | {fmt_rate(row['ever'])} | {seeds} |"
        )
    return [*lines, ""]


def verdict_lines(part: Mapping[str, Any]) -> list[str]:
    """:return: the Markdown table of every pair's verdicts on one env (:mod:`sb3_ddpg_ext.compare.verdicts`)"""
    verdicts = part.get("verdicts") or []
    if not verdicts:
        return []
    margin = part.get("margin")
    lines = [
        "Verdicts (A against B; difference A - B, paired by seed where the seeds are shared; better/worse only where "
        "the 95% interval excludes 0 and the exact test rejects at 0.05; equivalent only inside the margin"
        + (f" ±{margin:g}" if margin is not None else ", none for this env")
        + "; Holm: the verdict survives Holm's correction over every verdict of the report):",
        "",
        "| A | B | question | difference [95% CI] | test | p | verdict | unpaired | Holm |",
        "|---|---|---|---:|---|---:|---|---|---|",
    ]
    for v in verdicts:
        holm_cell = (
            "—" if v.get("holm") is None or v["word"] not in ("better", "worse") else ("yes" if v["holm"] else "no")
        )
        lines.append(
            f"| {v['a']} | {v['b']} | {v['metric']} | {fmt_difference(v)} | {v['test'] or '—'} | {fmt_p(v['p_value'])} "
            f"| {v['phrase']} | {v['unpaired_word'] or '—'} | {holm_cell} |"
        )
    return [*lines, ""]


def write_report(
    study: optuna.Study,
    output_dir: "str | os.PathLike[str]",
    methods: Sequence[str] | None = None,
    reps: int = DEFAULT_REPS,
    bootstrap_seed: int = 0,
    plots: bool = True,
    thresholds: Mapping[str, float] | None = None,
    last_k: int = DEFAULT_LAST_K,
    margins: Mapping[str, float] | None = None,
) -> dict[str, Path]:
    """
    Write the report's files (see the module's documentation) from the study's completed runs.

    :param study: the study
    :param output_dir: where they go
    :param methods: the order of the methods in tables and plots (others follow, sorted)
    :param reps: bootstrap replications
    :param bootstrap_seed: the bootstrap's seed
    :param plots: also draw the PNG plots
    :param thresholds: thresholds by env replacing the defaults (:mod:`sb3_ddpg_ext.compare.thresholds`)
    :param last_k: evaluations averaged into a run's final score
    :param margins: equivalence margins by env replacing the defaults
    :return: the files written, by name
    """
    output = Path(output_dir)
    records = collect_runs(study)
    rows = []
    for record in records:
        for evaluation in record.evaluations:
            rows.append(
                {
                    **evaluation,
                    "method": record.method,
                    "env": record.env_id,
                    "seed": record.seed,
                    "trial": record.trial,
                }
            )
    files = {"evaluations": output / "evaluations.csv", "runs": output / "runs.csv", "report": output / "report.md"}
    _write_csv(files["evaluations"], EVALUATION_COLUMNS, rows)
    run_columns = (
        "method",
        "env",
        "seed",
        "trial",
        "final_return",
        "auc",
        "final_bias",
        "wall_time",
        "train_time",
        "eval_time",
        "steps_per_s",
        "n_timesteps",
        "steps_to_threshold",
        "train_s_to_threshold",
        "final_score",
        "solved",
        "final_success_rate",
    )
    run_rows = []
    score_keys = {
        env_id: score_key_of([r for runs in by_method.values() for r in runs])
        for env_id, by_method in _by_env(records).items()
    }
    for r in records:
        key = score_keys[r.env_id]  # a goal env's runs are scored by their success rate, as in the verdicts
        found = success_threshold_of(r.env_id, key, thresholds)
        reached = None if found is None else _reached(r, found[0], key)
        run_rows.append(
            {
                **r.results,
                "method": r.method,
                "env": r.env_id,
                "seed": r.seed,
                "trial": r.trial,
                "auc": r.auc,
                "steps_to_threshold": "" if reached is None else reached[0],
                "train_s_to_threshold": "" if reached is None else reached[1],
                "final_score": final_score(r.evaluations, last_k, key),
                "solved": "" if found is None else int(final_score(r.evaluations, last_k, key) >= found[0]),
            }
        )
    _write_csv(files["runs"], run_columns, run_rows)
    summary = summarise(records, methods, reps, bootstrap_seed, thresholds, cell_counts(study), last_k, margins)
    atomic_write_text(output / "summary.json", json.dumps(summary, indent=1))
    files["summary"] = output / "summary.json"
    atomic_write_text(files["report"], markdown(summary, reps, bootstrap_seed) + "\n")
    if plots and records:
        from sb3_ddpg_ext.compare.plots import plot_bias, plot_learning_curves

        files["learning_curves"] = plot_learning_curves(
            records, output / "learning_curves.png", methods, reps, bootstrap_seed
        )
        files["overestimation"] = plot_bias(records, output / "overestimation.png", methods, reps, bootstrap_seed)
    return files
