"""
The study: create it or resume it (refusing one made for another search), check what it stores, and run workers on
it until it holds ``n_trials`` counted trials (:func:`sb3_ddpg_ext.tuning.settings.counts`).

Each worker loops: fail the trials whose heartbeat stopped (:func:`sb3_ddpg_ext.distributed.fail_stale`; the storage's
retry callback queues their parameters again), count, and stop once the study has ``n_trials`` counted trials; while
the counted and running trials make the count it waits (a running trial may still die and need its retry run);
otherwise it runs one trial through the job queue that ``compare`` uses too (:func:`sb3_ddpg_ext.distributed.run_trial`:
the heartbeats, queued trials taken first, a trial failed as stale before its tell left to its retry, a tell the
server dropped told again). A trial that finds the count made by the trials ahead of it is not run (see
:mod:`.objective`), so workers on many machines end with the count exactly. Re-running the same command therefore
resumes the study to the count, and a completed trial is never run again.
"""

import json
import os
import sys
import threading
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sb3_ddpg_ext.config import HyperparamsError, ZooConfig
from sb3_ddpg_ext.distributed import (
    claim_study,
    create_or_load_study,
    fail_stale,
    open_database,
    run_trial,
    run_workers,
    storage_failures,
)
from sb3_ddpg_ext.tuning.objective import Objective
from sb3_ddpg_ext.tuning.settings import SETTINGS_ATTR, TuneSettings, TuningError, counts, worker_label
from sb3_ddpg_ext.tuning.space import SearchSpace
from sb3_ddpg_ext.tuning.workers import run_as_worker, worker_error_dir, worker_errors

__all__ = ["TuneResult", "make_pruner", "make_sampler", "open_study", "tune"]

SAMPLERS = ("tpe", "random", "cmaes")
PRUNERS = ("median", "halving", "hyperband", "none")


def make_sampler(name: str, seed: int | None) -> Any:
    """:return: the Optuna sampler ``tpe``, ``random`` or ``cmaes``, seeded"""
    import optuna

    if name == "tpe":
        return optuna.samplers.TPESampler(seed=seed)
    if name == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    if name == "cmaes":
        try:
            import cmaes  # noqa: F401
        except ImportError:
            raise TuningError(
                "--sampler cmaes needs the cmaes package: pip install cmaes", file="command line"
            ) from None
        # CMA-ES samples numbers only: the categorical dimensions are sampled independently (randomly)
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    raise TuningError(f"unknown sampler {name!r}: expected one of {SAMPLERS}", file="command line")


def make_pruner(pruner: Any, settings: TuneSettings) -> Any:
    """:return: the Optuna pruner named (steps are env steps), or ``pruner`` itself when it is a pruner"""
    import optuna

    if not isinstance(pruner, str):
        return pruner
    freq = settings.evaluation_freq
    if pruner == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=settings.n_timesteps // 3)
    if pruner == "halving":
        return optuna.pruners.SuccessiveHalvingPruner(min_resource=freq, reduction_factor=3)
    if pruner == "hyperband":
        return optuna.pruners.HyperbandPruner(min_resource=freq, max_resource=settings.n_timesteps, reduction_factor=3)
    if pruner == "none":
        return optuna.pruners.NopPruner()
    raise TuningError(f"unknown pruner {pruner!r}: expected one of {PRUNERS}", file="command line")


def _where(settings: TuneSettings) -> str:
    if settings.storage is None:
        return str(Path(settings.output_dir) / "study.db")
    from sb3_ddpg_ext.distributed import redacted

    return redacted(settings.storage)


def open_study(storage: Any, settings: TuneSettings, config: ZooConfig, space: SearchSpace) -> Any:
    """
    Create the study, or load it and check that it is the same search, and check every parameter it stores.

    :return: the study
    :raises TuningError: for a study with another direction, space, env, budget, entry or seed, one not made by
        ``sb3-ddpg-ext tune``, or one holding parameters that do not pass the checks
    """
    import optuna

    record = json.loads(json.dumps(settings.record(config, space)))
    name, where = settings.name, _where(settings)
    study = create_or_load_study(storage, name, "maximize")  # N workers starting together: one creates it
    if len(study.directions) != 1 or study.directions[0] != optuna.study.StudyDirection.MAXIMIZE:
        directions = ", ".join(d.name.lower() for d in study.directions)
        raise TuningError(
            f"study {name!r} in {where} has direction {directions}; this search maximises the mean return: "
            "use another --study-name"
        )
    reason = claim_study(study, "tune", _not_a_search)
    if reason is not None:
        raise TuningError(f"study {name!r} in {where} is not a search: {reason}; use another --study-name")
    stored = study.user_attrs.get(SETTINGS_ATTR)
    if stored is None:
        if study.get_trials(deepcopy=False):
            raise TuningError(
                f"study {name!r} in {where} was not made by sb3-ddpg-ext tune (it has trials, and no record of "
                "its search): use another --study-name"
            )
        try:
            study.set_user_attr(SETTINGS_ATTR, record)
        except Exception:  # another machine wrote it at the same moment (a unique-key race): read theirs
            if study.user_attrs.get(SETTINGS_ATTR) is None:
                raise
        stored = study.user_attrs.get(SETTINGS_ATTR) or {}
    for key, value in record.items():
        if stored.get(key) != value:
            what = "search space" if key == "space" else key
            raise TuningError(
                f"study {name!r} in {where} was made for another {what} ({_short(stored.get(key))}, now "
                f"{_short(value)}): resume it with the same settings, or use another --study-name"
            )
    check_stored_trials(study, space, config, settings)
    from sb3_ddpg_ext.tuning.final_check import check_stored_results

    check_stored_results(study)
    return study


def _not_a_search(study: Any) -> str | None:
    """What makes an unmarked study another command's: comparison runs among its trials, or trials without the record
    of a search."""
    trials = study.get_trials(deepcopy=False)
    cells = [trial.number for trial in trials if "cell" in trial.user_attrs]
    if cells:
        return f"it holds comparison runs (trial {cells[0]}, made by sb3-ddpg-ext compare)"
    if trials and SETTINGS_ATTR not in study.user_attrs:
        return "it has trials, and no record of its search (not made by sb3-ddpg-ext tune)"
    return None


def _short(value: Any, limit: int = 160) -> str:
    text = json.dumps(value, sort_keys=True)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def check_stored_trials(
    study: Any, space: SearchSpace, config: ZooConfig, settings: "TuneSettings | None" = None
) -> None:
    """
    Check every parameter a study stores (its trials', and those queued for later) as a trial's would be, and what
    the written entry takes from a trial: a complete trial's value is a finite number, and the seeds a trial says it
    trained on (its ``seeds`` attribute) are the search's.

    :param settings: the search (None: the seeds are not checked)
    :raises TuningError: naming the trial and the key
    """
    import math

    for trial in study.get_trials(deepcopy=False):
        where = f"trial {trial.number} ({trial.state.name}) of study {study.study_name!r}"
        if trial.state.name == "COMPLETE" and not (
            isinstance(trial.value, (int, float)) and math.isfinite(trial.value)
        ):
            raise TuningError(
                f"{where} has the value {_short(trial.value)}, which no trial of a search returns (a finite mean "
                "return): use another --study-name"
            )
        seeds = trial.user_attrs.get("seeds")
        exact = isinstance(seeds, list) and all(type(seed) is int for seed in seeds)  # not True for 1, 0.0 for 0
        if settings is not None and seeds is not None and not (exact and seeds == settings.trial_seeds):
            raise TuningError(
                f"{where} says it trained on seeds {_short(seeds, 80)}, and this search's are "
                f"{_short(settings.trial_seeds, 80)}: it is not a trial of this search; use another --study-name"
            )
        params = {**trial.system_attrs.get("fixed_params", {}), **trial.params}
        try:
            config.with_overrides(space.to_overrides(params, config.hyperparams))
        except HyperparamsError as error:
            raise TuningError(
                f"trial {trial.number} ({trial.state.name}) of study {study.study_name!r} holds parameters that do "
                f"not pass the checks; refused before anything ran: {error}"
            ) from None


def _sampler_seed(settings: TuneSettings, worker: int, n_existing: int) -> int:
    """
    Distinct for each worker process, machine and resumed run (two commands started at once on one machine must not
    sample the same parameters), derived from ``--seed``. Which parameters a search samples is therefore not
    reproducible; what each trial's parameters give is (its run is seeded by ``--seed``).
    """
    import socket

    return zlib.crc32(f"{settings.seed}:{worker}:{socket.gethostname()}:{os.getpid()}:{n_existing}".encode())


def work(settings: TuneSettings, worker: int = 0, log: Callable[[str], None] | None = None) -> int:
    """
    One worker's loop (see the module's documentation).

    :param settings: the search
    :param worker: this worker's index on the machine
    :param log: where one-line messages go (default: stderr)
    :return: the trials this worker ran
    """
    import optuna

    log = log or (lambda text: print(text, file=sys.stderr, flush=True))
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    config, space = settings.resolve()
    storage = open_database(
        settings.storage, settings.output_dir, settings.heartbeat_interval, settings.grace_period, settings.max_retry
    )
    study = optuna.load_study(study_name=settings.name, storage=storage)
    study.sampler = make_sampler(settings.sampler, _sampler_seed(settings, worker, len(study.trials)))
    study.pruner = make_pruner(settings.pruner, settings)
    objective = Objective(settings, config, space, worker_label(worker), log)
    poll = max(0.5, min(5.0, settings.heartbeat_interval / 2))
    ran = 0
    while True:
        fail_stale(study)
        trials = study.get_trials(deepcopy=False)
        done = sum(1 for t in trials if counts(t))
        if done >= settings.n_trials:
            return ran
        running = sum(1 for t in trials if t.state == optuna.trial.TrialState.RUNNING)
        if done + running >= settings.n_trials:
            time.sleep(poll)  # the running trials make the count, unless one dies: wait and see
            continue
        told = run_trial(study, objective)
        ran += 1
        if not told:
            log(f"worker {worker}: a trial was failed as stale before its tell: its retry runs it")
        if objective.refused is not None:
            raise objective.refused


def _worker(worker: int, settings: TuneSettings, in_process: bool, error_dir: str) -> None:
    """The target of :func:`sb3_ddpg_ext.distributed.run_workers`: errors become one line and exit status 2."""
    run_as_worker(work, worker, settings, in_process, error_dir)


class _Progress(threading.Thread):
    """A progress bar over the study's counted trials with the best value, read from the storage every second."""

    def __init__(self, study: Any, n_trials: int):
        super().__init__(daemon=True)
        self.study = study
        self.n_trials = n_trials
        self.stop = threading.Event()

    def update(self, bar: Any) -> None:
        trials = self.study.get_trials(deepcopy=False)
        bar.n = min(self.n_trials, sum(1 for t in trials if counts(t)))
        complete = [t for t in trials if t.state.name == "COMPLETE" and t.value is not None]
        if complete:
            best = max(complete, key=lambda t: t.value)
            bar.set_postfix_str(f"best {best.value:.1f} (trial {best.number})", refresh=False)
        bar.refresh()

    def run(self) -> None:
        from tqdm.auto import tqdm

        with tqdm(total=self.n_trials, desc="trials", unit="trial", file=sys.stderr) as bar:
            while not self.stop.wait(1.0):
                try:
                    self.update(bar)
                except Exception:  # the bar must never stop the search
                    pass
            try:
                self.update(bar)
            except Exception:
                pass


@dataclass
class TuneResult:
    """
    What :func:`tune` found and wrote.

    :param study_name: the study
    :param n_counted: trials counted towards ``n_trials``
    :param states: trials per state (``COMPLETE``, ``PRUNED``, ``FAIL``, ...)
    :param best_value: the written trial's search value (None without a complete trial): the best trial's, or with
        ``final_candidates`` above 1 the chosen candidate's
    :param best_number: its number
    :param best_params: its parameters
    :param files: what was written (``best``, ``csv``, plots by name)
    :param messages: what was skipped, and why
    :param held_out: the final check of the best trial (:func:`sb3_ddpg_ext.tuning.final_check.held_out_result`)
    """

    study_name: str
    n_counted: int
    states: dict[str, int]
    best_value: float | None
    best_number: int | None
    best_params: dict[str, Any]
    files: dict[str, Path] = field(default_factory=dict)
    messages: list[str] = field(default_factory=list)
    held_out: "dict[str, Any] | None" = None


def tune(
    settings: TuneSettings, progress: bool = True, export: bool = True, log: Callable[[str], None] | None = None
) -> TuneResult:
    """
    Run a search: check it, open (or resume) its study, run ``n_jobs`` workers until the study holds ``n_trials``
    counted trials, and write the best entry, the CSV and the plots to ``output_dir``.

    :param settings: the search
    :param progress: show a progress bar over trials
    :param export: write the output folder's files
    :param log: where the lines about the fitted space go (default: stderr)
    :return: the result
    :raises HyperparamsError: (or its subclass :class:`TuningError`) for a bad entry, space, budget or study
    :raises StorageError: for a storage that cannot be used (host and port in the message)
    """
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    config, space = settings.resolve(log=log or (lambda text: print(text, file=sys.stderr, flush=True)))
    make_sampler(settings.sampler, 0)  # refuse a sampler that cannot be made before anything starts
    make_pruner(settings.pruner, settings)
    with storage_failures():  # a database that cannot be written: its one line, not Optuna's tracebacks
        return _tune(settings, config, space, progress, export)


def _tune(settings: TuneSettings, config: ZooConfig, space: SearchSpace, progress: bool, export: bool) -> TuneResult:
    storage = open_database(
        settings.storage, settings.output_dir, settings.heartbeat_interval, settings.grace_period, settings.max_retry
    )
    study = open_study(storage, settings, config, space)
    bar = _Progress(study, settings.n_trials) if progress else None
    if bar is not None:
        bar.start()
    try:
        with worker_error_dir() as error_dir:
            codes = run_workers(
                settings.n_jobs,
                _worker,
                num_threads=settings.num_threads,
                settings=settings,
                in_process=settings.n_jobs == 1,
                error_dir=error_dir,
            )
            worker_errors(error_dir, codes)
    finally:
        if bar is not None:
            bar.stop.set()
            bar.join()
    from sb3_ddpg_ext.tuning.final_check import final_check

    held_out = final_check(study, settings, config, space)
    return summarize(study, settings, config, space, export=export, held_out=held_out)


def summarize(
    study: Any,
    settings: TuneSettings,
    config: ZooConfig,
    space: SearchSpace,
    export: bool = True,
    held_out: "dict[str, Any] | None" = None,
) -> Any:
    """:return: the :class:`TuneResult` of a study (with its final check ``held_out``), files written when ``export``"""
    trials = study.get_trials(deepcopy=False)
    states: dict[str, int] = {}
    for trial in trials:
        states[trial.state.name] = states.get(trial.state.name, 0) + 1
    from sb3_ddpg_ext.tuning.final_check import candidate_trials, written_trial

    best = written_trial(candidate_trials(study, None), held_out)
    result = TuneResult(
        study_name=study.study_name,
        n_counted=sum(1 for t in trials if counts(t)),
        states=states,
        best_value=None if best is None else best.value,
        best_number=None if best is None else best.number,
        best_params={} if best is None else dict(best.params),
        held_out=held_out,
    )
    if export:
        from sb3_ddpg_ext.tuning.export import export_study

        result.files, result.messages = export_study(
            study, config, space, Path(settings.output_dir), settings=settings, held_out=held_out
        )
    return result
