"""
The job queue of tuning and comparison: a study's WAITING trials, run through Optuna's public API only.

* **A job is a trial.** Jobs are queued with ``study.enqueue_trial`` (or ``study.add_trial`` of a WAITING trial) and
  run by :func:`run_trial`, which is ``study.optimize(objective, n_trials=1)``: Optuna takes the first WAITING trial
  (or makes a new one when none waits), records the storage's heartbeat from the take until the tell, and tells the
  result.
* **A killed worker's job is retried.** Before each take, and in :func:`fail_stale` (planners, workers waiting for
  others), ``optuna.storages.fail_stale_trials`` marks FAILED the RUNNING trials whose heartbeat stopped for the
  storage's grace period (:func:`~sb3_ddpg_ext.distributed.storage.open_database`), and the storage's
  ``RetryHeartbeatStaleTrialCallback`` (``RetryFailedTrialCallback`` before Optuna 4.9) queues a copy: the same
  parameters, user attributes and retry history.
* **Two workers never take the same trial**: the take is one row update that the database serialises (PostgreSQL and
  MySQL lock the row; on SQLite every transaction is ``BEGIN IMMEDIATE``, see
  :mod:`~sb3_ddpg_ext.distributed.storage`).
* An objective that finds its trial is not to be run (not its command's, a duplicate) raises :class:`TrialSkipped`:
  the trial ends FAILED with nothing run; one that raises ``optuna.TrialPruned`` (``tune``'s pruner) ends PRUNED. A
  trial the heartbeat check failed while it ran (its worker's heartbeats stopped longer than the grace period) cannot
  be told: :func:`run_trial` returns False and its retry runs the job.
* **A tell the server dropped is told again** (:func:`_tell_again`), the value returned or the PRUNED state.

``tune``'s workers (:func:`sb3_ddpg_ext.tuning.study.work`) and ``compare``'s (:func:`sb3_ddpg_ext.compare.grid.work`)
both take their trials here; each decides before a take whether one is due (the count of a search, a waiting cell of
its grid), and its objective whether the trial taken is to run.

Optuna's own limit stays: a worker killed in the milliseconds between the take and its first heartbeat leaves a
RUNNING trial that never goes stale (Optuna counts only trials with a heartbeat).
"""

import contextlib
import warnings
from collections.abc import Callable, Iterator
from typing import Any

__all__ = ["TrialSkipped", "fail_stale", "quiet_optuna", "run_trial"]


class TrialSkipped(Exception):
    """Raised by an objective: its trial is not to be run here; it ends FAILED with nothing run."""


@contextlib.contextmanager
def quiet_optuna() -> Iterator[None]:
    """Optuna's heartbeat functions are "experimental" (a warning each call) and its failed trials log a traceback:
    the commands print one line of their own instead."""
    import optuna

    verbosity = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(max(verbosity, optuna.logging.ERROR))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            yield
    finally:
        optuna.logging.set_verbosity(verbosity)


def fail_stale(study: Any) -> None:
    """Mark FAILED the study's RUNNING trials whose worker stopped beating, and queue their retries (the storage's
    callback); nothing for a storage without a heartbeat."""
    import optuna

    with quiet_optuna():
        optuna.storages.fail_stale_trials(study)


def run_trial(
    study: Any,
    objective: Callable[[Any], float],
    catch: tuple[type[Exception], ...] = (),
    on_take: Callable[[], None] | None = None,
) -> bool:
    """
    Take the study's first WAITING trial (a new one when none waits) and run ``objective`` on it with the storage's
    heartbeat, through ``study.optimize(objective, n_trials=1)`` (see the module).

    :param study: the study, on a storage with a heartbeat (:func:`~sb3_ddpg_ext.distributed.storage.open_database`)
    :param objective: takes the ``optuna.Trial``, returns its value; raises :class:`TrialSkipped` for a trial not to
        be run, ``optuna.TrialPruned`` for one its pruner stopped (the trial ends PRUNED), or one of ``catch`` for a
        run that failed (the trial ends FAILED, the error is not raised)
    :param catch: the objective's errors that fail the trial and are not raised
    :param on_take: called once the trial is taken, before the objective (to release a lock held over the take)
    :return: whether the trial was told; False when it was failed as stale before its tell (its retry runs it)
    :raises Exception: any other error of the objective or the storage
    """
    import optuna
    from optuna.trial import TrialState

    taken: list[int] = []
    raised: list[BaseException] = []
    #: what the objective gave for the tell: its value, or None when it raised TrialPruned (the state PRUNED)
    outcome: list[float | None] = []

    def run(trial: Any) -> float:
        taken.append(trial.number)
        if on_take is not None:
            on_take()
        try:
            value = objective(trial)
        except optuna.TrialPruned as error:
            raised.append(error)
            outcome.append(None)
            raise
        except BaseException as error:
            raised.append(error)
            raise
        outcome.append(value)
        return value

    with quiet_optuna():
        try:
            study.optimize(run, n_trials=1, catch=(*catch, TrialSkipped), gc_after_trial=False, show_progress_bar=False)
        except Exception as error:
            if taken and outcome and not any(error is other for other in raised):
                return _tell_again(study, taken[0], outcome[0], error)
            if not isinstance(error, (ValueError, AssertionError, optuna.exceptions.UpdateFinishedTrialError)):
                raise
            # Optuna refuses to tell (or to write to) a trial that is already finished (a ValueError, which its
            # optimize loop turns into an AssertionError when the objective returned): only the heartbeat check
            # finishes a RUNNING trial that is not its worker's (an error of the objective itself is raised as it is)
            if taken and not any(error is other for other in raised):
                (trial,) = [t for t in study.get_trials(deepcopy=False) if t.number == taken[0]]
                if trial.state == TrialState.FAIL:
                    return False
            raise
    return True


#: Tries of :func:`_tell_again`, and the first wait between two (doubled each time)
TELL_TRIES, TELL_WAIT = 6, 0.5


def _tell_again(study: Any, number: int, value: float | None, error: Exception) -> bool:
    """
    The objective returned (or was pruned) but Optuna's tell did not land: on a busy server a deadlock or a lost
    connection during the tell (MySQL 1213, seen with four workers starting together; Optuna's own post-processing
    then masks it as an ``UnboundLocalError``). Read the trial and tell it again, with backoff, through the public
    ``study.tell``.

    :param value: the objective's value, or None for a pruned trial (told PRUNED)
    :return: True once the trial is COMPLETE or PRUNED, False when it was failed as stale (its retry runs the job)
    :raises Exception: ``error`` when the storage still cannot be written after :data:`TELL_TRIES` tries
    """
    import time

    from optuna.trial import TrialState

    for attempt in range(TELL_TRIES):
        try:
            (trial,) = [t for t in study.get_trials(deepcopy=False) if t.number == number]
            if trial.state in (TrialState.COMPLETE, TrialState.PRUNED):
                return True
            if trial.state == TrialState.FAIL:
                return False
            if value is None:
                study.tell(number, state=TrialState.PRUNED)
            else:
                study.tell(number, value)
            return True
        except Exception:  # the server is still busy: wait and look again
            time.sleep(TELL_WAIT * 2**attempt)
    raise error
