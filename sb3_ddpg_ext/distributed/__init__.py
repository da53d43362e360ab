"""
The distributed engine of tuning and comparison: Optuna's storage (:mod:`~sb3_ddpg_ext.distributed.storage`; an
embedded SQLite file by default, PostgreSQL or MySQL for many machines), the job queue on it with its heartbeats and
retries (:mod:`~sb3_ddpg_ext.distributed.queue`: a job is a trial, run through Optuna's public API) and the worker
processes that share this machine's cores (:mod:`~sb3_ddpg_ext.distributed.workers`).
"""

from sb3_ddpg_ext.distributed.queue import TrialSkipped, fail_stale, quiet_optuna, run_trial
from sb3_ddpg_ext.distributed.storage import (
    DEFAULT_STORAGE_FILE,
    GRACE_PERIOD,
    HEARTBEAT_INTERVAL,
    STUDY_KIND_ATTR,
    StorageError,
    check_study_name,
    claim_study,
    create_or_load_study,
    creation_lock,
    is_creation_race,
    is_write_failure,
    open_database,
    redacted,
    sqlite_lock,
    storage_failures,
    storage_url,
)
from sb3_ddpg_ext.distributed.workers import (
    WorkerPlan,
    available_cores,
    choose_threads,
    max_jobs,
    plan_workers,
    run_workers,
    set_worker_threads,
)

__all__ = [
    "DEFAULT_STORAGE_FILE",
    "GRACE_PERIOD",
    "HEARTBEAT_INTERVAL",
    "STUDY_KIND_ATTR",
    "StorageError",
    "TrialSkipped",
    "WorkerPlan",
    "available_cores",
    "check_study_name",
    "choose_threads",
    "claim_study",
    "create_or_load_study",
    "creation_lock",
    "fail_stale",
    "is_creation_race",
    "is_write_failure",
    "max_jobs",
    "open_database",
    "plan_workers",
    "quiet_optuna",
    "redacted",
    "run_trial",
    "run_workers",
    "set_worker_threads",
    "sqlite_lock",
    "storage_failures",
    "storage_url",
]
