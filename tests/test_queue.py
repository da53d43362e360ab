"""
The job queue (:mod:`sb3_ddpg_ext.distributed.queue`) and compare's workers on it: Optuna's public API only (no
private attribute of Optuna anywhere in the package), a cell of another command's grid put back exactly once, a
trial failed as stale before its tell, a trial Optuna made because nothing was waiting. Fast: no cell is run.
"""

import ast
import dataclasses
import re
from pathlib import Path

import optuna
import pytest
from optuna.trial import TrialState

import sb3_ddpg_ext
from sb3_ddpg_ext.compare import build_grid
from sb3_ddpg_ext.compare.grid import _CellObjective, cell_trials, open_study, plan_grid, work
from sb3_ddpg_ext.distributed import run_trial

PACKAGE = Path(sb3_ddpg_ext.__file__).parent
#: What the issue's check greps for: Optuna's private attributes of a study, a trial and a storage
PRIVATE_NAMES = re.compile(r"_storage|_study_id|_trial_id")
#: Optuna's private attributes and modules the old worker loop used
PRIVATE_OPTUNA_ATTRS = {"_storage", "_study_id", "_trial_id", "_thread_local", "_pop_waiting_trial_id", "_heartbeat"}


def private_optuna_uses(source: str, name: str = "<source>") -> list[str]:
    """:return: ``file:line name`` of each private attribute of Optuna read, or private Optuna module imported"""
    found = [
        f"{name}:{n} {m.group()}" for n, line in enumerate(source.splitlines(), 1) for m in PRIVATE_NAMES.finditer(line)
    ]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute) and node.attr in PRIVATE_OPTUNA_ATTRS:
            found.append(f"{name}:{node.lineno} .{node.attr}")
        modules = []
        if isinstance(node, ast.ImportFrom) and node.module:
            modules = [node.module]
        elif isinstance(node, ast.Import):
            modules = [alias.name for alias in node.names]
        for module in modules:
            parts = module.split(".")
            if parts[0] == "optuna" and any(part.startswith("_") for part in parts):
                found.append(f"{name}:{node.lineno} import {module}")
    return found


def test_the_package_reads_no_private_attribute_of_optuna():
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        found += private_optuna_uses(path.read_text(), str(path.relative_to(PACKAGE)))
    assert found == []


@pytest.mark.parametrize(
    "source",
    [
        "storage = study._storage",
        "ids = storage.get_all_trials(study._study_id)",
        "trial_id = trial._trial_id",
        "from optuna.storages._heartbeat import get_heartbeat_thread",
        "import optuna.study._optimize",
    ],
)
def test_the_check_finds_what_the_old_worker_loop_did(source):
    assert private_optuna_uses(source)


@pytest.fixture
def grid(tmp_path):
    entry = tmp_path / "tiny.yml"
    entry.write_text("Pendulum-v1:\n  n_timesteps: 1000\n  policy: 'MlpPolicy'\n")
    cells = build_grid(["Pendulum-v1"], ["ddpg-ext"], 2, 200, 100, 2, hyperparams=entry)
    return open_study(None, tmp_path / "out"), cells


def never_runs(*_args, **_kwargs):
    raise AssertionError("no cell runs in this test")


def test_a_cell_of_another_grid_is_put_back_once_with_its_attributes(grid, tmp_path, monkeypatch):
    study, (ours, theirs) = grid
    monkeypatch.setattr("sb3_ddpg_ext.compare.grid.run_cell", never_runs)
    study.enqueue_trial({}, user_attrs=theirs.to_attrs())  # ahead of nothing of ours: taken first
    objective = _CellObjective(study, tmp_path / "out", print, False, {ours.key})
    assert run_trial(study, objective) and not objective.ran
    (first, copy) = study.get_trials()
    assert first.state == TrialState.FAIL and "put back" in first.user_attrs["skipped"]
    assert copy.state == TrialState.WAITING and copy.user_attrs == theirs.to_attrs()
    assert [t.number for t in cell_trials(study)[theirs.key]] == [copy.number]  # the skipped one does not count
    # A worker of our grid with nothing of ours waiting takes nothing
    assert work(study, tmp_path / "out", only={ours.key}, poll_interval=0.01) == 0
    assert len(study.get_trials()) == 2


def test_the_retry_of_a_trial_killed_while_put_back_is_put_back_only_if_its_cell_has_no_other(
    grid, tmp_path, monkeypatch
):
    study, (ours, theirs) = grid
    monkeypatch.setattr("sb3_ddpg_ext.compare.grid.run_cell", never_runs)
    marked = {**theirs.to_attrs(), "skipped": "not this command's grid: put back"}
    study.enqueue_trial({}, user_attrs=marked)  # the retry of a trial killed between its mark and its copy
    objective = _CellObjective(study, tmp_path / "out", print, False, None)
    assert run_trial(study, objective)
    trials = study.get_trials()
    assert [t.state for t in trials] == [TrialState.FAIL, TrialState.WAITING]
    assert trials[1].user_attrs == theirs.to_attrs()
    study.enqueue_trial({}, user_attrs=marked)  # once more: now the cell has a waiting trial
    theirs_only = _CellObjective(study, tmp_path / "out", print, False, {ours.key})
    assert run_trial(study, theirs_only) and run_trial(study, theirs_only)  # the copy put back, then the retry
    waiting = [t for t in study.get_trials() if t.state == TrialState.WAITING]
    assert len(waiting) == 1 and waiting[0].user_attrs == theirs.to_attrs()  # one copy, not two
    assert [t.state for t in study.get_trials()] == [TrialState.FAIL] * 3 + [TrialState.WAITING]


def test_a_new_trial_made_because_nothing_waited_is_skipped_not_a_cell(grid, tmp_path):
    study, _ = grid
    assert run_trial(study, _CellObjective(study, tmp_path / "out", print, False, None))
    (trial,) = study.get_trials()
    assert trial.state == TrialState.FAIL and "nothing was waiting" in trial.user_attrs["skipped"]
    assert cell_trials(study) == {}


def test_a_duplicate_cell_is_skipped_and_not_run(grid, tmp_path, monkeypatch):
    study, (ours, _) = grid
    monkeypatch.setattr("sb3_ddpg_ext.compare.grid.run_cell", never_runs)
    study.add_trial(optuna.trial.create_trial(value=1.0, user_attrs=ours.to_attrs()))
    study.enqueue_trial({}, user_attrs=ours.to_attrs())  # two planners raced
    assert work(study, tmp_path / "out", only={ours.key}, poll_interval=0.01) == 0
    assert study.get_trials()[1].state == TrialState.FAIL
    assert "duplicate" in study.get_trials()[1].user_attrs["skipped"]


def test_a_trial_failed_as_stale_before_its_tell_is_not_told(grid):
    study, _ = grid

    def objective(trial):
        study.tell(trial.number, state=TrialState.FAIL)  # what another worker's heartbeat check does
        return 1.0

    assert run_trial(study, objective) is False
    assert [t.state for t in study.get_trials()] == [TrialState.FAIL]


def test_an_error_of_the_objective_is_raised(grid):
    study, _ = grid

    def objective(trial):
        raise ValueError("mine")

    with pytest.raises(ValueError, match="mine"):
        run_trial(study, objective)


def test_cells_carry_the_stored_attributes(grid):
    _, (ours, _) = grid
    assert set(ours.to_attrs()) == {"cell", *(f.name for f in dataclasses.fields(ours))}


def test_a_trial_failed_as_stale_while_its_objective_writes_is_not_told(grid):
    study, _ = grid

    def objective(trial):
        study.tell(trial.number, state=TrialState.FAIL)
        trial.set_user_attr("result", 1)  # Optuna refuses to write to a finished trial
        return 1.0

    assert run_trial(study, objective) is False


def test_a_tell_that_the_server_drops_is_told_again(grid, monkeypatch):
    # With four compare workers starting together on MySQL, a deadlock during Optuna's tell (masked by Optuna's own
    # post-processing as an UnboundLocalError) ended a worker with exit 1 though its cell had run: it is told again
    import optuna.study._optimize as optimize_module

    import sb3_ddpg_ext.distributed.queue as queue

    study, _ = grid
    real, calls = optimize_module._tell_with_warning, []

    def dropped(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError("(1213, 'Deadlock found when trying to get lock; try restarting transaction')")
        return real(*args, **kwargs)

    monkeypatch.setattr(optimize_module, "_tell_with_warning", dropped)
    monkeypatch.setattr(queue, "TELL_WAIT", 0.01)
    assert run_trial(study, lambda trial: 2.5) is True
    (trial,) = study.get_trials()
    assert trial.state == TrialState.COMPLETE and trial.value == 2.5


def test_a_pruned_trial_whose_tell_the_server_drops_is_told_again(grid, monkeypatch):
    # tune's trials end PRUNED too: a dropped tell of one is told again, as a value's is
    import optuna.study._optimize as optimize_module

    import sb3_ddpg_ext.distributed.queue as queue

    study, _ = grid
    real, calls = optimize_module._tell_with_warning, []

    def dropped(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError("(2013, 'Lost connection to MySQL server during query')")
        return real(*args, **kwargs)

    def pruned(trial):
        trial.report(1.5, 100)
        raise optuna.TrialPruned

    monkeypatch.setattr(optimize_module, "_tell_with_warning", dropped)
    monkeypatch.setattr(queue, "TELL_WAIT", 0.01)
    assert run_trial(study, pruned) is True
    (trial,) = study.get_trials()
    assert trial.state == TrialState.PRUNED and trial.intermediate_values == {100: 1.5}


# ----- tune's workers on the same queue ------------------------------------------------------------------------------
TINY_SPACE = (
    "net_arch: {choices: [[16], [32]]}\nlearning_starts: {choices: [100]}\nbatch_size: {choices: [32, 64]}\n"
    "buffer_size: {choices: [10000]}\n"
)


@pytest.fixture
def search(tmp_path, monkeypatch):
    """A search of 3 trials on the embedded storage whose objective trains nothing (it samples and returns)."""
    from sb3_ddpg_ext.distributed import open_database
    from sb3_ddpg_ext.tuning import TuneSettings, open_study

    (tmp_path / "space.yml").write_text(TINY_SPACE)
    settings = TuneSettings(
        "Pendulum-v1", n_trials=3, n_timesteps=400, space=str(tmp_path / "space.yml"), output_dir=str(tmp_path / "out"),
        sampler="random", pruner="none", eval_freq=200, n_eval_episodes=1, device="cpu", seeds_per_trial=1,
        final_seeds=0, heartbeat_interval=1, grace_period=2,
    )  # fmt: skip
    config, space = settings.resolve(log=lambda _: None)
    study = open_study(open_database(None, settings.output_dir), settings, config, space)
    taken: list[int] = []

    class Quick:
        refused = None

        def __init__(self, settings, config, space, label, log):
            self.space = space

        def __call__(self, trial):
            taken.append(trial.number)
            self.space.suggest(trial)
            return float(trial.number)

    monkeypatch.setattr("sb3_ddpg_ext.tuning.study.Objective", Quick)
    return settings, study, taken


def test_tune_workers_take_their_trials_through_the_queue(search, monkeypatch):
    import sb3_ddpg_ext.tuning.study as tuning_study

    settings, study, taken = search
    real, through = tuning_study.run_trial, []

    def spy(*args, **kwargs):
        through.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(tuning_study, "run_trial", spy)
    study.enqueue_trial({"batch_size": 64})  # a queued trial is taken first
    assert tuning_study.work(settings, log=lambda _: None) == 3
    assert len(through) == 3 and taken == [0, 1, 2]
    trials = study.get_trials()
    assert [t.state for t in trials] == [TrialState.COMPLETE] * 3 and trials[0].params["batch_size"] == 64
    assert tuning_study.work(settings, log=lambda _: None) == 0  # the count is made: nothing more is taken


def test_a_tune_trial_failed_as_stale_before_its_tell_is_left_and_the_count_made(search, monkeypatch):
    # Another worker's heartbeat check failed the trial while it ran (this worker's beats stopped past the grace
    # period): it cannot be told, the worker says so and goes on; the trial does not count, so the count is still made
    import sb3_ddpg_ext.tuning.study as tuning_study

    settings, study, _ = search
    lines: list[str] = []
    real_call = tuning_study.Objective.__call__

    def stale_first(self, trial):
        value = real_call(self, trial)
        if trial.number == 0:
            study.tell(trial.number, state=TrialState.FAIL)
        return value

    monkeypatch.setattr(tuning_study.Objective, "__call__", stale_first)
    assert tuning_study.work(settings, log=lines.append) == 4
    states = [t.state for t in study.get_trials()]
    assert states == [TrialState.FAIL] + [TrialState.COMPLETE] * 3
    assert [line for line in lines if "failed as stale before its tell" in line]


def test_a_worker_runs_the_grid_seed_by_seed(tmp_path, monkeypatch):
    """The cells run in the order they were enqueued, and that order is seed by seed: a grid stopped part way holds
    the same seeds for every method (benchmarks/experiments/*.sh relied on rounds of seeds before)."""
    ran = []

    def record(spec, *_args, **_kwargs):
        ran.append((spec.seed, spec.method))
        return {"final_return": 0.0}

    monkeypatch.setattr("sb3_ddpg_ext.compare.grid.run_cell", record)
    study = open_study(None, tmp_path / "out")
    plan_grid(study, build_grid(["Pendulum-v1"], ["td3", "sac", "ddpg"], [4, 1, 2], 200, 100, 2))
    assert work(study, tmp_path / "out", poll_interval=0.01, max_runs=4) == 4
    assert ran == [(4, "td3"), (4, "sac"), (4, "ddpg"), (1, "td3")]
    assert work(study, tmp_path / "out", poll_interval=0.01) == 5
    assert [seed for seed, _ in ran] == [4, 4, 4, 1, 1, 1, 2, 2, 2]
