"""
``sb3-ddpg-ext tune`` and :mod:`sb3_ddpg_ext.tuning`: the search space, tiny searches on the embedded storage,
pruning, divergence, resume after a kill, refused stored parameters, clear errors, and two workers on the real
PostgreSQL server (killed or not).
"""

import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import optuna
import pytest
import yaml

from sb3_ddpg_ext.cli import main
from sb3_ddpg_ext.config import HyperparamsError
from sb3_ddpg_ext.distributed import available_cores, max_jobs, open_database, plan_workers
from sb3_ddpg_ext.run.build import resolve_config
from sb3_ddpg_ext.tuning import TuneSettings, TuningError, counts, default_space, load_space, open_study, tune
from sb3_ddpg_ext.tuning.objective import Objective

PG_URL = "postgresql://postgres@127.0.0.1:5432/test"
PG_DRIVER_URL = "postgresql+psycopg2://postgres@127.0.0.1:5432/test"  # for Optuna directly (tune picks the driver)
TINY_SPACE = """\
net_arch: {choices: [[16], [32]]}
learning_starts: {choices: [100]}
batch_size: {choices: [32, 64]}
buffer_size: {choices: [10000]}
"""
REPO = Path(__file__).resolve().parent.parent


@pytest.fixture
def space_file(tmp_path):
    path = tmp_path / "space.yml"
    path.write_text(TINY_SPACE)
    return str(path)


def tiny(space_file, tmp_path, **changes):
    settings = dict(
        env_id="Pendulum-v1",
        n_trials=3,
        n_timesteps=400,
        space=space_file,
        output_dir=str(tmp_path / "out"),
        sampler="random",
        pruner="none",
        eval_freq=200,
        n_eval_episodes=1,
        device="cpu",
        seeds_per_trial=1,  # one seed and no final check: these tests are about the search's machinery
        final_seeds=0,
    )
    settings.update(changes)
    return TuneSettings(**settings)


def tune_args(space_file, output, *extra):
    return [
        "tune", "--env", "Pendulum-v1", "--n-trials", "3", "--n-timesteps", "400", "--space", space_file,
        "--eval-freq", "200", "--n-eval-episodes", "1", "--sampler", "random", "--pruner", "none",
        "--device", "cpu", "--no-progress-bar", "--output", str(output), "--seeds-per-trial", "1",
        "--final-seeds", "0", *extra,
    ]  # fmt: skip


def load(settings):
    storage = open_database(settings.storage, settings.output_dir)
    return optuna.load_study(study_name=settings.name, storage=storage)


# ----------------------------------------------------------------------------------------------------------------
# The search space
# ----------------------------------------------------------------------------------------------------------------


def test_default_space_has_the_ddpg_dimensions_and_the_zoo_shares_it():
    names = set(default_space().names)
    assert {
        "actor_learning_rate", "critic_learning_rate", "tau", "gamma", "batch_size", "buffer_size",
        "learning_starts", "train_freq", "gradient_steps", "net_arch", "critic_weight_decay", "noise_type",
        "noise_std", "noise_theta", "noise_schedule", "noise_floor",
    } <= names  # fmt: skip
    assert default_space()["actor_learning_rate"].log
    assert set(default_space()["noise_type"].choices) == {"normal", "ornstein-uhlenbeck"}
    trial = optuna.create_study().ask()
    from sb3_ddpg_ext import zoo

    kwargs = zoo.sample_ddpg_ext_params(trial, 1, 1, {})
    assert set(trial.params) <= names and kwargs["gradient_steps"] == kwargs["train_freq"]


def test_space_file_narrows_fixes_and_widens(tmp_path):
    config = resolve_config("Pendulum-v1")
    path = tmp_path / "space.yml"
    path.write_text(
        "actor_learning_rate: {low: 1.0e-4, high: 1.0e-3}\n"
        "gamma: {fixed: true}\n"
        "net_arch: {choices: [[32, 32]]}\n"
        "max_grad_norm: {low: 0.5, high: 10.0, log: true}\n"
        "noise_schedule: {fixed: true}\n"
    )
    space = load_space(path, config)
    assert space["actor_learning_rate"].low == 1e-4 and space["actor_learning_rate"].log  # log kept
    assert "gamma" not in space and "gamma" in space.fixed
    assert "noise_floor" not in space  # conditioned on a fixed dimension
    assert "max_grad_norm" in space and space["max_grad_norm"].kind == "float"
    # The entry's other policy_kwargs are kept when net_arch is searched (a "dict(...)" string rewritten, not run)
    merged = space.to_overrides({"net_arch": "32x32"}, {"policy_kwargs": "dict(net_arch=[64], activation_fn=nn.Tanh)"})
    assert merged["policy_kwargs"] == "dict(activation_fn=nn.Tanh, net_arch=[32, 32])"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("actor_learning_rate: {low: -1.0, high: 1.0e-3, log: false}\n", r"key 'actor_learning_rate'"),
        ("ou_theta: {low: 0.1, high: 0.3}\n", r"key 'ou_theta'.*called noise_theta"),
        ("batch_size: {low: 16.5, high: 64}\n", r"key 'batch_size'.*integer"),
        ("net_arch: {choices: [\"__import__('os')\"]}\n", r"key 'net_arch'"),
        ('policy_kwargs: {choices: ["dict(net_arch=[8])"]}\n', r"key 'policy_kwargs'.*cannot be searched"),
        ("gamma: {fixed: false}\n", r"key 'gamma'.*fixed: true"),
        ("bogus_key: {low: 1, high: 2}\n", r"key 'bogus_key'"),
    ],
)
def test_space_file_errors_name_the_key(tmp_path, text, match):
    path = tmp_path / "space.yml"
    path.write_text(text)
    with pytest.raises(HyperparamsError, match=match):
        load_space(path, resolve_config("Pendulum-v1"))


# ----------------------------------------------------------------------------------------------------------------
# Searches on the embedded storage
# ----------------------------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_tiny_search_writes_yaml_csv_plots_and_the_yaml_trains(tmp_path, space_file, capsys):
    output = tmp_path / "out"
    assert main(tune_args(space_file, output)) == 0
    printed = capsys.readouterr().out
    assert "3/3 trials counted (3 complete)" in printed
    for name in ("best_hyperparams.yml", "trials.csv", "study.db", "plotly.min.js"):
        assert (output / name).is_file(), name
    for plot in ("history", "importances", "parallel_coordinates"):
        assert (output / f"{plot}.png").stat().st_size > 1000
        assert (output / f"{plot}.html").stat().st_size > 1000
    best = yaml.safe_load((output / "best_hyperparams.yml").read_text())
    assert list(best) == ["Pendulum-v1"] and best["Pendulum-v1"]["n_timesteps"] == 400
    assert best["Pendulum-v1"]["policy_kwargs"] in ("dict(net_arch=[16])", "dict(net_arch=[32])")
    import pandas as pd

    trials = pd.read_csv(output / "trials.csv")
    assert len(trials) == 3 and set(trials["state"]) == {"COMPLETE"}
    assert {"params_actor_learning_rate", "params_net_arch", "params_noise_type"} <= set(trials.columns)
    # The best entry trains as is
    best_file = str(output / "best_hyperparams.yml")
    train = ["train", "--env", "Pendulum-v1", "--hyperparams", best_file, "--n-timesteps", "200"]
    assert main([*train, "--n-eval-episodes", "1", "--no-progress-bar", "--log-folder", str(tmp_path / "logs")]) == 0
    # ... and so does the Zoo, from the same file
    from sb3_ddpg_ext import zoo

    zoo_args = ["train", "--algo", "ddpg_ext", "--env", "Pendulum-v1", "--conf-file", best_file, "-n", "200"]
    assert zoo.main([*zoo_args, "--eval-freq", "-1", "-f", str(tmp_path / "zoo")]) == 0
    assert list((tmp_path / "zoo" / "ddpg_ext").glob("Pendulum-v1_1/Pendulum-v1.zip"))
    # Re-running the finished search runs nothing more
    assert main(tune_args(space_file, output)) == 0
    assert len(load(tiny(space_file, tmp_path)).trials) == 3


def test_an_aggressive_pruner_prunes(tmp_path, space_file):
    # Pendulum's returns are negative: a threshold of 0 prunes every trial at its first report
    result = tune(tiny(space_file, tmp_path, n_trials=2, pruner=optuna.pruners.ThresholdPruner(lower=0.0)), False)
    assert result.states == {"PRUNED": 2} and result.n_counted == 2
    assert result.best_value is None and any("best_hyperparams.yml not written" in m for m in result.messages)
    study = load(tiny(space_file, tmp_path))
    assert all(list(t.intermediate_values) == [200] for t in study.trials)  # pruned at the first evaluation


def test_a_diverging_trial_fails_with_its_reason_and_the_search_goes_on(tmp_path, space_file, monkeypatch):
    import sb3_ddpg_ext.tuning.objective as objective

    monkeypatch.setattr(objective, "evaluate", lambda run, n, **kwargs: (float("nan"), 0.0))
    result = tune(tiny(space_file, tmp_path, n_trials=2), progress=False)
    assert result.states == {"FAIL": 2} and result.n_counted == 2  # diverged trials count: they are results
    for trial in load(tiny(space_file, tmp_path)).trials:
        assert trial.user_attrs["diverged"] is True
        assert trial.user_attrs["fail_reason"].startswith("diverged: the evaluation at step 200 returned nan")


@pytest.mark.slow
def test_resume_after_a_kill_continues_to_the_count(tmp_path, space_file):
    output = tmp_path / "out"
    # one worker, in the process killed (--n-jobs defaults to the cores)
    args = [*tune_args(space_file, output, "--n-jobs", "1", "--heartbeat-interval", "1", "--grace-period", "2")]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    process = subprocess.Popen([sys.executable, "-m", "sb3_ddpg_ext.cli", *args], cwd=tmp_path, env=env)
    settings = tiny(space_file, tmp_path)
    try:
        # a fail-safe, not a timing: a loaded 2-core machine (CI beside other jobs) took more than 120 s to get there
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline and process.poll() is None:
            try:
                trials = load(settings).get_trials(deepcopy=False) if (output / "study.db").exists() else []
            except Exception:  # the file exists, its tables or the study not yet
                trials = []
            if trials:
                if any(t.state.name == "COMPLETE" for t in trials) and any(t.state.name == "RUNNING" for t in trials):
                    break
            time.sleep(0.2)
        else:
            pytest.fail(f"the first run did not get to its second trial (exit status {process.poll()})")
        process.send_signal(signal.SIGKILL)
        process.wait()
    finally:
        if process.poll() is None:
            process.kill()
    before = {t.number: t.value for t in load(settings).trials if t.state.name == "COMPLETE"}
    assert 1 <= len(before) < 3
    assert main(args) == 0
    study = load(settings)
    assert sum(counts(t) for t in study.trials) == 3
    assert {t.number: t.value for t in study.trials if t.number in before} == before  # nothing completed is lost
    killed = [t for t in study.trials if t.state.name == "FAIL"]
    assert len(killed) == 1  # the killed trial, failed by the heartbeat check of the rerun, its parameters retried
    retried = [t for t in study.trials if t.system_attrs.get("failed_trial") == killed[0].number]
    assert len(retried) == 1 and retried[0].state.name == "COMPLETE"
    # The kill may land while Optuna writes the trial's parameters one by one: the retry keeps every parameter the
    # killed trial stored and samples the others (test_a_retry_of_partly_stored_parameters_keeps_them...)
    assert killed[0].params.items() <= retried[0].params.items()
    assert set(retried[0].params) == complete_names(settings.resolve()[1], retried[0].params)


def complete_names(space, params):
    """The parameters a complete sample of the space holds (conditional dimensions where their condition holds)."""
    return {
        d.name for d in space.dimensions if d.kind != "same" and (d.when is None or params.get(d.when[0]) in d.when[1])
    }


def test_a_retry_of_partly_stored_parameters_keeps_them_and_samples_the_rest(tmp_path, space_file):
    """
    A trial killed while Optuna was writing its parameters (one storage call each) holds some of them; the retry
    callback copies those into the retry (as its parameters), whose run keeps them and samples the others: the
    retried trial is a complete, checked point of the space, and nothing was trained with a half-set.
    """
    settings = tiny(space_file, tmp_path, n_trials=1)
    config, space = settings.resolve()
    study = open_study(open_database(None, settings.output_dir), settings, config, space)
    partial = {"batch_size": 64}
    distributions = {"batch_size": optuna.distributions.CategoricalDistribution([32, 64])}
    study.add_trial(  # what RetryFailedTrialCallback queues for a trial killed after its first parameter
        optuna.trial.create_trial(
            state=optuna.trial.TrialState.WAITING,
            params=partial,
            distributions=distributions,
            system_attrs={"failed_trial": 0, "retry_history": [0]},
        )
    )
    assert tune(settings, progress=False, export=False).n_counted == 1
    (trial,) = load(settings).trials
    assert trial.state.name == "COMPLETE" and trial.params["batch_size"] == 64
    assert set(trial.params) == complete_names(space, trial.params)
    assert trial.user_attrs["hyperparams"]["batch_size"] == 64


# ----------------------------------------------------------------------------------------------------------------
# Refused studies and clear errors
# ----------------------------------------------------------------------------------------------------------------


def planted_study(tmp_path, space_file):
    settings = tiny(space_file, tmp_path)
    config, space = settings.resolve()
    study = open_study(open_database(None, settings.output_dir), settings, config, space)
    return settings, config, space, study


@pytest.mark.parametrize("where", ["queued", "stored"])
def test_a_study_holding_a_python_expression_is_refused_and_nothing_runs(tmp_path, space_file, capsys, where):
    settings, _, _, study = planted_study(tmp_path, space_file)
    sentinel = tmp_path / "SENTINEL"
    expression = f"__import__('os').system('touch {sentinel}')"
    if where == "queued":
        study.enqueue_trial({"policy_kwargs": expression})
        key = "policy_kwargs"
    else:
        distribution = optuna.distributions.CategoricalDistribution(["16", expression])
        study.add_trial(
            optuna.trial.create_trial(
                params={"net_arch": expression}, distributions={"net_arch": distribution}, value=0
            )
        )
        key = "net_arch"
    assert main(tune_args(space_file, tmp_path / "out")) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and f"key '{key}'" in error and "refused before anything ran" in error
    assert not sentinel.exists()
    assert len(load(settings).trials) == 1  # nothing ran


def test_a_trial_queued_during_the_search_is_refused_by_the_worker(tmp_path, space_file):
    settings, config, space, study = planted_study(tmp_path, space_file)
    study.enqueue_trial({"actor_learning_rate": "__import__('os')"})
    objective = Objective(settings, config, space, "test", log=lambda text: None)
    study.optimize(objective, n_trials=1)
    assert isinstance(objective.refused, TuningError) and "key 'actor_learning_rate'" in str(objective.refused)
    trial = study.trials[0]
    assert trial.state.name == "FAIL" and trial.user_attrs["fail_reason"].startswith("refused:")
    assert not counts(trial)


def test_unreachable_database_is_one_line_with_host_and_port(tmp_path, space_file, capsys):
    status = main(tune_args(space_file, tmp_path / "out", "--storage", "postgresql://postgres@127.0.0.1:1/test"))
    assert status == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "127.0.0.1:1" in error and "Traceback" not in error


def test_a_study_of_another_direction_or_space_is_refused(tmp_path, space_file, capsys):
    output = tmp_path / "out"
    storage = open_database(None, output)
    optuna.create_study(study_name="minimising", storage=storage, direction="minimize")
    assert main(tune_args(space_file, output, "--study-name", "minimising")) == 2
    assert "direction minimize" in capsys.readouterr().err
    planted_study(tmp_path, space_file)
    other = tmp_path / "other.yml"
    other.write_text(TINY_SPACE + "tau: {low: 0.01, high: 0.02}\n")
    assert main(tune_args(str(other), output)) == 2
    error = capsys.readouterr().err
    assert "made for another search space" in error and len(error.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--n-timesteps", "100", "--eval-freq", "50"], "does not reach past learning_starts 100"),
        (["--eval-freq", "500"], "--eval-freq 500 is more than --n-timesteps 400"),
    ],
)
def test_a_budget_without_an_evaluation_after_learning_starts_is_refused(tmp_path, space_file, capsys, extra, match):
    assert main(tune_args(space_file, tmp_path / "out", *extra)) == 2
    assert match in capsys.readouterr().err
    assert not (tmp_path / "out" / "study.db").exists()  # refused before the storage was opened


# ----------------------------------------------------------------------------------------------------------------
# Workers and their threads on this machine
# ----------------------------------------------------------------------------------------------------------------

WORKERS = re.compile(
    r"^Workers: (\d+) worker\(s\) on (\d+) core\(s\) \((.+?)\), (\d+) PyTorch thread\(s\) each \((.+)\)$", re.M
)


def test_tune_says_its_workers_and_threads_and_runs_one_thread_each(tmp_path, space_file, capsys):
    arguments = tune_args(space_file, tmp_path / "out")
    for option, value in (("--n-trials", "1"), ("--n-timesteps", "200")):
        arguments[arguments.index(option) + 1] = value
    assert main(arguments) == 0
    captured = capsys.readouterr()
    line = WORKERS.search(captured.out)
    assert line, captured.out
    n_jobs, cores, jobs_reason, threads, threads_reason = line.groups()
    # one worker per core by default, but no more than trials to run
    assert int(cores) == available_cores() and int(n_jobs) == 1
    assert jobs_reason.startswith("the default: one per core") and "--n-jobs overrides" in jobs_reason
    assert threads == "1" and threads_reason.startswith("the default: ") and "--num-threads overrides" in threads_reason
    assert re.search(r"^worker 0: 1 PyTorch thread\(s\) \(pid \d+\)$", captured.err, re.M), captured.err
    assert_threads_reason_holds_anywhere(threads_reason)


def assert_threads_reason_holds_anywhere(reason: str) -> None:
    """The default and why, in terms true on any machine: no CPU of ours, no numbers measured on it."""
    assert "one per process" in reason and "one worker process per core" in reason, reason
    assert "small networks" in reason and "threads beyond the free cores slow every process" in reason, reason
    assert "docs/performance.rst" in reason, reason
    assert not re.search(r"EPYC|Xeon|\d-core|\d+-\d+x", reason), reason


def test_every_command_gives_the_same_reason_for_its_threads():
    import torch as th

    from sb3_ddpg_ext.cli.train import set_num_threads
    from sb3_ddpg_ext.distributed import choose_threads

    before = th.get_num_threads()
    try:
        line = set_num_threads(None)  # train's line
    finally:
        th.set_num_threads(before)
    assert line.startswith("PyTorch: 1 thread(s) (the default: ")
    assert_threads_reason_holds_anywhere(line)
    assert_threads_reason_holds_anywhere(choose_threads(None)[1])  # tune's and compare's (plan_workers)
    assert_threads_reason_holds_anywhere(plan_workers(cores=2).message)


def test_worker_plan_defaults_and_limits():
    # the default: one worker per core, at most 8 and the runs; one thread each
    assert (plan_workers(cores=2, n_runs=10).n_jobs, plan_workers(cores=2, n_runs=10).n_threads) == (2, 1)
    assert plan_workers(cores=16, n_runs=100).n_jobs == 8 and plan_workers(cores=16, n_runs=3).n_jobs == 3
    assert plan_workers(cores=2).message.startswith("2 worker(s) on 2 core(s) (the default: one per core, at most 8")
    # asked for: kept, and said
    plan = plan_workers(np.int64(3), np.int64(2), cores=2)
    assert (plan.n_jobs, plan.n_threads) == (3, 2) and "6 threads on 2 core(s), oversubscribed" in plan.message
    assert plan_workers(4, -1, cores=2).n_threads == -1 and "PyTorch's default threads" in plan_workers(1, -1).message
    # refused
    with pytest.raises(ValueError, match=r"n_jobs 5 is too many for the 2 core\(s\) here: at most 4"):
        plan_workers(5, cores=2)
    for bad in (0, -1):
        with pytest.raises(ValueError, match="n_jobs must be at least 1"):
            plan_workers(bad)
    with pytest.raises(TypeError, match="n_jobs must be an integer, got True"):
        plan_workers(True)
    with pytest.raises(TypeError, match=r"num_threads must be an integer, got 1\.0"):
        plan_workers(1, 1.0)
    with pytest.raises(ValueError, match=r"num_threads 3 is more than the 2 core\(s\)"):
        plan_workers(1, 3, cores=2)
    for bad in (0, -2):
        with pytest.raises(ValueError, match="num_threads must be at least 1, or -1"):
            plan_workers(1, bad)


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--n-jobs", "0", "expected a positive integer, got 0"),
        ("--n-jobs", "-1", "expected a positive integer, got -1"),
        ("--n-jobs", "True", "expected a positive integer, got 'True'"),
        ("--n-jobs", str(max_jobs() + 1), f"{max_jobs() + 1} worker processes is too many for the"),
        ("--num-threads", "0", "got 0"),
        ("--num-threads", "-3", "got -3"),
        ("--num-threads", "True", "got 'True'"),
        ("--num-threads", str(available_cores() + 1), "threads is more than the"),
    ],
)
def test_bad_workers_or_threads_exit_2_with_one_line(tmp_path, space_file, capsys, option, value, message):
    with pytest.raises(SystemExit) as raised:
        main(tune_args(space_file, tmp_path / "out", option, value))
    assert raised.value.code == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert error.startswith(f"sb3-ddpg-ext tune: error: argument {option}: ") and message in error
    assert not (tmp_path / "out").exists()


def test_settings_refuse_bad_workers_or_threads(tmp_path, space_file):
    with pytest.raises(TuningError, match="n_jobs must be an integer, got True"):
        tiny(space_file, tmp_path, n_jobs=True).resolve()
    with pytest.raises(TuningError, match="num_threads must be at least 1, or -1"):
        tiny(space_file, tmp_path, num_threads=0).resolve()
    tiny(space_file, tmp_path, n_jobs=np.int64(1), num_threads=np.int64(1)).resolve()  # NumPy integers are fine


# ----------------------------------------------------------------------------------------------------------------
# Many workers on the real PostgreSQL server
# ----------------------------------------------------------------------------------------------------------------


@pytest.fixture
def postgres():
    """The PostgreSQL URL; a server that does not answer fails the test, unless this machine has no server at all."""
    import psycopg2

    try:
        psycopg2.connect(host="127.0.0.1", port=5432, user="postgres", dbname="test", connect_timeout=10).close()
    except psycopg2.OperationalError as error:
        if shutil.which("pg_ctlcluster") is None and shutil.which("postgres") is None:
            pytest.skip(f"no PostgreSQL server on this machine (no pg_ctlcluster or postgres): {error}")
        pytest.fail(f"PostgreSQL is installed but 127.0.0.1:5432 does not answer (start it): {error}")
    names = []
    yield names
    for name in names:
        try:
            optuna.delete_study(study_name=name, storage=PG_DRIVER_URL)
        except KeyError:
            pass


@pytest.mark.slow
def test_two_postgres_workers_add_up_to_the_count(tmp_path, space_file, postgres):
    name = f"test-two-workers-{uuid.uuid4().hex[:8]}"
    postgres.append(name)
    settings = tiny(space_file, tmp_path, n_trials=4, storage=PG_URL, study_name=name, n_jobs=2)
    result = tune(settings, progress=False)
    assert result.n_counted == 4 and result.states.get("COMPLETE") == 4
    study = optuna.load_study(study_name=name, storage=PG_DRIVER_URL)
    complete = [t for t in study.trials if t.state.name == "COMPLETE"]
    assert len({t.user_attrs["worker"] for t in complete}) == 2  # both workers ran trials
    assert len({tuple(sorted(t.params.items())) for t in complete}) == 4  # no trial run twice
    assert all(t.state.name in ("COMPLETE", "FAIL") for t in study.trials)  # a FAIL: one not run past the count
    assert all(t.user_attrs["fail_reason"].startswith("not run") for t in study.trials if t.state.name == "FAIL")


@pytest.mark.slow
def test_a_killed_postgres_worker_is_retried_and_nothing_completed_is_lost(tmp_path, space_file, postgres):
    name = f"test-kill-{uuid.uuid4().hex[:8]}"
    postgres.append(name)
    args = [
        *tune_args(space_file, tmp_path / "out", "--storage", PG_URL, "--study-name", name),
        "--n-trials", "5", "--n-timesteps", "3000", "--eval-freq", "1500",
        "--heartbeat-interval", "1", "--grace-period", "3", "--n-jobs", "1",  # the worker is the process killed
    ]  # fmt: skip
    # 3000 steps: a trial lasts seconds, so the kill 1 s into it lands mid-trial (600 steps finished inside that second
    # on a quiet Xeon, and the "killed" trial was COMPLETE)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    command = [sys.executable, "-m", "sb3_ddpg_ext.cli", *args]
    survivor = subprocess.Popen(command, cwd=tmp_path, env=env, stderr=subprocess.PIPE, text=True)
    victim_log = open(tmp_path / "victim.log", "w")
    victim = subprocess.Popen(command, cwd=tmp_path, env=env, stderr=victim_log)
    try:
        deadline, running = time.monotonic() + 180, None
        while time.monotonic() < deadline and running is None:
            try:
                study = optuna.load_study(study_name=name, storage=PG_DRIVER_URL)
                running = next(
                    (
                        t
                        for t in study.get_trials(deepcopy=False)
                        if t.state.name == "RUNNING"
                        and str(t.user_attrs.get("worker", "")).split(":")[1:2] == [str(victim.pid)]
                    ),
                    None,
                )
            except KeyError:
                pass
            time.sleep(0.2)
        assert running is not None, f"the victim never ran a trial: {(tmp_path / 'victim.log').read_text()[-2000:]}"
        time.sleep(1.0)  # well into its trial
        victim.send_signal(signal.SIGKILL)
        victim.wait()
        completed = {t.number: t.value for t in study.get_trials() if t.state.name == "COMPLETE"}
        _, err = survivor.communicate(timeout=300)
        assert survivor.returncode == 0, err[-2000:]
    finally:
        for process in (victim, survivor):
            if process.poll() is None:
                process.kill()
    study = optuna.load_study(study_name=name, storage=PG_DRIVER_URL)
    trials = {t.number: t for t in study.trials}
    assert sum(counts(t) for t in trials.values()) == 5
    killed = trials[running.number]
    assert killed.state.name == "FAIL" and "fail_reason" not in killed.user_attrs  # failed by the heartbeat check
    retried = [t for t in trials.values() if t.system_attrs.get("failed_trial") == killed.number]
    assert len(retried) == 1 and retried[0].state.name == "COMPLETE" and retried[0].params == killed.params
    assert all(trials[n].state.name == "COMPLETE" and trials[n].value == v for n, v in completed.items())
    assert math.isfinite(max(t.value for t in trials.values() if t.state.name == "COMPLETE"))


def test_the_ou_theta_is_searched_and_reaches_the_noise():
    """noise_theta is a dimension when the noise is OU; the trial's entry builds OU noise with that theta."""
    from sb3_ddpg_ext.run.build import build_run

    space = default_space()
    assert space["noise_theta"].log
    params = {"noise_type": "ornstein-uhlenbeck", "noise_std": 0.2, "noise_theta": 0.5}
    config = resolve_config("Pendulum-v1").with_overrides(space.to_overrides(params))
    run = build_run(config, seed=0, with_eval_env=False)
    assert run.model.action_noise.theta == 0.5
    run.close()
    gaussian = space.to_overrides({"noise_type": "normal", "noise_std": 0.2})
    assert gaussian["noise_theta"] is None  # an entry's theta does not survive a switch to Gaussian noise


def test_td3_options_are_dimensions_off_by_default(tmp_path):
    """TD3's options are searched only when asked for; a trial's values reach the model (n_critics in policy_kwargs)."""
    from sb3_ddpg_ext.run.build import build_run

    td3_names = {"n_critics", "policy_delay", "target_policy_noise", "target_noise_clip"}
    assert not td3_names & set(default_space().names) and not td3_names & set(load_space().names)
    assert td3_names <= set(default_space(td3=True).names)
    path = tmp_path / "space.yml"
    path.write_text("n_critics: {}\npolicy_delay: {choices: [1, 2]}\ntarget_policy_noise: {}\ntarget_noise_clip: {}\n")
    config = resolve_config("Pendulum-v1")
    space = load_space(path, config)
    assert space["policy_delay"].choices == (1, 2) and space["n_critics"].choices == (1, 2)
    params = {
        "net_arch": "64x64",
        "n_critics": 2,
        "policy_delay": 2,
        "target_policy_noise": 0.2,
        "target_noise_clip": 0.5,
    }
    overrides = space.to_overrides(params, config.hyperparams)
    run = build_run(config.with_overrides(overrides), seed=0, with_eval_env=False)
    model = run.model
    assert model.critic.n_critics == 2 and model.policy.net_arch == [64, 64]
    assert (model.policy_delay, model.target_policy_noise, model.target_noise_clip) == (2, 0.2, 0.5)
    run.close()
    # A bound the constructor refuses is an error when the space is loaded
    path.write_text("policy_delay: {choices: [0, 2]}\n")
    with pytest.raises(HyperparamsError, match="policy_delay must be at least 1"):
        load_space(path, config)
    path.write_text("n_critics: {choices: [0, 2]}\n")
    with pytest.raises(HyperparamsError, match="n_critics must be at least 1"):
        load_space(path, config)
