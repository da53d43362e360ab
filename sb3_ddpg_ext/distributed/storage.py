"""
Optuna's storage of tuning and comparison, given as a URL.

* **Storage.** No URL: an embedded SQLite file in the output folder (``study.db``), nothing to set up. Many
  machines: ``postgresql://user@host:5432/db`` or ``mysql://user@host:3306/db`` on each, one study shared through
  the server. Both are Optuna's ``RDBStorage`` with its heartbeat: a worker killed mid-trial stops beating, and
  after ``grace_period`` seconds the next worker to start a trial marks it FAILED and Optuna's
  ``RetryFailedTrialCallback`` queues its parameters again. (Optuna's journal file storage has no heartbeat, which
  is why the embedded default is SQLite rather than a journal file.)

The worker processes are :mod:`sb3_ddpg_ext.distributed.workers`.
"""

import contextlib
import os
import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

__all__ = [
    "DEFAULT_STORAGE_FILE",
    "STUDY_KIND_ATTR",
    "STUDY_NAME_PATTERN",
    "StorageError",
    "check_study_name",
    "claim_study",
    "open_storage",
    "sqlite_lock",
    "storage_url",
]

#: The embedded storage's file, in the output folder.
DEFAULT_STORAGE_FILE = "study.db"
#: Seconds between two heartbeats of a running trial, and without one after which it counts as dead.
HEARTBEAT_INTERVAL = 10
GRACE_PERIOD = 30
#: A study's name: letters, digits, ``.``, ``_``, ``-`` (not first), at most 128 characters. Names become folders
#: (``logs/tune/<name>``) and database rows (Optuna's column holds 512): no ``/``, no ``..``, nothing too long.
STUDY_NAME_PATTERN = r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}"
#: The study user attribute saying which command made the study (``"tune"``, ``"compare"``): each refuses the other's.
STUDY_KIND_ATTR = "sb3_ddpg_ext_kind"
#: Seconds to wait for a database server to answer a connection.
CONNECT_TIMEOUT = 10
_SQLITE_HEADER = b"SQLite format 3\x00"


class StorageError(RuntimeError):
    """The storage cannot be used: unreachable server, missing driver, malformed URL. The message is one line."""


#: Drivers for the URL schemes without one, tried in order (SQLAlchemy's default for ``postgresql://`` is psycopg 3,
#: which the ``tune`` extra does not install: psycopg2 is the one we test with).
_DRIVERS = {"postgresql": ("psycopg2", "psycopg"), "postgres": ("psycopg2", "psycopg"), "mysql": ("pymysql", "MySQLdb")}


def check_study_name(name: str) -> str:
    """
    :param name: a study's name
    :return: the name
    :raises StorageError: for a name outside :data:`STUDY_NAME_PATTERN` (a path, ``..``, over 128 characters)
    """
    if not isinstance(name, str) or re.fullmatch(STUDY_NAME_PATTERN, name) is None or ".." in name:
        shown = repr(name) if len(str(name)) <= 60 else f"{str(name)[:57]!r}... ({len(name)} characters)"
        raise StorageError(
            f"bad study name {shown}: use letters, digits, '.', '_' and '-' (not first, no '..'), "
            "at most 128 characters"
        )
    return name


def claim_study(study: Any, kind: str, foreign: Callable[[Any], str | None]) -> str | None:
    """
    Check which command made a study, and mark an unmarked one as ``kind``'s (:data:`STUDY_KIND_ATTR`).

    :param study: the Optuna study
    :param kind: the command opening it (``"tune"``, ``"compare"``)
    :param foreign: for an unmarked study, what makes it another's (None: nothing), checked before it is marked
    :return: why the study is not this command's (nothing was changed), or None once it is marked as ``kind``'s
    """
    made_by = study.user_attrs.get(STUDY_KIND_ATTR)
    if made_by is None:
        reason = foreign(study)
        if reason is not None:
            return reason
        try:
            study.set_user_attr(STUDY_KIND_ATTR, kind)
        except Exception:  # another machine marked it at the same moment (a unique-key race): read theirs
            made_by = study.user_attrs.get(STUDY_KIND_ATTR)
            if made_by is None:
                raise
    if made_by is not None and made_by != kind:
        return f"it was made by sb3-ddpg-ext {str(made_by)[:40]}, not {kind}"
    return None


def storage_url(url: str | None, output_dir: "str | os.PathLike[str]") -> str:
    """
    The SQLAlchemy URL of a storage.

    :param url: ``None`` (the embedded file in ``output_dir``), ``sqlite:///path``, ``postgresql://...`` or
        ``mysql://...`` (a driver is chosen among those installed when the URL names none)
    :param output_dir: the output folder (for the embedded file)
    :return: the URL
    :raises StorageError: for a scheme that is not a database, a bad port, an in-memory SQLite database (worker
        processes cannot share it), or no installed driver
    """
    if url is None:
        return f"sqlite:///{Path(output_dir).resolve() / DEFAULT_STORAGE_FILE}"
    try:
        parts = urlsplit(url)
        parts.port  # noqa: B018 (urlsplit checks the port only when asked)
    except ValueError as error:
        raise StorageError(f"bad storage URL {redacted(url)!r}: {error}") from None
    scheme = parts.scheme
    dialect, _, driver = scheme.partition("+")
    if dialect not in ("sqlite", "postgresql", "postgres", "mysql"):
        raise StorageError(
            f"unsupported storage URL {redacted(url)!r}: expected sqlite:///FILE, postgresql://USER@HOST:PORT/DB "
            "or mysql://USER@HOST:PORT/DB"
        )
    if dialect == "sqlite" and (_sqlite_path(url) in ("", ":memory:") or "mode=memory" in url):
        raise StorageError(
            f"storage URL {url!r} is an in-memory SQLite database, which the worker processes cannot share: give a "
            "file (sqlite:///FILE), or leave --storage out for OUTPUT/study.db"
        )
    if dialect == "postgres":  # SQLAlchemy knows only the long name
        url = "postgresql" + url[len("postgres") :]
        dialect = "postgresql"
    if driver or dialect == "sqlite":
        return url
    import importlib.util

    for module in _DRIVERS[dialect]:
        if importlib.util.find_spec(module) is not None:
            return f"{dialect}+{module.lower()}{url[len(scheme) :]}"
    raise StorageError(
        f"no {dialect} driver is installed for {redacted(url)!r}: pip install "
        f"{'psycopg2-binary' if dialect == 'postgresql' else 'pymysql'} (or sb3-ddpg-ext[tune])"
    )


def _sqlite_path(url: str) -> str:
    return url.partition(":///")[2].partition("?")[0] if url.startswith("sqlite") else ""


def _check_sqlite_file(url: str) -> None:
    """:raises StorageError: for an existing file that is not an SQLite database (before anything writes beside it)"""
    path = Path(_sqlite_path(url))
    if path.is_dir():
        raise StorageError(f"the SQLite file {str(path)!r} is a folder")
    if path.is_file() and path.stat().st_size > 0:
        with open(path, "rb") as file:
            header = file.read(len(_SQLITE_HEADER))
        if header != _SQLITE_HEADER:
            raise StorageError(f"{str(path)!r} is not an SQLite database: give another --storage file")


def redacted(url: str) -> str:
    """The URL without its password."""
    parts = urlsplit(url)
    if parts.password is None:
        return url
    return url.replace(f":{parts.password}@", ":***@", 1)


def _where(url: str) -> str:
    parts = urlsplit(url)
    if parts.scheme.startswith("sqlite"):
        return f"the SQLite file {parts.path.lstrip('/') or ':memory:'}"
    return f"{parts.hostname or 'localhost'}:{parts.port or 'default port'}"


def open_storage(
    url: str | None,
    output_dir: "str | os.PathLike[str]",
    heartbeat_interval: int = HEARTBEAT_INTERVAL,
    grace_period: int = GRACE_PERIOD,
    max_retry: int | None = 2,
) -> Any:
    """
    Open an Optuna storage with heartbeats and retries of killed trials.

    :param url: see :func:`storage_url`
    :param output_dir: the output folder (created; the embedded file goes there)
    :param heartbeat_interval: seconds between heartbeats of a running trial
    :param grace_period: seconds without a heartbeat after which a running trial is marked FAILED
    :param max_retry: how many times a killed trial's parameters are queued again (None: without limit)
    :return: the ``optuna.storages.RDBStorage``
    :raises StorageError: when the database cannot be reached (host and port in the message) or the URL is bad
    """
    import warnings

    import optuna
    import sqlalchemy.exc

    full_url = storage_url(url, output_dir)  # a bad URL is refused before anything is written
    engine_kwargs: dict[str, Any] = {}
    if full_url.startswith("sqlite"):
        _check_sqlite_file(full_url)
        if url is None:  # the embedded file's folder (a given URL's folder must exist)
            Path(output_dir).mkdir(parents=True, exist_ok=True)
        # Several worker processes share the file: wait for its lock instead of failing at once
        engine_kwargs["connect_args"] = {"timeout": 120}
    else:
        # A server that does not answer (a firewalled port) fails within seconds, not at the OS's TCP timeout
        engine_kwargs["pool_pre_ping"] = True
        engine_kwargs["connect_args"] = {"connect_timeout": CONNECT_TIMEOUT}
    try:
        with warnings.catch_warnings():  # the heartbeat arguments are "experimental" in Optuna 4 and 5
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            if hasattr(optuna.storages, "RetryHeartbeatStaleTrialCallback"):  # Optuna >= 4.9
                retry: dict[str, Any] = {
                    "heartbeat_stale_trial_callback": optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry)
                }
            else:  # pragma: no cover - older Optuna
                retry = {"failed_trial_callback": optuna.storages.RetryFailedTrialCallback(max_retry=max_retry)}
            # Two processes creating the same new SQLite file at once both create its tables and one fails
            # (alembic's version row, seen here): the file's lock makes them take turns
            with sqlite_lock(full_url):
                storage = optuna.storages.RDBStorage(
                    full_url,
                    engine_kwargs=engine_kwargs,
                    heartbeat_interval=heartbeat_interval,
                    grace_period=grace_period,
                    **retry,
                )
            if full_url.startswith("sqlite"):
                _serialise_sqlite_transactions(storage.engine)
            return storage
    except sqlalchemy.exc.OperationalError as error:
        reason = str(error.orig).strip().splitlines()[0] if error.orig is not None else str(error).splitlines()[0]
        raise StorageError(f"cannot reach the database at {_where(full_url)}: {reason}") from None
    except sqlalchemy.exc.DatabaseError as error:  # a file or server that is not an Optuna database
        reason = str(error.orig).strip().splitlines()[0] if error.orig is not None else str(error).splitlines()[0]
        raise StorageError(f"cannot use the database at {_where(full_url)}: {reason}") from None
    except sqlalchemy.exc.ArgumentError as error:
        raise StorageError(f"bad storage URL {redacted(url or full_url)!r}: {error}") from None
    except ImportError as error:
        raise StorageError(f"cannot open {redacted(full_url)!r}: {error}") from None


@contextlib.contextmanager
def sqlite_lock(url: str) -> Iterator[None]:
    """
    Hold an exclusive lock on ``FILE.lock`` beside an SQLite storage's file (nothing for other databases, which lock
    rows themselves): for what SQLite's own locking does not serialise, creating the file's tables and (in
    :mod:`sb3_ddpg_ext.compare`) taking a WAITING trial. An SQLite file is only shared on one machine, where a lock
    file works.

    :param url: the storage's URL
    """
    path = _sqlite_path(url)
    if not path or path == ":memory:":
        yield
        return
    import fcntl

    with open(f"{path}.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _serialise_sqlite_transactions(engine: Any) -> None:
    """
    Make every transaction on the SQLite file ``BEGIN IMMEDIATE``: Optuna takes a WAITING trial with ``SELECT ... FOR
    UPDATE``, which SQLite ignores, and its read-then-write transactions would otherwise let two worker processes
    take the same trial (seen here). PostgreSQL and MySQL lock the row themselves. (SQLAlchemy's documented recipe for
    pysqlite's transactions: the driver's own BEGIN is turned off, ours is sent instead.)
    """
    from sqlalchemy import event

    @event.listens_for(engine, "connect")
    def _no_driver_begin(dbapi_connection: Any, _record: Any) -> None:
        dbapi_connection.isolation_level = None

    @event.listens_for(engine, "begin")
    def _begin_immediate(connection: Any) -> None:
        connection.exec_driver_sql("BEGIN IMMEDIATE")

    engine.dispose()  # connections opened while Optuna set the file up get the listeners when reopened
