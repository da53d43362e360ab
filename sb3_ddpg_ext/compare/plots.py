"""
PNG plots of a comparison (matplotlib, Agg backend): learning curves, IQM of the evaluation return across seeds with
its 95% stratified-bootstrap band, one panel per env (on a goal-conditioned env, whose evaluations record the success
rate of their episodes, the success rate: the score its verdicts use); and the critic's overestimation bias
(``Q - G`` along evaluation episodes, in the return's units), mean across seeds with its band, one panel per env. The
normalised bias (``/ |mean G|``) is in the CSV, not plotted: it explodes where returns are near 0 (MountainCar,
early HalfCheetah).
"""

import io
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_ddpg_ext.common.files import atomic_write_bytes
from sb3_ddpg_ext.compare.verdicts import score_key_of
from sb3_ddpg_ext.stats import interval_estimate

__all__ = ["curve_matrix", "plot_bias", "plot_learning_curves"]

#: Bootstrap replications of the bands (each step of each curve is one column of one bootstrap).
PLOT_REPS = 500


def curve_matrix(runs: Sequence[Any], field: str) -> tuple[np.ndarray, np.ndarray]:
    """
    :param runs: :class:`~sb3_ddpg_ext.compare.report.RunRecord` of one method on one env
    :param field: the evaluation's field
    :return: the steps (those of the run with the fewest evaluations) and a (runs, steps) matrix, the others' values
        interpolated there
    """
    shortest = min(runs, key=lambda r: len(r.evaluations))
    steps = np.asarray([e["step"] for e in shortest.evaluations], dtype=float)
    rows = []
    for run in runs:
        x = np.asarray([e["step"] for e in run.evaluations], dtype=float)
        y = np.asarray([float(e[field]) for e in run.evaluations], dtype=float)
        rows.append(np.interp(steps, x, y))
    return steps, np.vstack(rows)


def _band(matrix: np.ndarray, func: Callable[[np.ndarray], float], reps: int, seed: int) -> tuple[np.ndarray, ...]:
    def per_step(scores: np.ndarray) -> np.ndarray:
        return np.array([func(scores[:, j]) for j in range(scores.shape[1])])

    if matrix.shape[0] < 2:
        point = per_step(matrix)
        return point, point, point
    return interval_estimate(matrix, per_step, reps, seed)


def _panels(
    records: Sequence[Any],
    path: "str | os.PathLike[str]",
    field: "str | Callable[[Sequence[Any]], tuple[str, str]]",
    func: Callable[[np.ndarray], float],
    ylabel: str,
    title: str,
    methods: Sequence[str] | None,
    reps: int,
    seed: int,
    zero_line: bool = False,
) -> Path:
    """
    :param field: the evaluations' field to plot, or a function of an env's runs giving the field and its axis label
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = sorted({r.env_id for r in records})
    order = list(methods or [])
    order += sorted({r.method for r in records} - set(order))
    colours = {method: plt.get_cmap("tab10")(i % 10) for i, method in enumerate(order)}
    columns = min(len(envs), 2)
    rows = math.ceil(len(envs) / columns)
    figure, axes = plt.subplots(rows, columns, figsize=(5.5 * columns, 3.6 * rows), squeeze=False)
    for index, env_id in enumerate(envs):
        axis = axes[index // columns][index % columns]
        env_runs = [r for r in records if r.env_id == env_id and r.evaluations]
        name, label = (field, ylabel) if isinstance(field, str) else field(env_runs)
        for method in order:
            runs = [r for r in env_runs if r.method == method]
            if not runs:
                continue
            steps, matrix = curve_matrix(runs, name)
            if not np.isfinite(matrix).any():
                continue
            point, low, high = _band(matrix, func, min(reps, PLOT_REPS), seed)
            axis.plot(steps, point, label=f"{method} ({len(runs)})", color=colours[method], linewidth=1.6)
            axis.fill_between(steps, low, high, color=colours[method], alpha=0.2, linewidth=0)
        if zero_line:
            axis.axhline(0.0, color="grey", linewidth=0.8, linestyle="--")
        axis.set_title(env_id)
        axis.set_xlabel("env steps")
        axis.set_ylabel(label)
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7)
    for index in range(len(envs), rows * columns):
        axes[index // columns][index % columns].set_visible(False)
    figure.suptitle(title, fontsize=10)
    figure.tight_layout()
    path = Path(path)
    buffer = io.BytesIO()
    figure.savefig(buffer, dpi=80, format=path.suffix.lstrip(".") or "png")
    plt.close(figure)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def plot_learning_curves(
    records: Sequence[Any],
    path: "str | os.PathLike[str]",
    methods: Sequence[str] | None = None,
    reps: int = PLOT_REPS,
    seed: int = 0,
) -> Path:
    """:return: the PNG of the learning curves (IQM across seeds, 95% CI band; the success rate on a goal env)"""
    from rliable import metrics

    def score(runs: Sequence[Any]) -> tuple[str, str]:
        if score_key_of(runs) == "success_rate":
            return "success_rate", "success rate of the episodes (IQM)"
        return "mean_return", "evaluation return (IQM)"

    return _panels(
        records,
        path,
        score,
        lambda column: float(metrics.aggregate_iqm(column)),
        "evaluation return (IQM)",
        "Evaluation return, or success rate on a goal env: IQM across seeds, 95% CI (runs in brackets)",
        methods,
        reps,
        seed,
    )


def plot_bias(
    records: Sequence[Any],
    path: "str | os.PathLike[str]",
    methods: Sequence[str] | None = None,
    reps: int = PLOT_REPS,
    seed: int = 0,
) -> Path:
    """:return: the PNG of the overestimation bias ``Q - G`` (mean across seeds, 95% CI band)"""
    return _panels(
        records,
        path,
        "bias",
        lambda column: float(np.nanmean(column)) if np.isfinite(column).any() else float("nan"),
        "Q - G  (mean over states, mean across seeds)",
        "Critic bias Q(s, a) - discounted return on evaluation episodes: mean, 95% CI",
        methods,
        reps,
        seed,
        zero_line=True,
    )
