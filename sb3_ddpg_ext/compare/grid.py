"""
The grid on the distributed engine's Optuna storage (:func:`sb3_ddpg_ext.distributed.open_database`): one study, one
trial per (method, env, seed) cell.

* **Planning** (:func:`plan_grid`): each cell of the grid that has no COMPLETE, WAITING or RUNNING trial is enqueued
  as a WAITING trial whose user attributes are the cell (:class:`~sb3_ddpg_ext.compare.cell.CellSpec`: the resolved
  entry, budget and protocol). Rerunning with more seeds, methods or envs therefore enqueues only the new cells, and a
  cell whose run failed is enqueued again. The cells are enqueued in the grid's order, seed by seed
  (:func:`~sb3_ddpg_ext.compare.comparison.build_grid`), and Optuna's workers take the lowest-numbered WAITING trial,
  so a grid stopped part way holds the same seeds for every method. A cell that ran with other settings (another
  entry, budget or protocol) is an error: the study would mix two experiments.
* **Workers** (:func:`work`) run the cells through the engine's job queue (:func:`sb3_ddpg_ext.distributed.run_trial`:
  ``study.optimize(objective, n_trials=1)``, Optuna's public API only), which takes the first WAITING trial, records
  the storage's heartbeat while the cell runs and tells the result (results in the trial's user attributes, each
  evaluation as an intermediate value). Before each take Optuna fails the RUNNING trials whose worker stopped beating
  for the grace period (a SIGKILL, a lost machine) and the storage's retry callback queues a copy of their cell (same
  user attributes, its retry history). A worker takes only while a cell of its command's grid (``only``) waits, and
  waits while one runs (it may turn out stale and come back), so a rerun right after a crash finishes the grid. On an
  SQLite file the look and the take are made holding :func:`~sb3_ddpg_ext.distributed.sqlite_lock`, so the workers
  of one machine do not find the same last cell.
* **Optuna takes any WAITING trial**, not only the command's: the objective then decides. A trial of another grid (a
  command naming some of a stored grid's envs or methods, or another command on a shared database) is **put back**:
  marked ``skipped`` first (so it no longer counts for its cell), a WAITING copy queued if its cell has no other
  waiting, running or complete trial, and ended FAILED; the others' cells stay waiting, each once. (Chosen over
  claiming a chosen trial, which Optuna's public API cannot do.) A trial Optuna made because nothing was waiting any
  more is ended FAILED, ``skipped``, and is no cell.
* A trial taken for a cell that another trial has completed, or is running with a smaller number, is skipped
  (FAILED, user attribute ``skipped``): two planners racing on a shared database cannot double a run. Trials marked
  ``skipped`` count for no cell.
"""

import contextlib
import os
import sys
import time
from collections.abc import Callable, Collection, Iterable
from typing import Any

import optuna
from optuna.trial import FrozenTrial, TrialState

from sb3_ddpg_ext.compare.cell import CellError, CellSpec, run_cell
from sb3_ddpg_ext.distributed import (
    StorageError,
    TrialSkipped,
    check_study_name,
    claim_study,
    fail_stale,
    open_database,
    run_trial,
    sqlite_lock,
)
from sb3_ddpg_ext.distributed import storage_url as url_of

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
    storage = open_database(storage_url, output_dir, **kwargs)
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

    try:
        check_study_name(study_name)
        url = url_of(storage_url, output_dir)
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


def _ours(trial: FrozenTrial, only: "Collection[str] | None") -> bool:
    """:return: whether the trial is a cell of this command's grid (``only``: its cell keys; None: any trial)"""
    return only is None or trial.user_attrs.get("cell") in only


def _is_duplicate(study: optuna.Study, number: int, key: str) -> bool:
    """:return: whether another trial of the cell is COMPLETE, or RUNNING with a smaller number than ``number``"""
    for trial in cell_trials(study).get(key, []):
        if trial.number == number:
            continue
        if trial.state == TrialState.COMPLETE or (trial.state == TrialState.RUNNING and trial.number < number):
            return True
    return False


class _CellFailed(Exception):
    """A cell's run failed, or its stored cell was refused (recorded in the trial's ``error`` attribute)."""


class _CellObjective:
    """
    The objective of one taken trial (:func:`sb3_ddpg_ext.distributed.run_trial`): run its cell, or skip it (see
    the module's documentation).
    """

    def __init__(
        self,
        study: optuna.Study,
        output_dir: "str | os.PathLike[str]",
        say: Callable[[str], None],
        save_models: bool,
        only: "Collection[str] | None",
    ):
        self.study, self.output_dir, self.say, self.save_models, self.only = study, output_dir, say, save_models, only
        self.ran = False

    def __call__(self, trial: optuna.trial.Trial) -> float:
        attrs = trial.user_attrs
        key = attrs.get("cell")
        if not isinstance(key, str):  # nothing was waiting when Optuna took (another worker was first): a new trial
            trial.set_user_attr("skipped", "not a cell: nothing was waiting")
            raise TrialSkipped
        if "skipped" in attrs:  # the retry of a trial killed while it was put back
            self._put_back(trial, attrs, "the retry of a trial put back")
        if self.only is not None and key not in self.only:
            self._put_back(trial, attrs, "not this command's grid: put back")
        try:  # a shared database anyone may write to: the stored cell passes the command line's rules first
            spec = CellSpec.from_attrs(attrs)
        except CellError as error:
            self.say(f"pid {os.getpid()}: trial {trial.number} refused, nothing run or removed: {error}")
            trial.set_user_attr("error", f"refused: {error}"[:2000])
            raise _CellFailed from None
        if _is_duplicate(self.study, trial.number, spec.key):
            trial.set_user_attr("skipped", "duplicate of another trial of the cell")
            raise TrialSkipped
        self.say(f"pid {os.getpid()}: trial {trial.number}: {spec.method} on {spec.env_id}, seed {spec.seed}")

        def report(result: Any) -> None:
            trial.report(float(result["mean_return"]), int(result["step"]))

        try:
            results = run_cell(spec, self.output_dir, on_evaluation=report, save_model=self.save_models)
        except Exception as error:
            self.say(f"pid {os.getpid()}: trial {trial.number} failed: {type(error).__name__}: {error}")
            trial.set_user_attr("error", f"{type(error).__name__}: {error}"[:2000])
            raise _CellFailed from error
        for name, value in results.items():
            trial.set_user_attr(f"result_{name}", value)
        self.ran = True
        return float(results["final_return"])

    def _put_back(self, trial: optuna.trial.Trial, attrs: dict[str, Any], reason: str) -> None:
        """
        Leave a taken cell to the others: the trial is marked skipped first (it no longer counts for its cell, so a
        worker taking the copy does not skip it as a duplicate), then, if the cell has no other trial that is waiting,
        running or complete, a WAITING copy with the same user attributes and retry history is queued, and the trial
        ends FAILED. A kill between the two leaves the marked trial RUNNING: its retry carries the mark and is put
        back in turn.
        """
        trial.set_user_attr("skipped", reason)
        live = (TrialState.WAITING, TrialState.RUNNING, TrialState.COMPLETE)
        if not any(t.state in live for t in cell_trials(self.study).get(attrs["cell"], [])):
            (frozen,) = [t for t in self.study.get_trials(deepcopy=False) if t.number == trial.number]
            self.study.add_trial(
                optuna.trial.create_trial(
                    state=TrialState.WAITING,
                    user_attrs={name: value for name, value in attrs.items() if name != "skipped"},
                    system_attrs=dict(frozen.system_attrs),
                )
            )
        raise TrialSkipped


def work(
    study: optuna.Study,
    output_dir: "str | os.PathLike[str]",
    log: Callable[[str], None] | None = None,
    poll_interval: float = POLL_INTERVAL,
    max_runs: int | None = None,
    save_models: bool = False,
    only: "Collection[str] | None" = None,
    lock_url: str | None = None,
) -> int:
    """
    Run WAITING trials of the study until none of the grid is waiting or running (see the module).

    :param study: the study
    :param output_dir: the comparison's output folder (run folders go there)
    :param log: where lines go (default: stderr)
    :param poll_interval: seconds between looks when other trials run
    :param max_runs: stop after this many runs (None: no limit)
    :param save_models: keep each run's final model in its folder (:func:`~sb3_ddpg_ext.compare.cell.run_cell`)
    :param only: the cell keys of this command's grid (None: any cell)
    :param lock_url: the storage's URL: on an SQLite file, looking for a waiting cell and taking one is done holding
        :func:`~sb3_ddpg_ext.distributed.sqlite_lock`, so that the workers of one machine never find the same last
        cell and have Optuna make a new trial for the one that comes second (None: no lock)
    :return: the runs this worker completed
    """
    say = log or (lambda text: print(text, file=sys.stderr, flush=True))
    completed = 0
    while max_runs is None or completed < max_runs:
        with contextlib.ExitStack() as held:
            held.enter_context(sqlite_lock(lock_url or ""))
            fail_stale(study)
            trials = study.get_trials(deepcopy=False, states=(TrialState.WAITING, TrialState.RUNNING))
            if not any(t.state == TrialState.WAITING and _ours(t, only) for t in trials):
                held.close()
                if not any(t.state == TrialState.RUNNING and _ours(t, only) for t in trials):
                    return completed
                time.sleep(poll_interval)  # a running cell may still turn out stale and come back
                continue
            objective = _CellObjective(study, output_dir, say, save_models, only)
            told = run_trial(study, objective, catch=(_CellFailed,), on_take=held.close)
        if not told:
            say(f"pid {os.getpid()}: a trial was failed as stale before it finished: its retry runs the cell")
        elif objective.ran:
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
    try:
        lock_url = url_of(storage_url, output_dir)
    except StorageError as error:  # pragma: no cover - open_study checked the URL
        raise GridError(str(error)) from None
    work(study, output_dir, poll_interval=poll_interval, save_models=save_models, only=only, lock_url=lock_url)
