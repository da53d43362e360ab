"""The comparison (sb3_ddpg_ext.compare, ``sb3-ddpg-ext compare``): grid on Optuna's storage, report, resumption."""

import csv
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import optuna
import pytest
import stable_baselines3
import torch as th
from optuna.trial import TrialState
from rliable import library, metrics

from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.cli import main
from sb3_ddpg_ext.compare import GridError, build_grid
from sb3_ddpg_ext.compare.grid import cell_trials
from sb3_ddpg_ext.compare.methods import resolve_method
from sb3_ddpg_ext.compare.report import fmt_interval
from sb3_ddpg_ext.distributed import available_cores, max_jobs

TINY_ENTRY = (
    "Pendulum-v1:\n  n_timesteps: 1000\n  policy: 'MlpPolicy'\n  learning_starts: 50\n  batch_size: 16\n"
    "  noise_type: 'normal'\n  noise_std: 0.1\n  policy_kwargs: 'dict(net_arch=[8, 8])'\n"
)
TINY_OVERRIDES = ["--override", "policy_kwargs=dict(net_arch=[8, 8])", "--override", "learning_starts=50",
                  "--override", "batch_size=16", "--override", "buffer_size=2000"]  # fmt: skip


@pytest.fixture
def tiny_file(tmp_path):
    path = tmp_path / "tiny.yml"
    path.write_text(TINY_ENTRY)
    return path


def compare_args(tiny_file, output, seeds=2, presets="ddpg-ext,td3", steps=200, eval_freq=100, extra=()):
    return [
        "compare", "--env", "Pendulum-v1", "--presets", presets, "--hyperparams", str(tiny_file),
        *TINY_OVERRIDES, "--seeds", str(seeds), "--n-timesteps", str(steps), "--eval-freq", str(eval_freq),
        "--n-eval-episodes", "2", "--bootstrap-reps", "300", "--output", str(output), "--no-progress", *extra,
    ]  # fmt: skip


def study(output):
    storage = optuna.storages.RDBStorage(f"sqlite:///{output / 'study.db'}")
    return optuna.load_study(study_name="compare", storage=storage)


def complete_by_cell(output):
    return {
        key: sum(t.state == TrialState.COMPLETE for t in trials) for key, trials in cell_trials(study(output)).items()
    }


def table_row(report: str, env: str, method: str) -> list[str]:
    section = report.split(f"## {env}")[1]
    for line in section.splitlines():
        if line.startswith(f"| {method} |"):
            return [cell.strip() for cell in line.strip("|").split("|")]
    raise AssertionError(f"no row for {method}")


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::FutureWarning")
def test_tiny_grid_report_matches_rliable_and_a_rerun_runs_only_new_seeds(tmp_path, tiny_file, capsys):
    output = tmp_path / "out"
    assert main(compare_args(tiny_file, output)) == 0
    for name in (
        "evaluations.csv",
        "runs.csv",
        "report.md",
        "summary.json",
        "learning_curves.png",
        "overestimation.png",
    ):
        assert (output / name).is_file() and (output / name).stat().st_size > 0, name
    assert (output / "learning_curves.png").read_bytes()[:4] == b"\x89PNG"
    assert complete_by_cell(output) == {f"{m}|Pendulum-v1|{s}": 1 for m in ("ddpg-ext", "td3") for s in (0, 1)}
    rows = list(csv.DictReader((output / "evaluations.csv").open()))
    assert {int(r["step"]) for r in rows} == {100, 200} and len(rows) == 2 * 2 * 2
    assert all(np.isfinite(float(r["bias"])) for r in rows)
    # Run folders through RunFolder: run.yml completed, evaluations written
    run_yml = (output / "runs" / "td3" / "Pendulum-v1_seed1" / "run.yml").read_text()
    assert "status: completed" in run_yml

    # The table's IQM and CI of the final return equal rliable's, computed here from the CSV (same reps and seed;
    # rliable resamples with NumPy's global generator, so that is seeded too: sb3_ddpg_ext.compare.bootstrap)
    report = (output / "report.md").read_text()
    for method in ("ddpg-ext", "td3"):
        final = np.array(
            [[float(r["mean_return"])] for r in sorted(rows, key=lambda r: int(r["seed"]))
             if r["method"] == method and int(r["step"]) == 200]
        )  # fmt: skip
        for column, func in ((2, metrics.aggregate_iqm), (3, metrics.aggregate_mean)):
            np.random.seed(0)
            point, ci = library.get_interval_estimates(
                {"x": final}, lambda x, func=func: np.array([func(x)]), reps=300, random_state=np.random.RandomState(0)
            )
            expected = fmt_interval(point["x"][0], ci["x"][0][0], ci["x"][1][0])
            assert table_row(report, "Pendulum-v1", method)[column] == expected
    assert "Probability of improvement" in report

    # Three seeds: only seed 2 of each method runs
    capsys.readouterr()
    assert main(compare_args(tiny_file, output, seeds=3)) == 0
    trials = study(output).trials
    assert [t.user_attrs["cell"] for t in trials[4:]] == ["ddpg-ext|Pendulum-v1|2", "td3|Pendulum-v1|2"]
    assert "seed 0" not in capsys.readouterr().err  # the workers ran only the new cells
    counts = complete_by_cell(output)
    assert len(counts) == 6 and set(counts.values()) == {1}
    assert len(study(output).trials) == 6
    assert table_row((output / "report.md").read_text(), "Pendulum-v1", "td3")[1] == "3"


@pytest.mark.slow
def test_intervals_are_the_same_for_the_same_scores_and_leave_numpy_s_generator_alone():
    # rliable resamples with NumPy's global generator whatever random_state it is given: before interval_estimate,
    # two calls on these scores gave upper bounds -99.76 and -100.14, and a regenerated page differed from the last
    from sb3_ddpg_ext.compare.bootstrap import interval_estimate
    from sb3_ddpg_ext.compare.report import interval

    scores = np.array([[-73.5], [-156.1], [-167.4], [-124.1], [-122.2]])
    first = [interval(scores, metrics.aggregate_mean) for _ in range(3)]
    assert first[0] == first[1] == first[2] and first[0][1] < first[0][0] < first[0][2]
    pair = (scores, scores + 30.0)
    paired = [interval_estimate(pair, lambda a, b: np.array([np.mean(a) - np.mean(b)]), 500, 1) for _ in range(2)]
    assert all(np.array_equal(a, b) for a, b in zip(*paired)) and paired[0][0][0] == pytest.approx(-30.0)
    np.random.seed(7)
    expected = np.random.rand()
    np.random.seed(7)
    interval(scores, metrics.aggregate_iqm)
    assert np.random.rand() == expected  # the caller's draws go on as if no interval had been computed


def test_sigkill_of_a_worker_then_rerun_finishes_the_grid_without_loss_or_double(tmp_path, tiny_file):
    output = tmp_path / "out"
    args = compare_args(
        tiny_file, output, seeds=2, presets="ddpg-ext", steps=1600, eval_freq=200,
        extra=["--heartbeat-interval", "1", "--grace-period", "3", "--n-jobs", "1"],  # the worker is the one killed
    )  # fmt: skip
    code = "import sys; from sb3_ddpg_ext.cli import main; sys.exit(main(sys.argv[1:]))"
    process = subprocess.Popen(
        [sys.executable, "-c", code, *args], cwd=tmp_path, env={**os.environ, "PYTHONUNBUFFERED": "1"}
    )
    evaluations = output / "runs" / "ddpg-ext" / "Pendulum-v1_seed0" / "evaluations.json"
    deadline = time.monotonic() + 120
    while not evaluations.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    assert process.poll() is None, "the run finished before it could be killed: give it more steps"
    os.kill(process.pid, signal.SIGKILL)  # mid-run: the trial stays RUNNING with no heartbeat
    process.wait()
    trials = study(output).trials
    assert [t.state for t in trials].count(TrialState.RUNNING) == 1

    assert main(args) == 0  # waits out the grace period, retries the killed cell, runs the other
    assert complete_by_cell(output) == {"ddpg-ext|Pendulum-v1|0": 1, "ddpg-ext|Pendulum-v1|1": 1}
    states = [t.state for t in study(output).trials]
    assert states.count(TrialState.FAIL) == 1 and states.count(TrialState.COMPLETE) == 2
    rows = list(csv.DictReader((output / "evaluations.csv").open()))
    assert sorted({(r["seed"], r["step"]) for r in rows}) == sorted(
        {(s, str(k * 200)) for s in "01" for k in range(1, 9)}
    )
    assert len(rows) == 2 * 8


@pytest.mark.parametrize(
    "change, message",
    [
        (["--presets", "ddpg,nope"], "unknown preset(s) nope"),
        (["--env", "NoSuchEnv-v0"], "NoSuchEnv-v0"),
        (["--eval-freq", "500"], "eval_freq 500 is larger than n_timesteps 200"),
        (["--n-timesteps", "300", "400"], "one per env"),
    ],
)
def test_bad_inputs_exit_2_with_one_line(tmp_path, tiny_file, capsys, change, message):
    args = compare_args(tiny_file, tmp_path / "out")
    for i in range(0, len(change), 1):
        if change[i].startswith("--"):
            position = args.index(change[i])
            values = [v for v in change[i + 1 :] if not v.startswith("--")]
            end = position + 1
            while end < len(args) and not args[end].startswith("--"):
                end += 1
            args[position:end] = [change[i], *values]
    with pytest.raises(SystemExit) as raised:
        sys.exit(main(args))
    assert raised.value.code == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert message in error and "Traceback" not in error
    assert not (tmp_path / "out" / "runs").exists()


WORKERS = re.compile(
    r"^Workers: (\d+) worker\(s\) on (\d+) core\(s\) \((.+?)\), (\d+) PyTorch thread\(s\) each \((.+)\)$", re.M
)


@pytest.mark.skipif(available_cores() < 2, reason="needs 2 cores to ask for 2 threads")
def test_compare_says_its_workers_and_threads_and_num_threads_reaches_the_worker(tmp_path, tiny_file, capsys):
    before = th.get_num_threads()
    extra = ("--n-jobs", "1", "--num-threads", "2")
    args = compare_args(tiny_file, tmp_path / "out", seeds=1, presets="ddpg-ext", steps=100, eval_freq=100, extra=extra)
    assert main(args) == 0
    captured = capsys.readouterr()
    line = WORKERS.search(captured.out)
    assert line, captured.out
    assert line.groups() == ("1", str(available_cores()), "--n-jobs 1", "2", "--num-threads 2")
    assert re.search(r"^worker 0: 2 PyTorch thread\(s\) \(pid \d+\)$", captured.err, re.M), captured.err
    assert th.get_num_threads() == before  # the in-process worker's setting was undone
    # the default, by the same rule as tune's (tests/test_tuning.py): one worker per run at most, one thread each
    assert main([*args[: args.index("--n-jobs")], "--seeds", "1"]) == 0
    line = WORKERS.search(capsys.readouterr().out)
    assert line and line.group(1) == "1" and line.group(4) == "1" and "--num-threads overrides" in line.group(5)


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--n-jobs", "0", "expected a positive integer, got 0"),
        ("--n-jobs", "True", "expected a positive integer, got 'True'"),
        ("--n-jobs", str(max_jobs() + 1), f"{max_jobs() + 1} worker processes is too many for the"),
        ("--num-threads", "0", "got 0"),
        ("--num-threads", "-2", "got -2"),
        ("--num-threads", str(available_cores() + 1), "threads is more than the"),
    ],
)
def test_bad_workers_or_threads_exit_2_with_one_line(tmp_path, tiny_file, capsys, option, value, message):
    with pytest.raises(SystemExit) as raised:
        main(compare_args(tiny_file, tmp_path / "out", extra=(option, value)))
    assert raised.value.code == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert error.startswith(f"sb3-ddpg-ext compare: error: argument {option}: ") and message in error
    assert not (tmp_path / "out").exists()


def test_methods_resolve_sb3_ddpg_and_the_zoos_settings():
    assert resolve_method("sb3-ddpg", "Pendulum-v1").algo_class is stable_baselines3.DDPG
    assert resolve_method("ddpg-ext", "Pendulum-v1").algo_class is DDPG
    zoo = resolve_method("zoo-ddpg", "Pendulum-v1", n_timesteps=500)
    assert zoo.algo_class is stable_baselines3.DDPG and zoo.n_timesteps == 500
    assert zoo.model_kwargs["learning_starts"] == 10000 and zoo.model_kwargs["gamma"] == 0.98
    assert Path(zoo.file).name == "ddpg.yml" and "rl_zoo3" in str(zoo.file)
    cheetah = resolve_method("zoo-ddpg", "HalfCheetah-v5")
    assert cheetah.entry == "HalfCheetah-v4"  # the Zoo tunes MuJoCo on v4
    with pytest.raises(GridError, match="eval_freq"):
        build_grid(["Pendulum-v1"], ["td3"], 1, 100, 200)
    cells = build_grid(["Pendulum-v1"], ["td3", "sac"], [3, 4], 100, 50)
    assert [c.key for c in cells] == [
        "td3|Pendulum-v1|3",
        "sac|Pendulum-v1|3",
        "td3|Pendulum-v1|4",
        "sac|Pendulum-v1|4",
    ]  # seed by seed: a grid stopped part way holds the same seeds for every method
    assert re.search(r"n_timesteps: 100", cells[0].hyperparams_yaml)


def test_variants_given_as_a_path_are_refused_not_read_as_letters(tmp_path):
    variants = tmp_path / "variants.yml"
    variants.write_text("quiet:\n  noise_std: 0.05\n")
    with pytest.raises(TypeError, match=r"load_variants\(path\)\), got str"):
        resolve_method("ddpg-ext@quiet", "Pendulum-v1", variants=str(variants))  # type: ignore[arg-type]
    from sb3_ddpg_ext.compare.methods import load_variants

    config = resolve_method("ddpg-ext@quiet", "Pendulum-v1", variants=load_variants(variants))
    assert "noise_std: 0.05" in config.to_yaml()


def test_a_cell_is_what_it_runs_not_where_its_entry_was_read_from(tmp_path):
    """The same grid planned from another checkout (another path to the same entry) finds its cells; another budget
    is refused."""
    from sb3_ddpg_ext.compare.grid import GridError, open_study, plan_grid

    first, moved = tmp_path / "a" / "tiny.yml", tmp_path / "b" / "tiny.yml"
    for path in (first, moved):
        path.parent.mkdir()
        path.write_text(TINY_ENTRY)
    output = tmp_path / "grid"
    grid = open_study(None, output)
    assert plan_grid(grid, build_grid(["Pendulum-v1"], ["ddpg-ext"], 2, 200, 100, 2, hyperparams=first))["enqueued"]
    again = plan_grid(grid, build_grid(["Pendulum-v1"], ["ddpg-ext"], 2, 200, 100, 2, hyperparams=moved))
    assert again["enqueued"] == [] and len(again["in_progress"]) == 2
    with pytest.raises(GridError, match="other settings \\(hyperparams_yaml, n_timesteps\\)"):
        plan_grid(grid, build_grid(["Pendulum-v1"], ["ddpg-ext"], 2, 300, 100, 2, hyperparams=moved))
