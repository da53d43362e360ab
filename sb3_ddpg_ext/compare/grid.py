"""
The grid on the distributed engine's Optuna storage (:func:`sb3_ddpg_ext.distributed.open_storage`): one study, one
trial per (method, env, seed) cell.

* **Planning** (:func:`plan_grid`): each cell of the grid that has no COMPLETE, WAITING or RUNNING trial is enqueued
  as a WAITING trial whose user attributes are the cell (:class:`~sb3_ddpg_ext.compare.cell.CellSpec`: the resolved
  entry, budget and protocol). Rerunning with more seeds, methods or envs therefore enqueues only the new cells, and
  a cell whose run failed is enqueued again. A cell that ran with other settings (another entry, budget or protocol)
  is an error: the study would mix two experiments.
* **Workers** (:func:`work`): take WAITING trials of their command's grid (atomically: two workers never take the
  same; a command naming some of a stored grid's envs or methods leaves the others' waiting cells alone), run them
  with a heartbeat, and tell the study the result (results in the trial's user attributes, each evaluation as an
  intermediate value). Before each take, :func:`optuna.storages.fail_stale_trials` marks FAILED the RUNNING trials
  whose worker stopped beating for the grace period (a SIGKILL, a lost machine), and the storage's retry callback
  queues their cell again. A worker with nothing to take waits while other trials run (one of them may turn out
  stale and come back), so a rerun right after a crash finishes the grid.
* A trial taken for a cell that another trial has completed, or is running with a smaller number, is skipped
  (FAILED, user attribute ``skipped``): two planners racing on a shared database cannot double a run.
"""

import os
import sys
import threading
import time
import warnings
from collections.abc import Callable, Collection, Iterable
from typing import Any

import optuna
from optuna.trial import FrozenTrial, TrialState

from sb3_ddpg_ext.compare.cell import CellError, CellSpec, run_cell
from sb3_ddpg_ext.distributed import StorageError, check_study_name, claim_study, open_storage, sqlite_lock

__all__ = [
    "CELL_STATES",
    "GridError",
    "cell_state",
    "cell_trials",
    "open_study",
    "open_study_readonly",
    "plan_grid",
    "work",
    "worker_main",
]

DEFAULT_STUDY = "compare"
#: Seconds a worker waits between two looks at the study when it has nothing to take.
POLL_INTERVAL = 2.0
CELL_STATES = ("done", "running", "waiting", "failed", "missing")
#: Attributes of a cell that say where its entry came from, recorded but not part of what the cell is: a rerun from
#: another checkout, or with the Zoo installed elsewhere, finds the same cells.
LOCATION_ATTRS = frozenset({"source"})


class GridError(ValueError):
    """The grid cannot run as asked (one line)."""


def open_study(
    storage_url: str | None,
    output_dir: "str | os.PathLike[str]",
    study_name: str = DEFAULT_STUDY,
    heartbeat_interval: int | None = None,
    grace_period: int | None = None,
) -> optuna.Study:
    """:return: the comparison's study (created if needed) on the engine's storage"""
    try:
        check_study_name(study_name)
    except StorageError as error:
        raise GridError(str(error)) from None
    kwargs = {}
    if heartbeat_interval is not None:
        kwargs["heartbeat_interval"] = heartbeat_interval
    if grace_period is not None:
        kwargs["grace_period"] = grace_period
    storage = open_storage(storage_url, output_dir, **kwargs)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(storage=storage, study_name=study_name, direction="maximize", load_if_exists=True)
    reason = claim_study(study, "compare", _not_a_comparison)
    if reason is not None:
        raise GridError(f"study {study_name!r} is not a comparison: {reason}; use another --study-name or --storage")
    return study


def open_study_readonly(
    storage_url: str | None, output_dir: "str | os.PathLike[str]", study_name: str = DEFAULT_STUDY
) -> optuna.Study:
    """
    The comparison's study for a report, opened so that nothing is written into the storage: a report of a committed
    grid leaves its ``study.db`` byte for byte as it was, and another application's database is refused, not given
    Optuna's tables.

    An SQLite file (the embedded ``OUTPUT/study.db`` or a ``sqlite:///`` URL) must exist, be SQLite and hold Optuna's
    tables; it is copied to a temporary file (with SQLite's backup API, consistent even while workers write) and the
    copy is read. A server database is opened with ``skip_table_creation``. The study must exist and be a
    comparison (it is not marked as one: that would write).

    :raises GridError: naming what is wrong (missing file, not SQLite, no Optuna tables, a schema this Optuna does
        not know, no such study, another command's study)
    """
    import sqlite3
    import tempfile

    from sb3_ddpg_ext.distributed.storage import STUDY_KIND_ATTR
    from sb3_ddpg_ext.distributed.storage import storage_url as full_storage_url

    try:
        check_study_name(study_name)
        url = full_storage_url(storage_url, output_dir)
    except StorageError as error:
        raise GridError(str(error)) from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if url.startswith("sqlite"):
        path = url.split(":///", 1)[1] if ":///" in url else ""
        if not path or not os.path.isfile(path):
            raise GridError(f"no study to report: {path or url} does not exist (run the grid first)")
        with open(path, "rb") as file:
            if file.read(16) != b"SQLite format 3\x00":
                raise GridError(f"{path} is not an SQLite database")
        tmp = tempfile.mkdtemp(prefix="sb3-ddpg-ext-report-")
        copy = os.path.join(tmp, "study.db")
        try:
            source = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
            try:
                tables = {row[0] for row in source.execute("SELECT name FROM sqlite_master WHERE type='table'")}
                if not {"studies", "trials", "version_info"} <= tables:
                    raise GridError(f"{path} is an SQLite database but not an Optuna storage (no Optuna tables)")
                target = sqlite3.connect(copy)
                with target:
                    source.backup(target)
                target.close()
            finally:
                source.close()
        except sqlite3.Error as error:
            raise GridError(f"cannot read {path}: {error}") from None
        url = f"sqlite:///{copy}"
    try:
        storage = optuna.storages.RDBStorage(url, skip_table_creation=True)
        study = optuna.load_study(storage=storage, study_name=study_name)
    except KeyError:
        raise GridError(f"the storage holds no study {study_name!r}") from None
    except RuntimeError as error:  # Optuna's schema check: a storage of another Optuna version
        raise GridError(f"cannot read the storage: {str(error).splitlines()[0]}") from None
    except Exception as error:  # sqlalchemy's errors: a server that does not answer, a broken file
        raise GridError(
            f"cannot read the storage: {type(error).__name__}: {str(error).splitlines()[0][:200]}"
        ) from None
    made_by = study.user_attrs.get(STUDY_KIND_ATTR)
    if made_by is not None and made_by != "compare":
        raise GridError(f"study {study_name!r} is not a comparison: it was made by sb3-ddpg-ext {str(made_by)[:40]}")
    reason = None if made_by is not None else _not_a_comparison(study)
    if reason is not None:
        raise GridError(f"study {study_name!r} is not a comparison: {reason}")
    return study


def _not_a_comparison(study: optuna.Study) -> str | None:
    """What makes an unmarked study another command's: tune's record, or trials that are not cells."""
    if any(key.startswith("sb3_ddpg_ext_") for key in study.user_attrs):
        return f"it holds {', '.join(sorted(study.user_attrs))} (made by sb3-ddpg-ext tune)"
    if study.directions != [optuna.study.StudyDirection.MAXIMIZE]:
        return "it does not maximise"
    others = [trial.number for trial in study.get_trials(deepcopy=False) if "cell" not in trial.user_attrs]
    if others:
        return f"it has trials that are not comparison runs ({len(others)}, the first trial {others[0]})"
    return None


def fail_stale(study: optuna.Study) -> None:
    """Mark FAILED the trials whose worker stopped beating (and queue their retries)."""
    with _claim_lock(study._storage), warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        optuna.storages.fail_stale_trials(study)


def cell_trials(study: optuna.Study) -> dict[str, list[FrozenTrial]]:
    """:return: the study's comparison trials by cell key, in trial order"""
    cells: dict[str, list[FrozenTrial]] = {}
    for trial in study.get_trials(deepcopy=False):
        key = trial.user_attrs.get("cell")
        if isinstance(key, str) and not trial.user_attrs.get("skipped"):
            cells.setdefault(key, []).append(trial)
    return cells


def cell_state(trials: Iterable[FrozenTrial]) -> str:
    """:return: the state of a cell from its trials: done, running, waiting, failed or missing"""
    states = {trial.state for trial in trials}
    for state, name in (
        (TrialState.COMPLETE, "done"),
        (TrialState.RUNNING, "running"),
        (TrialState.WAITING, "waiting"),
    ):
        if state in states:
            return name
    return "failed" if states else "missing"


def plan_grid(study: optuna.Study, cells: Iterable[CellSpec]) -> dict[str, list[str]]:
    """
    Enqueue the cells that have no COMPLETE, WAITING or RUNNING trial.

    :param study: the study
    :param cells: the grid
    :return: cell keys by what was found: ``enqueued``, ``done``, ``in_progress``
    :raises GridError: when a cell ran, or is running, with other settings
    """
    fail_stale(study)
    existing = cell_trials(study)
    plan: dict[str, list[str]] = {"enqueued": [], "done": [], "in_progress": []}
    for cell in cells:
        attrs = cell.to_attrs()
        live = [
            t
            for t in existing.get(cell.key, [])
            if t.state in (TrialState.COMPLETE, TrialState.RUNNING, TrialState.WAITING)
        ]
        for trial in live:
            # what the cell is, not where its entry was read from (a file's path differs between checkouts)
            different = [
                name
                for name, value in attrs.items()
                if name not in LOCATION_ATTRS and trial.user_attrs.get(name) != value
            ]
            if different:
                raise GridError(
                    f"the study already has {cell.method} on {cell.env_id} seed {cell.seed} (trial {trial.number}) "
                    f"with other settings ({', '.join(different)}): use another --output or --study-name"
                )
        state = cell_state(live)
        if state == "done":
            plan["done"].append(cell.key)
        elif state in ("running", "waiting"):
            plan["in_progress"].append(cell.key)
        else:
            study.enqueue_trial({}, user_attrs=attrs)
            plan["enqueued"].append(cell.key)
    return plan


def _claim_lock(storage: Any) -> Any:
    """
    Serialise taking trials on an SQLite file: Optuna's WAITING -> RUNNING check is a ``SELECT ... FOR UPDATE``,
    which SQLite ignores, so two processes could take the same trial (seen here); the engine's lock file beside the
    database closes the race on one machine (PostgreSQL and MySQL lock the row).
    """
    return sqlite_lock(str(getattr(storage, "url", "")))


def _ours(trial: FrozenTrial, only: "Collection[str] | None") -> bool:
    """:return: whether the trial is a cell of this command's grid (``only``: its cell keys; None: any cell)"""
    return only is None or trial.user_attrs.get("cell") in only


def _take_waiting(study: optuna.Study, only: "Collection[str] | None" = None) -> int | None:
    """Set a WAITING trial of the grid ``only`` RUNNING, one taker at a time; :return: its id (None: none waiting)"""
    storage: Any = study._storage  # RDBStorage (open_storage): it has the heartbeat
    with _claim_lock(storage):
        for trial in storage.get_all_trials(study._study_id, deepcopy=False, states=(TrialState.WAITING,)):
            if not _ours(trial, only):
                continue
            try:
                if storage.set_trial_state_values(trial._trial_id, state=TrialState.RUNNING):
                    storage.record_heartbeat(trial._trial_id)  # beating from the start: if it dies now, it goes stale
                    return trial._trial_id
            except optuna.exceptions.UpdateFinishedTrialError:
                continue
    return None


class _Heartbeat:
    """Record a trial's heartbeat every interval in a thread (from before the run starts until it ends)."""

    def __init__(self, storage: Any, trial_id: int):
        self._storage, self._trial_id = storage, trial_id
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, daemon=True)

    def _beat(self) -> None:
        interval = self._storage.get_heartbeat_interval()
        while True:
            try:
                self._storage.record_heartbeat(self._trial_id)
            except Exception as error:  # a busy database: try again at the next beat
                print(f"heartbeat of trial id {self._trial_id} failed: {error}", file=sys.stderr)
            if self._stop.wait(interval):
                return

    def __enter__(self) -> "_Heartbeat":
        self._storage.record_heartbeat(self._trial_id)
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        self._thread.join()


def _is_duplicate(study: optuna.Study, trial_id: int, key: str) -> bool:
    number = study._storage.get_trial_number_from_id(trial_id)
    for trial in cell_trials(study).get(key, []):
        if trial._trial_id == trial_id:
            continue
        if trial.state == TrialState.COMPLETE or (trial.state == TrialState.RUNNING and trial.number < number):
            return True
    return False


def work(
    study: optuna.Study,
    output_dir: "str | os.PathLike[str]",
    log: Callable[[str], None] | None = None,
    poll_interval: float = POLL_INTERVAL,
    max_runs: int | None = None,
    save_models: bool = False,
    only: "Collection[str] | None" = None,
) -> int:
    """
    Run WAITING trials of the study until none is waiting or running.

    :param study: the study
    :param output_dir: the comparison's output folder (run folders go there)
    :param log: where lines go (default: stderr)
    :param poll_interval: seconds between looks when other trials run
    :param max_runs: stop after this many runs (None: no limit)
    :param save_models: keep each run's final model in its folder (:func:`~sb3_ddpg_ext.compare.cell.run_cell`)
    :return: the runs this worker completed
    """
    say = log or (lambda text: print(text, file=sys.stderr, flush=True))
    storage = study._storage
    completed = 0
    while max_runs is None or completed < max_runs:
        fail_stale(study)
        trial_id = _take_waiting(study, only)
        if trial_id is None:
            running = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
            if not any(_ours(trial, only) for trial in running):
                return completed
            time.sleep(poll_interval)
            continue
        trial = optuna.trial.Trial(study, trial_id)
        attrs = storage.get_trial(trial_id).user_attrs
        try:  # a shared database anyone may write to: the stored cell passes the command line's rules first
            spec = CellSpec.from_attrs(attrs)
        except CellError as error:
            say(f"pid {os.getpid()}: trial {trial.number} refused, nothing run or removed: {error}")
            trial.set_user_attr("error", f"refused: {error}"[:2000])
            study.tell(trial, state=TrialState.FAIL)
            continue
        if _is_duplicate(study, trial_id, spec.key):
            trial.set_user_attr("skipped", "duplicate of another trial of the cell")
            study.tell(trial, state=TrialState.FAIL)
            continue
        say(f"pid {os.getpid()}: trial {trial.number}: {spec.method} on {spec.env_id}, seed {spec.seed}")
        try:
            with _Heartbeat(storage, trial_id):

                def report(result: Any, trial: optuna.trial.Trial = trial) -> None:
                    trial.report(float(result["mean_return"]), int(result["step"]))

                results = run_cell(spec, output_dir, on_evaluation=report, save_model=save_models)
        except Exception as error:
            say(f"pid {os.getpid()}: trial {trial.number} failed: {type(error).__name__}: {error}")
            trial.set_user_attr("error", f"{type(error).__name__}: {error}"[:2000])
            study.tell(trial, state=TrialState.FAIL)
            continue
        for name, value in results.items():
            trial.set_user_attr(f"result_{name}", value)
        try:
            study.tell(trial, float(results["final_return"]))
        except optuna.exceptions.UpdateFinishedTrialError:  # marked stale meanwhile: its retry runs the cell
            say(f"pid {os.getpid()}: trial {trial.number} was failed as stale before it finished")
            continue
        completed += 1
    return completed


def worker_main(
    worker: int,
    storage_url: str | None,
    output_dir: str,
    study_name: str = DEFAULT_STUDY,
    heartbeat_interval: int | None = None,
    grace_period: int | None = None,
    poll_interval: float = POLL_INTERVAL,
    save_models: bool = False,
    only: "Collection[str] | None" = None,
) -> None:
    """The target of :func:`sb3_ddpg_ext.distributed.run_workers`: open the study and :func:`work` (``only``: see
    there)."""
    study = open_study(storage_url, output_dir, study_name, heartbeat_interval, grace_period)
    work(study, output_dir, poll_interval=poll_interval, save_models=save_models, only=only)
