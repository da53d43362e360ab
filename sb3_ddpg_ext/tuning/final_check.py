"""
The final check of a search: before the best entry is written as tuned, it is retrained on ``final_seeds`` seeds the
search never used (:data:`~sb3_ddpg_ext.tuning.settings.FINAL_SEED_BASE` ``+ i``; the search's seeds are ``seed ..
seed + seeds_per_trial - 1``), each its own run of the full budget evaluated once at the end with
``n_eval_episodes`` deterministic episodes, and the written entry records that held-out result: mean and IQM of
the seeds' final returns, each with its 95% stratified-bootstrap CI (rliable), not the search's best value (which
selection biases upwards).

Each seed's result is stored in the study as it finishes (user attribute ``final_check:<trial>:<seed>``), so an
interrupted check resumes with the missing seeds, and a search that is rerun after its count is made only finishes
the check. The seeds are shared out among the ``n_jobs`` workers (seed ``i`` to worker ``i % n_jobs``).
"""

import math
import sys
from typing import Any

from sb3_ddpg_ext.config import ZooConfig
from sb3_ddpg_ext.tuning.settings import TuneSettings, worker_label
from sb3_ddpg_ext.tuning.space import SearchSpace

__all__ = ["ATTR", "best_trial", "final_check", "held_out_result"]

#: The study's user attribute of one held-out seed's result: ``final_check:<trial number>:<seed>``
ATTR = "final_check:{}:{}"


def best_trial(study: Any) -> Any:
    """:return: the best complete trial, or None"""
    complete = [t for t in study.get_trials(deepcopy=False) if t.state.name == "COMPLETE" and t.value is not None]
    return max(complete, key=lambda t: t.value) if complete else None


def _seed_worker(worker: int, settings: TuneSettings, trial_number: int, seeds: list[int], n_workers: int) -> None:
    """The target of :func:`sb3_ddpg_ext.distributed.run_workers`: this worker's share of the seeds."""
    _check_seeds(settings, trial_number, [s for i, s in enumerate(seeds) if i % n_workers == worker], worker)


def _check_seeds(settings: TuneSettings, trial_number: int, seeds: list[int], worker: int = 0) -> None:
    import optuna

    from sb3_ddpg_ext.distributed import open_storage
    from sb3_ddpg_ext.tuning.objective import Objective

    config, space = settings.resolve()
    storage = open_storage(settings.storage, settings.output_dir, settings.heartbeat_interval, settings.grace_period)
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
    Run the missing seeds of the best trial's final check and return its result.

    :param study: the study (its count made)
    :param settings: the search
    :param config: the entry the search started from
    :param space: the search space
    :return: :func:`held_out_result`, or None (no complete trial, or ``final_seeds`` 0)
    """
    from sb3_ddpg_ext.distributed import run_workers

    best = best_trial(study)
    if best is None or settings.final_seeds == 0:
        return None
    seeds = settings.held_out_seeds
    missing = [s for s in seeds if ATTR.format(best.number, s) not in study.user_attrs]
    if missing:
        n_workers = min(settings.n_jobs, len(missing))
        run_workers(
            n_workers,
            _seed_worker,
            num_threads=settings.num_threads,
            settings=settings,
            trial_number=best.number,
            seeds=missing,
            n_workers=n_workers,
        )
    return held_out_result(study, settings, best)


def held_out_result(study: Any, settings: TuneSettings, best: Any) -> "dict[str, Any] | None":
    """
    :return: the stored final check of a trial: ``trial``, ``seeds``, ``returns`` (per seed), ``mean`` and ``iqm``
        (each point, low, high), ``n_timesteps``, ``n_eval_episodes``, ``search_value``, ``search_seeds``; None while a
        seed is missing
    """
    import numpy as np
    from rliable import metrics

    from sb3_ddpg_ext.compare.report import interval

    attrs = study.user_attrs
    seeds = settings.held_out_seeds
    keys = [ATTR.format(best.number, s) for s in seeds]
    if not seeds or any(k not in attrs for k in keys):
        return None
    returns = [float(attrs[k]) for k in keys]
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
