"""
The final check of a search: before the best entry is written as tuned, it is retrained on ``final_seeds`` seeds the
search never used (:data:`~sb3_ddpg_ext.tuning.settings.FINAL_SEED_BASE` ``+ i``; the search's seeds are ``seed ..
seed + seeds_per_trial - 1``), each its own run of the full budget evaluated once at the end with
``n_eval_episodes`` deterministic episodes, and the written entry records that held-out result: mean and IQM of
the seeds' final returns, each with its 95% stratified-bootstrap CI (rliable), not the search's best value (which
selection biases upwards).

Each seed's result is stored in the study as it finishes (user attribute ``final_check:<trial>:<seed>``), so an
interrupted check resumes with the missing seeds, and a search that is rerun after its count is made only finishes
the check. A study is a database anyone may write to, so a stored result is checked before it is used
(:func:`stored_return`): a real number, finite, or NaN for a seed that diverged (what :func:`_check_seeds`
writes). Anything else (an infinity, a string, a list) is refused with one line before anything is trained or
written, rather than reported as ``status: tuned`` with numbers nobody measured. The runs are shared out among
the ``n_jobs`` workers (run ``i`` to worker ``i % n_jobs``); a worker that fails ends the command with its error (one
line), never with an entry written as if no check had been asked for.

With ``final_candidates`` K above 1, the K best trials of the search each take the check, and the entry written is
the one with the best held-out result (fewest diverged seeds, then the higher ``trial_aggregate`` of the held-out
returns, then the search value). A search whose best trial rode on three lucky seeds then gives way to a runner-up
that holds on seeds it never saw. The chosen result is itself the best of K, so it is biased upwards, less than the
search's value is; the result says so (``candidates``, ``chosen_by``), and only a retraining on fresh seeds
(``benchmarks/experiments/check_tuned.py``) is free of selection.
"""

import math
import sys
from collections.abc import Mapping
from typing import Any

from sb3_ddpg_ext.config import ZooConfig
from sb3_ddpg_ext.tuning.settings import TuneSettings, TuningError, worker_label
from sb3_ddpg_ext.tuning.space import SearchSpace

__all__ = [
    "ATTR",
    "best_trial",
    "candidate_trials",
    "check_stored_results",
    "choose",
    "final_check",
    "held_out_result",
    "stored_return",
    "written_trial",
]

#: The study's user attribute of one held-out seed's result: ``final_check:<trial number>:<seed>``
ATTR = "final_check:{}:{}"
_PREFIX = ATTR.split("{", 1)[0]


def stored_return(study_name: str, key: str, value: Any) -> float:
    """
    A held-out seed's result as the study stores it, checked.

    :param study_name: the study (for the message)
    :param key: the attribute (``final_check:<trial>:<seed>``)
    :param value: its stored value
    :return: the return: a finite number, or NaN for a seed that diverged
    :raises TuningError: for anything else (an infinity, a string, a list, a boolean), which no final check writes
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isinf(value):
        shown = repr(value) if len(repr(value)) <= 60 else repr(value)[:57] + "..."
        raise TuningError(
            f"study {study_name!r} holds {key} = {shown}, which no final check writes (a finite return, or NaN for "
            "a seed that diverged): it was not measured by this search; use another --study-name"
        )
    return float(value)


def check_stored_results(study: Any) -> None:
    """
    Check every held-out result a study stores (:func:`stored_return`), before anything runs.

    :raises TuningError: naming the attribute and its value
    """
    for key, value in study.user_attrs.items():
        if key.startswith(_PREFIX):
            stored_return(study.study_name, key, value)


def candidate_trials(study: Any, k: "int | None" = 1) -> list[Any]:
    """
    :return: the ``k`` best complete trials by search value, best first (ties: the earlier trial first); None: all
        complete trials, ranked
    """
    complete = [t for t in study.get_trials(deepcopy=False) if t.state.name == "COMPLETE" and t.value is not None]
    return sorted(complete, key=lambda t: (-t.value, t.number))[:k]


def written_trial(ranked: list[Any], held_out: "Mapping[str, Any] | None") -> Any:
    """
    :param ranked: the complete trials, best first (:func:`candidate_trials` with ``k=None``)
    :param held_out: the final check's result (:func:`choose`), or None
    :return: the trial whose entry is written: the one the final check chose (the best, or with ``final_candidates``
        above 1 maybe a runner-up), else the best; None without a complete trial
    """
    best = ranked[0] if ranked else None
    if held_out is not None:
        best = next((t for t in ranked if t.number == held_out.get("trial")), best)
    return best


def best_trial(study: Any) -> Any:
    """:return: the best complete trial, or None"""
    ranked = candidate_trials(study, 1)
    return ranked[0] if ranked else None


def _seed_worker(
    worker: int, settings: TuneSettings, runs: list[tuple[int, int]], n_workers: int, error_dir: str
) -> None:
    """
    The target of :func:`sb3_ddpg_ext.distributed.run_workers`: this worker's share of the (trial, seed) runs (an
    error: one line and exit status 2, :func:`~sb3_ddpg_ext.tuning.workers.run_as_worker`).
    """
    from sb3_ddpg_ext.tuning.workers import run_as_worker

    run_as_worker(_seed_share, worker, settings, n_workers == 1, error_dir, runs=runs, n_workers=n_workers)


def _seed_share(settings: TuneSettings, worker: int, runs: list[tuple[int, int]], n_workers: int) -> None:
    mine = [run for i, run in enumerate(runs) if i % n_workers == worker]
    for trial_number in dict.fromkeys(number for number, _ in mine):
        _check_seeds(settings, trial_number, [seed for number, seed in mine if number == trial_number], worker)


def _check_seeds(settings: TuneSettings, trial_number: int, seeds: list[int], worker: int = 0) -> None:
    import optuna

    from sb3_ddpg_ext.distributed import open_database
    from sb3_ddpg_ext.tuning.objective import Objective

    config, space = settings.resolve()
    storage = open_database(settings.storage, settings.output_dir, settings.heartbeat_interval, settings.grace_period)
    study = optuna.load_study(study_name=settings.name, storage=storage)
    trial = next(t for t in study.get_trials(deepcopy=False) if t.number == trial_number)
    entry = config.with_overrides(space.to_overrides(trial.params, config.hyperparams))
    objective = Objective(settings, config, space, worker_label(worker))
    for seed in seeds:
        key = ATTR.format(trial_number, seed)
        if key in study.user_attrs:
            continue
        try:
            value = objective.train_seed(None, entry, seed, evaluate_every=False)
        except FloatingPointError as error:  # a held-out seed that diverges is a result: it counts as such
            print(f"final check, seed {seed}: diverged: {error}", file=sys.stderr)
            value = float("nan")
        study.set_user_attr(key, value)


def final_check(study: Any, settings: TuneSettings, config: ZooConfig, space: SearchSpace) -> "dict[str, Any] | None":
    """
    Run the missing seeds of the final check of the ``final_candidates`` best trials and return the chosen one's
    result (:func:`choose`).

    :param study: the study (its count made)
    :param settings: the search
    :param config: the entry the search started from
    :param space: the search space
    :return: :func:`held_out_result` of the chosen trial, or None (no complete trial, or ``final_seeds`` 0)
    """
    from sb3_ddpg_ext.distributed import run_workers

    ranked = candidate_trials(study, settings.final_candidates)
    if not ranked or settings.final_seeds == 0:
        return None
    attrs = study.user_attrs
    missing = [(t.number, s) for t in ranked for s in settings.held_out_seeds if ATTR.format(t.number, s) not in attrs]
    if missing:
        from sb3_ddpg_ext.tuning.workers import worker_error_dir, worker_errors

        n_workers = min(settings.n_jobs, len(missing))
        with worker_error_dir() as error_dir:
            codes = run_workers(
                n_workers,
                _seed_worker,
                num_threads=settings.num_threads,
                settings=settings,
                runs=missing,
                n_workers=n_workers,
                error_dir=error_dir,
            )
            worker_errors(error_dir, codes)  # a check that did not run is an error, not a search without one
    return choose([held_out_result(study, settings, t) for t in ranked], settings)


def choose(results: "list[dict[str, Any] | None]", settings: TuneSettings) -> "dict[str, Any] | None":
    """
    :param results: the candidates' :func:`held_out_result`, best search value first
    :param settings: the search (its ``trial_aggregate`` ranks the held-out results)
    :return: the chosen result: fewest diverged seeds, then the higher held-out aggregate, then the earlier
        candidate; with more than one candidate it also holds ``candidates`` (each one's trial, search value,
        per-seed returns, mean, IQM, diverged) and ``chosen_by``; None while a candidate's check is incomplete
    """
    if not results or any(result is None for result in results):
        return None
    checked = [result for result in results if result is not None]
    if len(checked) == 1:
        return checked[0]
    aggregate = settings.trial_aggregate
    ranked = sorted(
        range(len(checked)),
        key=lambda i: (checked[i]["diverged"], -_finite_or_low(checked[i][aggregate][0]), i),
    )
    chosen = dict(checked[ranked[0]])
    keys = ("trial", "search_value", "returns", "mean", "iqm", "diverged")
    chosen["candidates"] = [{key: result[key] for key in keys} for result in checked]
    chosen["chosen_by"] = (
        f"the held-out {aggregate} among the {len(checked)} best trials of the search (fewest diverged seeds first)"
    )
    return chosen


def _finite_or_low(value: float) -> float:
    """A held-out point for ranking: NaN (every seed diverged) ranks below any number."""
    return value if math.isfinite(value) else -math.inf


def held_out_result(study: Any, settings: TuneSettings, best: Any) -> "dict[str, Any] | None":
    """
    :return: the stored final check of a trial: ``trial``, ``seeds``, ``returns`` (per seed), ``mean`` and ``iqm``
        (each point, low, high), ``n_timesteps``, ``n_eval_episodes``, ``search_value``, ``search_seeds``; None while a
        seed is missing
    """
    import numpy as np
    from rliable import metrics

    from sb3_ddpg_ext.stats import interval

    attrs = study.user_attrs
    seeds = settings.held_out_seeds
    keys = [ATTR.format(best.number, s) for s in seeds]
    if not seeds or any(k not in attrs for k in keys):
        return None
    returns = [stored_return(study.study_name, k, attrs[k]) for k in keys]
    finite = [r for r in returns if math.isfinite(r)]
    scores = np.asarray(finite if finite else [float("nan")], dtype=float).reshape(-1, 1)
    return {
        "trial": best.number,
        "seeds": seeds,
        "returns": dict(zip([str(s) for s in seeds], returns)),
        "diverged": len(returns) - len(finite),
        "mean": interval(scores, metrics.aggregate_mean),
        "iqm": interval(scores, metrics.aggregate_iqm),
        "n_timesteps": settings.n_timesteps,
        "n_eval_episodes": settings.n_eval_episodes,
        "search_value": best.value,
        "search_seeds": settings.trial_seeds,
        "trial_aggregate": settings.trial_aggregate,
    }
