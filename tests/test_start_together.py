"""
Workers that start together on a fresh PostgreSQL or MySQL database (optuna/optuna#1092, rl-baselines3-zoo#177):
four or more clients opening a new database at the same moment all create Optuna's tables, and before the fix one
or more of them failed every time here (PostgreSQL: ``duplicate key value violates unique constraint
"pg_type_typname_nsp_index"``; MariaDB: ``Table 'studies' already exists``). Each try makes a database of its own on
the local servers (PostgreSQL 127.0.0.1:5432, user postgres; MariaDB 127.0.0.1:3306, root without a password),
starts the workers at once (after their imports, behind a barrier), checks that every worker finished and that no
trial was lost or doubled, and drops the database.

``SB3_DDPG_EXT_START_TOGETHER_TRIES`` sets the tries of each test (default 2; the issue's "done" asks for 10 in a row:
``SB3_DDPG_EXT_START_TOGETHER_TRIES=10 pytest tests/test_start_together.py -m slow``).
"""

import contextlib
import multiprocessing
import os
import shutil
import subprocess
import sys
import uuid
from pathlib import Path

import optuna
import pytest

TRIES = int(os.environ.get("SB3_DDPG_EXT_START_TOGETHER_TRIES", "2"))
WORKERS = 4
REPO = Path(__file__).resolve().parent.parent
STUDY = "together"
TINY_SPACE = """\
net_arch: {choices: [[16], [32]]}
learning_starts: {choices: [100]}
batch_size: {choices: [32, 64]}
buffer_size: {choices: [10000]}
"""
TINY_ENTRY = (
    "Pendulum-v1:\n  n_timesteps: 1000\n  policy: 'MlpPolicy'\n  learning_starts: 50\n  batch_size: 16\n"
    "  noise_type: 'normal'\n  noise_std: 0.1\n  policy_kwargs: 'dict(net_arch=[8, 8])'\n"
)

#: Each try starts four Python processes on a new database (10-40 s on 2 cores, more under load)
slow = pytest.mark.slow


# ----------------------------------------------------------------------------------------------------------------
# A new database per try
# ----------------------------------------------------------------------------------------------------------------


def _admin(kind: str):
    """:return: an autocommit connection to the server (no database of the tests')"""
    if kind == "postgresql":
        import psycopg2

        connection = psycopg2.connect(
            host="127.0.0.1", port=5432, user="postgres", dbname="postgres", connect_timeout=10
        )
        connection.autocommit = True
        return connection
    import pymysql

    return pymysql.connect(host="127.0.0.1", port=3306, user="root", password="", connect_timeout=10, autocommit=True)


@pytest.fixture(params=["postgresql", "mysql"])
def fresh_database(request):
    """A function making a new, empty database on the server and returning its URL; each is dropped afterwards."""
    kind = request.param
    binaries = ("pg_ctlcluster", "postgres") if kind == "postgresql" else ("mysqld", "mariadbd")
    try:
        _admin(kind).close()
    except Exception as error:  # the driver's OperationalError
        if not any(shutil.which(name) or Path("/usr/sbin", name).exists() for name in binaries):
            pytest.skip(f"no {kind} server on this machine ({' or '.join(binaries)}): {error}")
        pytest.fail(f"{kind} is installed but its server does not answer on 127.0.0.1 (start it): {error}")
    made = []

    def make() -> str:
        name = f"sb3_together_{uuid.uuid4().hex[:12]}"
        connection = _admin(kind)
        with contextlib.closing(connection), contextlib.closing(connection.cursor()) as cursor:
            cursor.execute(f'CREATE DATABASE "{name}"' if kind == "postgresql" else f"CREATE DATABASE `{name}`")
        made.append(name)
        if kind == "postgresql":
            return f"postgresql://postgres@127.0.0.1:5432/{name}"
        return f"mysql://root@127.0.0.1:3306/{name}"

    yield make
    for name in made:
        connection = _admin(kind)
        with contextlib.closing(connection), contextlib.closing(connection.cursor()) as cursor:
            drop = f'DROP DATABASE "{name}" WITH (FORCE)' if kind == "postgresql" else f"DROP DATABASE `{name}`"
            cursor.execute(drop)


def driver_url(url: str) -> str:
    """The URL with its driver, for Optuna directly (the commands choose it themselves)."""
    from sb3_ddpg_ext.distributed import storage_url

    return storage_url(url, ".")


# ----------------------------------------------------------------------------------------------------------------
# Which errors are the race (retried) and which a database that cannot be written: the servers' own errors
# ----------------------------------------------------------------------------------------------------------------


def server_error(url: str, *statements: str) -> Exception:
    """:return: SQLAlchemy's error of the last statement (the ones before it succeed)"""
    import sqlalchemy

    engine = sqlalchemy.create_engine(driver_url(url))
    try:
        with engine.connect().execution_options(isolation_level="AUTOCOMMIT") as connection:
            for statement in statements[:-1]:
                connection.execute(sqlalchemy.text(statement))
            try:
                connection.execute(sqlalchemy.text(statements[-1]))
            except sqlalchemy.exc.DBAPIError as error:
                return error
    finally:
        engine.dispose()
    raise AssertionError(f"{statements[-1]!r} did not fail")


def test_only_the_creation_race_is_retried_and_only_write_failures_are_named_so(fresh_database):
    from sb3_ddpg_ext.distributed import is_creation_race, is_write_failure

    url = fresh_database()
    table = "CREATE TABLE t (a INTEGER PRIMARY KEY)"
    race = [
        server_error(url, table, table),  # PostgreSQL's duplicate_table, MySQL's 1050
        server_error(url, "INSERT INTO t VALUES (1)", "INSERT INTO t VALUES (1)"),  # unique violation, 1062
    ]
    other = [
        server_error(url, "SELECT * FROM no_such_table"),
        server_error(url, "SELECT 1 +"),  # a syntax error
        server_error(url, "INSERT INTO t VALUES ('not a number')"),
    ]
    assert [is_creation_race(error) for error in race] == [True, True]
    assert [is_creation_race(error) for error in other] == [False, False, False]
    assert not any(is_write_failure(error.orig) for error in race + other)
    # what Optuna wraps is recognised through its cause
    wrapped = optuna.exceptions.StorageInternalError("a commit failed")
    wrapped.__cause__ = race[0]
    assert is_creation_race(wrapped) and not is_creation_race(RuntimeError("duplicate key value violates"))


def test_a_read_only_database_is_a_write_failure(fresh_database):
    from sb3_ddpg_ext.distributed import is_write_failure

    url = fresh_database()
    if url.startswith("postgresql"):
        error = server_error(url, "SET default_transaction_read_only = on", "CREATE TABLE t (a INTEGER)")
    else:
        error = server_error(
            url, "CREATE TABLE t (a INTEGER)", "START TRANSACTION READ ONLY", "INSERT INTO t VALUES (1)"
        )
    assert is_write_failure(error.orig)
    assert not is_write_failure(server_error(url, "SELECT * FROM no_such_table").orig)


# ----------------------------------------------------------------------------------------------------------------
# The storage-opening path, in processes behind a barrier
# ----------------------------------------------------------------------------------------------------------------


def _open_together(index: int, url: str, barrier, results, lock: bool) -> None:
    """One worker: open the storage and the study at the barrier's moment, then run one trial (ask and tell)."""
    from sb3_ddpg_ext.distributed import storage

    if not lock:  # a client that does not take the lock (plain Optuna, an older version): the retry alone carries it
        storage.creation_lock = lambda *args, **kwargs: contextlib.nullcontext()
    try:
        barrier.wait(timeout=120)
        study = storage.create_or_load_study(storage.open_database(url, "."), STUDY)
        trial = study.ask()
        study.tell(trial, float(index))
        results.put((index, "ok"))
    except BaseException as error:  # reported to the test, which fails with it
        results.put((index, f"{type(error).__name__}: {error}"))


@slow
@pytest.mark.parametrize("lock", [True, False], ids=["lock", "retry-alone"])
def test_workers_opening_a_fresh_database_together_all_succeed(fresh_database, lock):
    context = multiprocessing.get_context("spawn")
    for attempt in range(TRIES if lock else 1):
        url = fresh_database()
        barrier, results = context.Barrier(WORKERS), context.Queue()
        processes = [
            context.Process(target=_open_together, args=(index, url, barrier, results, lock))
            for index in range(WORKERS)
        ]
        for process in processes:
            process.start()
        outcomes = dict(results.get(timeout=300) for _ in processes)
        for process in processes:
            process.join(timeout=60)
        failed = {index: outcome for index, outcome in outcomes.items() if outcome != "ok"}
        assert not failed, f"try {attempt + 1}: {failed}"
        assert all(process.exitcode == 0 for process in processes)
        # one study, one trial from each worker: none lost, none doubled
        assert optuna.get_all_study_names(driver_url(url)) == [STUDY]
        trials = optuna.load_study(study_name=STUDY, storage=driver_url(url)).get_trials()
        assert sorted(t.number for t in trials) == list(range(WORKERS))
        assert sorted(t.value for t in trials) == [float(i) for i in range(WORKERS)]
        assert all(t.state.name == "COMPLETE" for t in trials)


# ----------------------------------------------------------------------------------------------------------------
# The commands themselves
# ----------------------------------------------------------------------------------------------------------------

#: A worker command: the heavy imports first, "ready", then the command as the console script runs it once the test
#: says "go" on its stdin (the barrier: the commands' own imports would otherwise spread their starts by seconds)
LAUNCH = (
    "import sys, sb3_ddpg_ext.cli, sb3_ddpg_ext.tuning, sb3_ddpg_ext.compare, stable_baselines3; "
    "print('ready', flush=True); sys.stdin.readline(); sys.exit(sb3_ddpg_ext.cli.main(sys.argv[1:]))"
)


def start_together(commands: "list[list[str]]", cwd: Path, pythonpath: "str | os.PathLike[str]" = REPO) -> list:
    """
    Start the commands, wait until each has imported the package, release them at once, and wait for them.

    :return: ``(exit status, stderr)`` of each
    """
    env = {**os.environ, "PYTHONPATH": str(pythonpath), "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    logs = [open(cwd / f"worker{index}.log", "w+") for index in range(len(commands))]
    processes = [
        subprocess.Popen(
            [sys.executable, "-c", LAUNCH, *command],
            cwd=cwd,
            env=env,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=log,
            text=True,
        )
        for command, log in zip(commands, logs)
    ]
    try:
        for process, log in zip(processes, logs):
            if process.stdout.readline().strip() != "ready":  # it failed before the barrier: show why
                process.wait(timeout=60)
                log.seek(0)
                raise AssertionError(f"a worker did not start (exit {process.returncode}): {log.read()[-1500:]}")
        for process in processes:
            process.stdin.write("go\n")
            process.stdin.flush()
        for process in processes:
            process.stdin.close()
        outcomes = []
        for process, log in zip(processes, logs):
            process.stdout.read()
            process.wait(timeout=600)
            log.seek(0)
            outcomes.append((process.returncode, log.read()))
        return outcomes
    finally:
        for process in processes:
            if process.poll() is None:
                process.kill()
        for log in logs:
            log.close()


def tune_command(url: str, space: Path, output: Path) -> list[str]:
    return [
        "tune", "--env", "Pendulum-v1", "--n-trials", str(WORKERS), "--n-timesteps", "400", "--space", str(space),
        "--eval-freq", "200", "--n-eval-episodes", "1", "--sampler", "random", "--pruner", "none", "--device", "cpu",
        "--no-progress-bar", "--seeds-per-trial", "1", "--final-seeds", "0", "--n-jobs", "1",
        "--storage", url, "--study-name", STUDY, "--output", str(output),
    ]  # fmt: skip


@slow
def test_tune_commands_started_together_on_a_fresh_database_make_the_count(tmp_path, fresh_database):
    space = tmp_path / "space.yml"
    space.write_text(TINY_SPACE)
    for attempt in range(TRIES):
        url, folder = fresh_database(), tmp_path / f"try{attempt}"
        folder.mkdir()
        outputs = [folder / f"out{index}" for index in range(WORKERS)]
        outcomes = start_together([tune_command(url, space, output) for output in outputs], folder)
        for index, (code, err) in enumerate(outcomes):
            assert code == 0, f"try {attempt + 1}, command {index}: exit {code}: {err[-1500:]}"
        trials = optuna.load_study(study_name=STUDY, storage=driver_url(url)).get_trials()
        # exactly the count: none lost, none run past it; the only failures are trials not run past the count
        assert sum(t.state.name == "COMPLETE" for t in trials) == WORKERS
        others = [t for t in trials if t.state.name != "COMPLETE"]
        assert all(t.state.name == "FAIL" and t.user_attrs["fail_reason"].startswith("not run") for t in others)
        # every command wrote the same best entry, from the same study
        best = {(output / "best_hyperparams.yml").read_text() for output in outputs}
        assert len(best) == 1


def compare_command(url: str, entry: Path, output: Path) -> list[str]:
    return [
        "compare", "--env", "Pendulum-v1", "--presets", "ddpg-ext", "--hyperparams", str(entry),
        "--override", "buffer_size=2000", "--seeds", str(WORKERS), "--n-timesteps", "200", "--eval-freq", "100",
        "--n-eval-episodes", "1", "--bootstrap-reps", "100", "--no-progress", "--n-jobs", "1",
        "--storage", url, "--study-name", STUDY, "--output", str(output),
    ]  # fmt: skip


@slow
def test_compare_commands_started_together_on_a_fresh_database_run_each_cell_once(tmp_path, fresh_database):
    from sb3_ddpg_ext.compare.grid import cell_trials

    entry = tmp_path / "tiny.yml"
    entry.write_text(TINY_ENTRY)
    for attempt in range(TRIES):
        url, folder = fresh_database(), tmp_path / f"try{attempt}"
        folder.mkdir()
        outputs = [folder / f"out{index}" for index in range(WORKERS)]
        outcomes = start_together([compare_command(url, entry, output) for output in outputs], folder)
        for index, (code, err) in enumerate(outcomes):
            assert code == 0, f"try {attempt + 1}, command {index}: exit {code}: {err[-1500:]}"
        study = optuna.load_study(study_name=STUDY, storage=driver_url(url))
        cells = cell_trials(study)
        assert sorted(cells) == sorted(f"ddpg-ext|Pendulum-v1|{seed}" for seed in range(WORKERS))
        for key, trials in cells.items():  # each cell ran once (a cell enqueued twice is skipped as a duplicate)
            assert [t.state.name for t in trials] == ["COMPLETE"], key
        assert all(t.state.name in ("COMPLETE", "FAIL") for t in study.get_trials())
