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
from sb3_ddpg_ext.compare.bootstrap import interval_estimate
from sb3_ddpg_ext.compare.grid import cell_trials
from sb3_ddpg_ext.compare.run import CellError, check_cell_attrs
from sb3_ddpg_ext.compare.thresholds import threshold_of, time_to_threshold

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
DEFAULT_REPS = 2000


@dataclass
class RunRecord:
    """One completed cell: its key fields, results and evaluations."""

    method: str
    env_id: str
    seed: int
    trial: int
    results: dict[str, Any]
    evaluations: list[dict[str, Any]]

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
    return RunRecord(cell["method"], cell["env_id"], cell["seed"], trial.number, results, evaluations)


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
    runs: Sequence[RunRecord], threshold: float, source: str, reps: int = DEFAULT_REPS, seed: int = 0
) -> dict[str, Any]:
    """
    :return: the time-to-threshold cells of one method on one env: ``threshold``, ``source``, ``reached`` (runs that
        reached it), ``runs``, and ``steps``/``seconds`` as IQM with CI over the runs that reached it (NaN: none did,
        or no wall time was recorded)
    """
    from rliable import metrics

    times = [t for t in (time_to_threshold(r.evaluations, threshold) for r in sorted(runs, key=lambda r: r.seed)) if t]
    row: dict[str, Any] = {"threshold": threshold, "source": source, "reached": len(times), "runs": len(runs)}
    nan = (float("nan"),) * 3
    steps = np.asarray([t[0] for t in times], dtype=float).reshape(-1, 1)
    seconds = np.asarray([t[1] for t in times if math.isfinite(t[1])], dtype=float).reshape(-1, 1)
    row["steps"] = interval(steps, metrics.aggregate_iqm, reps, seed) if len(steps) else nan
    row["seconds"] = interval(seconds, metrics.aggregate_iqm, reps, seed) if len(seconds) else nan
    return row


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


def _fmt(value: float) -> str:
    if not math.isfinite(value):
        return "nan"
    return f"{value:.1f}" if abs(value) >= 100 else f"{value:.2f}"


def fmt_interval(point: float, low: float, high: float) -> str:
    """:return: ``point [low, high]`` as the table writes it"""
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
) -> dict[str, Any]:
    """
    :param records: the completed runs
    :param methods: the order of the methods
    :param reps: bootstrap replications
    :param seed: the bootstrap's seed
    :param thresholds: thresholds by env replacing the defaults (:mod:`sb3_ddpg_ext.compare.thresholds`)
    :param counts: :func:`cell_counts` (the cells completed and planned, per env and method)
    :return: per env and method, each metric's IQM and mean with CIs, the time to the env's threshold and the
        cells; per env, probabilities of improvement
    """
    from rliable import metrics

    summary: dict[str, Any] = {}
    for env_id, by_method in _by_env(records).items():
        names = [m for m in (methods or sorted(by_method)) if m in by_method]
        names += [m for m in sorted(by_method) if m not in names]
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
            found = threshold_of(env_id, thresholds)
            if found is not None:
                row["threshold"] = threshold_row(runs, found[0], found[1], reps, seed)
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
            table[method] = row
        improvement: dict[str, dict[str, tuple[float, float, float]]] = {}
        for x in names:
            for y in names:
                if x == y:
                    continue
                sx, sy = metric_scores(by_method[x], "final_return"), metric_scores(by_method[y], "final_return")
                point, low, high = interval_estimate(
                    (sx, sy), lambda a, b: np.array([metrics.probability_of_improvement(a, b)]), reps, seed
                )
                improvement.setdefault(x, {})[y] = (float(point[0]), float(low[0]), float(high[0]))
        summary[env_id] = {"methods": names, "table": table, "probability_of_improvement": improvement}
    return summary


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


def write_report(
    study: optuna.Study,
    output_dir: "str | os.PathLike[str]",
    methods: Sequence[str] | None = None,
    reps: int = DEFAULT_REPS,
    bootstrap_seed: int = 0,
    plots: bool = True,
    thresholds: Mapping[str, float] | None = None,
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
    )
    run_rows = []
    for r in records:
        found = threshold_of(r.env_id, thresholds)
        reached = None if found is None else time_to_threshold(r.evaluations, found[0])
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
            }
        )
    _write_csv(files["runs"], run_columns, run_rows)
    summary = summarise(records, methods, reps, bootstrap_seed, thresholds, cell_counts(study))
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
