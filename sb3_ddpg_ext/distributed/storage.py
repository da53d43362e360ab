"""
Optuna's storage of tuning and comparison, given as a URL.

* **Storage.** No URL: an embedded SQLite file in the output folder (``study.db``), nothing to set up. Many
  machines: ``postgresql://user@host:5432/db`` or ``mysql://user@host:3306/db`` on each, one study shared through
  the server. Both are Optuna's ``RDBStorage`` with its heartbeat: a worker killed mid-trial stops beating, and
  after ``grace_period`` seconds the next worker to start a trial marks it FAILED and Optuna's
  ``RetryFailedTrialCallback`` queues its parameters again. (Optuna's journal file storage has no heartbeat, which
  is why the embedded default is SQLite rather than a journal file.)
* **First use.** Optuna creates its tables when a storage is first opened, and two clients creating them at the same
  moment collide (optuna/optuna#1092, rl-baselines3-zoo#177: PostgreSQL's ``duplicate key value violates unique
  constraint "pg_type_typname_nsp_index"``, MySQL's ``Table 'studies' already exists``; 10 tries in 10 of four
  workers started together on a new database, here). :func:`open_database` therefore creates the storage holding
  the database's own lock (:func:`creation_lock`: PostgreSQL's ``pg_advisory_lock``, MySQL's ``GET_LOCK``, a lock
  file for SQLite), so that N workers started together on a fresh database take turns; a client that does not take
  the lock (plain Optuna, another tool) can still race, so the creation errors of that race, and only those, are
  retried with backoff (:func:`is_creation_race`). :func:`create_or_load_study` does the same for the study.
* **A database that cannot be written** (a full disk under the study file, a read-only file or server): every
  statement of the storage's engine that fails so raises :class:`StorageError`, one line naming the database and
  the driver's reason (:func:`is_write_failure`), and :func:`storage_failures` finds that error where Optuna
  raised another in its place (a failed ``tell`` ends in Optuna's ``AssertionError``), so the commands exit 2 with
  that line instead of the tracebacks of every layer.

The worker processes are :mod:`sb3_ddpg_ext.distributed.workers`.
"""

import contextlib
import hashlib
import os
import random
import re
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Literal
from urllib.parse import urlsplit

__all__ = [
    "DEFAULT_STORAGE_FILE",
    "STUDY_KIND_ATTR",
    "STUDY_NAME_PATTERN",
    "StorageError",
    "check_study_name",
    "claim_study",
    "create_or_load_study",
    "creation_lock",
    "is_creation_race",
    "is_write_failure",
    "open_database",
    "sqlite_lock",
    "storage_failure",
    "storage_failures",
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
#: Seconds a worker waits for the database's creation lock (held by another worker creating the tables or the study,
#: which takes well under a second) before it gives up with one line
CREATION_LOCK_TIMEOUT = 120
#: Tries to create a storage or a study whose creation races a client that does not take the lock, with backoff
CREATION_TRIES = 6
#: PostgreSQL's lock key (advisory locks are per database: one key serves every database of a server)
_PG_LOCK_KEY = 0x5B3DD9E0
#: SQLSTATEs of the creation race on PostgreSQL: unique_violation (a catalogue row such as pg_type's, or Optuna's
#: version row), duplicate_table, duplicate_object (an enum type), and a deadlock or serialisation failure of it
_PG_RACE_CODES = frozenset({"23505", "42P07", "42710", "40P01", "40001"})
#: MySQL/MariaDB error numbers of that race: ER_TABLE_EXISTS_ERROR, ER_DUP_KEYNAME (an index), ER_DUP_ENTRY,
#: ER_LOCK_DEADLOCK
_MYSQL_RACE_CODES = frozenset({1050, 1061, 1062, 1213})
#: Errors of a database that cannot be written (a full disk, a read-only file or server), by driver: SQLite's
#: primary result codes SQLITE_READONLY, SQLITE_IOERR, SQLITE_FULL; PostgreSQL's SQLSTATEs disk_full,
#: read_only_sql_transaction, io_error; MySQL's ER_DISK_FULL, ER_RECORD_FILE_FULL, ER_OPEN_AS_READONLY,
#: ER_OPTION_PREVENTS_STATEMENT (``--read-only``), ER_CANT_EXECUTE_IN_READ_ONLY_TRANSACTION, ER_ERROR_ON_WRITE
_SQLITE_WRITE_CODES = frozenset({8, 10, 13})
_PG_WRITE_CODES = frozenset({"53100", "25006", "58030"})
_MYSQL_WRITE_CODES = frozenset({1021, 1114, 1036, 1290, 1792, 3})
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
        return f"the SQLite file {_sqlite_path(url) or ':memory:'}"
    return f"{parts.hostname or 'localhost'}:{parts.port or 'default port'}"


def open_database(
    url: str | None,
    output_dir: "str | os.PathLike[str]",
    heartbeat_interval: int = HEARTBEAT_INTERVAL,
    grace_period: int = GRACE_PERIOD,
    max_retry: int | None = 2,
) -> Any:
    """
    Open an Optuna storage with heartbeats and retries of killed trials; safe for N workers opening a new database
    at once (see the module's documentation).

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
    with _database_errors(full_url, url), warnings.catch_warnings():
        # the heartbeat arguments are "experimental" in Optuna 4 and 5
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        if hasattr(optuna.storages, "RetryHeartbeatStaleTrialCallback"):  # Optuna >= 4.9
            retry: dict[str, Any] = {
                "heartbeat_stale_trial_callback": optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry)
            }
        else:  # pragma: no cover - older Optuna
            retry = {"failed_trial_callback": optuna.storages.RetryFailedTrialCallback(max_retry=max_retry)}

        def create() -> Any:
            return optuna.storages.RDBStorage(
                full_url,
                engine_kwargs=engine_kwargs,
                heartbeat_interval=heartbeat_interval,
                grace_period=grace_period,
                **retry,
            )

        # Workers take turns creating the tables (Optuna's create_all, its version row, alembic's stamp)
        with creation_lock(full_url, engine_kwargs["connect_args"]):
            storage = _retry_creation_race(create)
        if full_url.startswith("sqlite"):
            _serialise_sqlite_transactions(storage.engine)
        _name_write_failures(storage.engine, full_url)
        storage.record_heartbeat = _QuietHeartbeat(storage)
        return storage


class _QuietHeartbeat:
    """
    A storage's ``record_heartbeat`` that lets a :class:`StorageError` pass: Optuna records heartbeats in a thread of
    its own, where the error would print a traceback, and the trial's next write reports the database in one line.
    (A class rather than a closure: the storage stays picklable.)
    """

    def __init__(self, storage: Any):
        self.storage = storage

    def __call__(self, trial_id: int) -> None:
        try:
            type(self.storage).record_heartbeat(self.storage, trial_id)
        except StorageError:
            pass


def create_or_load_study(storage: Any, study_name: str, direction: Literal["minimize", "maximize"] = "maximize") -> Any:
    """
    Load a study, or create it when it does not exist: N workers starting together take turns under the database's
    creation lock (:func:`creation_lock`), so one creates it and the others load it. Optuna's ``create_study(...,
    load_if_exists=True)`` turns the unique-name race with a client that does not take the lock into a load; the
    other errors of that race (a deadlock, :func:`is_creation_race`) are retried.

    :param storage: an ``RDBStorage`` (:func:`open_database`)
    :param study_name: the study
    :param direction: of a study that is created
    :return: the ``optuna.Study``
    :raises StorageError: for a database that cannot be used (one line)
    """
    import optuna

    url = str(storage.url)

    def load_or_create() -> Any:
        try:
            return optuna.load_study(study_name=study_name, storage=storage)
        except KeyError:  # no such study: create it (or load it, if another client just did)
            return optuna.create_study(study_name=study_name, storage=storage, direction=direction, load_if_exists=True)

    connect_args = getattr(storage, "engine_kwargs", {}).get("connect_args", {})
    with _database_errors(url, None), creation_lock(url, connect_args):
        return _retry_creation_race(load_or_create)


def is_creation_race(error: BaseException) -> bool:
    """
    Whether an error is the race of two clients creating the same tables, type, row or study (retried), and not
    any other database error (reported): PostgreSQL's SQLSTATEs 23505, 42P07, 42710, 40P01 and 40001, MySQL's and
    MariaDB's errors 1050, 1061, 1062 and 1213, read from the driver's exception (``orig``) that SQLAlchemy wraps,
    also where Optuna wraps that (``StorageInternalError``).

    :param error: the exception
    :return: whether it is the creation race
    """
    import sqlalchemy.exc

    seen = 0
    while error is not None and seen < 4:  # the error, or what it was raised from (Optuna wraps SQLAlchemy's)
        if isinstance(error, sqlalchemy.exc.DBAPIError):
            orig = error.orig
            args = getattr(orig, "args", ())
            if args and isinstance(args[0], int):  # PyMySQL, mysqlclient: (errno, message)
                return args[0] in _MYSQL_RACE_CODES
            code = getattr(orig, "pgcode", None) or getattr(orig, "sqlstate", None)  # psycopg2, psycopg 3
            return isinstance(code, str) and code in _PG_RACE_CODES
        error = error.__cause__  # type: ignore[assignment]
        seen += 1
    return False


def _retry_creation_race(create: Callable[[], Any]) -> Any:
    """:return: ``create()``, tried again with a random, growing wait while it fails with :func:`is_creation_race`"""
    for attempt in range(CREATION_TRIES):
        try:
            return create()
        except Exception as error:
            if attempt + 1 == CREATION_TRIES or not is_creation_race(error):
                raise
            time.sleep(random.uniform(0.05, 0.2) * 2**attempt)  # a backoff, not a secret
    raise AssertionError("unreachable")  # pragma: no cover


@contextlib.contextmanager
def _database_errors(full_url: str, url: str | None) -> Iterator[None]:
    """The database's errors as one-line :class:`StorageError` naming where (host and port, or the file)."""
    import optuna
    import sqlalchemy.exc

    try:
        yield
    except sqlalchemy.exc.DBAPIError as error:
        if is_write_failure(error.orig):
            raise StorageError(f"cannot write the database at {_where(full_url)}: {_reason(error)}") from None
        if isinstance(error, sqlalchemy.exc.OperationalError):
            raise StorageError(f"cannot reach the database at {_where(full_url)}: {_reason(error)}") from None
        raise StorageError(f"cannot use the database at {_where(full_url)}: {_reason(error)}") from None
    except sqlalchemy.exc.OperationalError as error:  # pragma: no cover - without a driver's error
        raise StorageError(f"cannot reach the database at {_where(full_url)}: {_reason(error)}") from None
    except sqlalchemy.exc.DatabaseError as error:  # a file or server that is not an Optuna database
        raise StorageError(f"cannot use the database at {_where(full_url)}: {_reason(error)}") from None
    except optuna.exceptions.StorageInternalError as error:
        cause = error.__cause__
        reason = _reason(cause) if isinstance(cause, sqlalchemy.exc.SQLAlchemyError) else str(error)
        cannot = "write" if isinstance(cause, sqlalchemy.exc.DBAPIError) and is_write_failure(cause.orig) else "use"
        raise StorageError(f"cannot {cannot} the database at {_where(full_url)}: {reason}") from None
    except sqlalchemy.exc.ArgumentError as error:
        raise StorageError(f"bad storage URL {redacted(url or full_url)!r}: {error}") from None
    except ImportError as error:
        raise StorageError(f"cannot open {redacted(full_url)!r}: {error}") from None


def is_write_failure(orig: Any) -> bool:
    """
    Whether a driver's exception says the database cannot be written: a full disk, a read-only file or server
    (SQLite's result codes 8, 10 and 13, PostgreSQL's SQLSTATEs 53100, 25006 and 58030, MySQL's errors 1021, 1114,
    1036, 1290, 1792 and 3), and not any other error.

    :param orig: the driver's exception (``DBAPIError.orig``)
    """
    code = getattr(orig, "sqlite_errorcode", None)  # sqlite3 (Python 3.11+): the extended result code
    if isinstance(code, int):
        return code & 0xFF in _SQLITE_WRITE_CODES
    args = getattr(orig, "args", ())
    if args and isinstance(args[0], int):  # PyMySQL, mysqlclient: (errno, message)
        return args[0] in _MYSQL_WRITE_CODES
    code = getattr(orig, "pgcode", None) or getattr(orig, "sqlstate", None)  # psycopg2, psycopg 3
    return isinstance(code, str) and code in _PG_WRITE_CODES


def _name_write_failures(engine: Any, url: str) -> None:
    """Make every statement of ``engine`` that fails with :func:`is_write_failure` raise a one-line StorageError."""
    from sqlalchemy import event

    where = _where(url)

    @event.listens_for(engine, "handle_error")
    def _write_failure(context: Any) -> None:  # SQLAlchemy's documented way to raise an exception of one's own
        if is_write_failure(context.original_exception):
            text = str(context.original_exception).strip()
            reason = text.splitlines()[0] if text else type(context.original_exception).__name__
            raise StorageError(f"cannot write the database at {where}: {reason}")


def storage_failure(error: BaseException) -> "StorageError | None":
    """
    :param error: an exception
    :return: the :class:`StorageError` it is, or that it was raised from or while handling (Optuna raises an
        ``AssertionError`` when its ``tell`` of a trial fails, hiding the storage's error), or None
    """
    seen: set[int] = set()
    pending: list[BaseException | None] = [error]
    while pending:
        current = pending.pop()
        if current is None or id(current) in seen or len(seen) > 20:
            continue
        seen.add(id(current))
        if isinstance(current, StorageError):
            return current
        pending += [current.__cause__, current.__context__]
    return None


@contextlib.contextmanager
def storage_failures() -> Iterator[None]:
    """Raise the :class:`StorageError` behind an error of the body (:func:`storage_failure`) in its place."""
    try:
        yield
    except StorageError:
        raise
    except Exception as error:
        failure = storage_failure(error)
        if failure is None:
            raise
        raise failure from None


def _reason(error: Any) -> str:
    """The first line of a database error's own message (the driver's, without SQLAlchemy's statement)."""
    orig = getattr(error, "orig", None)
    text = str(orig if orig is not None else error).strip()
    return text.splitlines()[0] if text else type(error).__name__


@contextlib.contextmanager
def creation_lock(url: str, connect_args: "dict[str, Any] | None" = None) -> Iterator[None]:
    """
    Hold the database's lock on creating Optuna's tables and studies, for N workers started together on a new
    database: PostgreSQL's session-level ``pg_advisory_lock`` (per database), MySQL's and MariaDB's ``GET_LOCK``
    (per server, so its name holds the database's), and for an SQLite file :func:`sqlite_lock`. The lock belongs to
    a connection of its own, outside any transaction, and goes with it: a worker killed while holding it frees it.

    :param url: the storage's SQLAlchemy URL (:func:`storage_url`)
    :param connect_args: the driver's connection arguments (the connect timeout)
    :raises StorageError: when the lock is not had within :data:`CREATION_LOCK_TIMEOUT` seconds
    """
    dialect = url.partition(":")[0].partition("+")[0]
    if dialect == "sqlite":
        with sqlite_lock(url):
            yield
        return
    if dialect not in ("postgresql", "mysql"):  # pragma: no cover - storage_url accepts no other
        yield
        return
    import sqlalchemy

    engine = sqlalchemy.create_engine(url, poolclass=sqlalchemy.pool.NullPool, connect_args=dict(connect_args or {}))
    try:
        # NullPool: closing the connection closes the session, which releases the lock (also on an error)
        with engine.connect().execution_options(isolation_level="AUTOCOMMIT") as connection:
            if dialect == "postgresql":
                locked = _pg_lock(connection)
            else:
                database = urlsplit(url).path.lstrip("/")
                name = "sb3_ddpg_ext." + hashlib.sha256(database.encode()).hexdigest()[:32]  # at most 64 characters
                query = sqlalchemy.text("SELECT GET_LOCK(:name, :timeout)")
                locked = connection.execute(query, {"name": name, "timeout": CREATION_LOCK_TIMEOUT}).scalar() == 1
            if not locked:
                raise StorageError(
                    f"the database at {_where(url)} has been locked by another worker creating its tables or study "
                    f"for over {CREATION_LOCK_TIMEOUT} s: try again, or look for a stuck process"
                )
            yield
    finally:
        engine.dispose()


def _pg_lock(connection: Any) -> bool:
    """Take PostgreSQL's advisory lock, polling (no statement waits, so no server timeout applies); :return: had"""
    import sqlalchemy

    query = sqlalchemy.text("SELECT pg_try_advisory_lock(:key)")
    deadline, wait = time.monotonic() + CREATION_LOCK_TIMEOUT, 0.02
    while not connection.execute(query, {"key": _PG_LOCK_KEY}).scalar():
        if time.monotonic() > deadline:
            return False
        time.sleep(wait)
        wait = min(0.5, wait * 1.5)
    return True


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
