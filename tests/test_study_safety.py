"""
A shared comparison or tuning database is input like any file: a stored cell passes the command line's rules before a
worker removes or builds anything, a run folder never resolves outside ``OUTPUT/runs/<method>/``, a study made by
``tune`` is refused by ``compare`` and the other way round, and junk results of a completed trial never crash the
report. Through the real entry point (``sb3_ddpg_ext.cli.main``).
"""

import optuna
import pytest
from optuna.trial import TrialState
from test_compare import TINY_ENTRY, compare_args
from test_reliability import assert_refused, sb3_ddpg_ext
from test_tuning import TINY_SPACE

from sb3_ddpg_ext.compare import build_grid
from sb3_ddpg_ext.compare.grid import open_study, plan_grid, work
from sb3_ddpg_ext.distributed import STUDY_KIND_ATTR
from sb3_ddpg_ext.tuning.settings import SETTINGS_ATTR


@pytest.fixture
def tiny_file(tmp_path):
    path = tmp_path / "tiny.yml"
    path.write_text(TINY_ENTRY)
    return path


def tiny_cell(tiny_file):
    (cell,) = build_grid(["Pendulum-v1"], ["ddpg-ext"], 1, 200, 100, 2, hyperparams=tiny_file)
    return cell


def states(storage: str, name: str) -> list[tuple[int, str, dict]]:
    study = optuna.load_study(study_name=name, storage=storage)
    return [(t.number, t.state.name, dict(t.user_attrs)) for t in study.get_trials()], dict(study.user_attrs)


@pytest.mark.filterwarnings("ignore::FutureWarning")
def test_hostile_stored_cells_remove_and_build_nothing(tmp_path, tiny_file):
    output = tmp_path / "out"
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "keep.txt").write_text("precious")
    study = open_study(None, output)
    good = tiny_cell(tiny_file).to_attrs()
    hostile = [
        {"seed": "0/../../../../victim"},
        {"seed": True},
        {"seed": -1},
        {"method": "../../../victim"},
        {"env_id": "../../victim"},
        {"n_timesteps": "200"},
        {"eval_freq": 0},
        {"algo": "os.system"},
        {"hyperparams_yaml": "Pendulum-v1: !!python/object/apply:os.system ['touch pwned']"},
    ]
    for number, change in enumerate(hostile):
        attrs = {**good, "seed": 10 + number, **change}  # cells of their own (not the grid's)
        attrs["cell"] = f"{attrs['method']}|{attrs['env_id']}|{attrs['seed']}"
        study.enqueue_trial({}, user_attrs=attrs)
    result = sb3_ddpg_ext(*compare_args(tiny_file, output, seeds=1, presets="ddpg-ext"), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert (victim / "keep.txt").read_text() == "precious" and not (tmp_path / "pwned").exists()
    # The command's workers take its own grid's cells only: the planted ones are left waiting, untouched
    trials = optuna.load_study(study_name="compare", storage=f"sqlite:///{output / 'study.db'}").get_trials()
    assert sum(t.state == TrialState.WAITING for t in trials) == len(hostile)
    # A worker that takes any waiting cell (work() without a grid: another version, another machine's command)
    # checks each by the command line's rules and refuses it before anything is removed or built
    work(open_study(None, output), output, poll_interval=0.1)
    assert (victim / "keep.txt").read_text() == "precious" and not (tmp_path / "pwned").exists()
    trials = optuna.load_study(study_name="compare", storage=f"sqlite:///{output / 'study.db'}").get_trials()
    refused = [t for t in trials if str(t.user_attrs.get("error", "")).startswith("refused")]
    assert len(refused) == len(hostile) and all(t.state == TrialState.FAIL for t in refused)
    assert sorted(p.name for p in (output / "runs").iterdir()) == ["ddpg-ext"]
    assert [p.name for p in (output / "runs" / "ddpg-ext").iterdir()] == ["Pendulum-v1_seed0"]


def test_a_run_folder_reached_through_a_symlink_is_not_removed(tmp_path, tiny_file):
    output, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    (elsewhere / "Pendulum-v1_seed0").mkdir(parents=True)
    (elsewhere / "Pendulum-v1_seed0" / "keep.txt").write_text("precious")
    (output / "runs").mkdir(parents=True)
    (output / "runs" / "ddpg-ext").symlink_to(elsewhere)
    result = sb3_ddpg_ext(*compare_args(tiny_file, output, seeds=1, presets="ddpg-ext"), cwd=tmp_path)
    assert result.returncode == 1  # the cell failed, saying why
    assert (elsewhere / "Pendulum-v1_seed0" / "keep.txt").read_text() == "precious"
    assert "outside" in result.stderr


def test_compare_refuses_a_tune_study_and_tune_a_compare_study(tmp_path, tiny_file):
    storage = f"sqlite:///{tmp_path / 'shared.db'}"
    # A tune study with a queued trial (what tune leaves after a kill)
    tuned = optuna.create_study(study_name="search", storage=storage, direction="maximize")
    tuned.set_user_attr(SETTINGS_ATTR, {"env_id": "Pendulum-v1"})
    tuned.enqueue_trial({"batch_size": 32})
    before = states(storage, "search")
    extra = ("--storage", storage, "--study-name", "search")
    result = sb3_ddpg_ext(
        *compare_args(tiny_file, tmp_path / "c", seeds=1, presets="ddpg-ext", extra=extra), cwd=tmp_path
    )
    assert_refused(result, "study 'search' is not a comparison", "tune")
    assert states(storage, "search") == before
    # A compare study with a queued cell
    study = open_study(storage, tmp_path / "c2", "grid")
    plan_grid(study, [tiny_cell(tiny_file)])
    assert study.user_attrs[STUDY_KIND_ATTR] == "compare"
    before = states(storage, "grid")
    space = tmp_path / "space.yml"
    space.write_text(TINY_SPACE)
    result = sb3_ddpg_ext(
        "tune", "--env", "Pendulum-v1", "--n-trials", "1", "--n-timesteps", "400", "--space", str(space),
        "--eval-freq", "200", "--storage", storage, "--study-name", "grid", "--output", str(tmp_path / "t"),
        "--no-progress-bar", cwd=tmp_path,
    )  # fmt: skip
    assert_refused(result, "study 'grid'", "is not a search", "made by sb3-ddpg-ext compare")
    assert states(storage, "grid") == before


def test_an_unmarked_study_with_other_trials_is_refused_by_compare(tmp_path, tiny_file):
    storage = f"sqlite:///{tmp_path / 'shared.db'}"
    other = optuna.create_study(study_name="other", storage=storage, direction="maximize")
    other.enqueue_trial({"x": 1})
    before = states(storage, "other")
    extra = ("--storage", storage, "--study-name", "other", "--report-only")
    result = sb3_ddpg_ext(
        *compare_args(tiny_file, tmp_path / "c", seeds=1, presets="ddpg-ext", extra=extra), cwd=tmp_path
    )
    assert_refused(result, "not a comparison", "not comparison runs")
    assert states(storage, "other") == before


@pytest.mark.parametrize(
    "junk",
    [
        {"result_final_return": "NaN"},
        {"result_final_return": float("nan")},
        {"result_wall_time": None},
        {"result_evaluations": "[]"},
        {"result_evaluations": [{"step": "100", "mean_return": 1.0, "bias": 0.0}]},
        {"result_evaluations": [{"step": 100, "mean_return": 1.0, "bias": "high"}]},
        {"seed": [0]},
        {"method": {"x": 1}},
    ],
)
@pytest.mark.filterwarnings("ignore::FutureWarning")
def test_a_completed_trial_with_junk_results_is_left_out_of_the_report(tmp_path, tiny_file, junk):
    output = tmp_path / "out"
    study = open_study(None, output)
    attrs = {
        **tiny_cell(tiny_file).to_attrs(),
        "result_final_return": -1000.0,
        "result_wall_time": 1.0,
        "result_steps_per_s": 100.0,
        "result_evaluations": [{"step": 100, "mean_return": -1000.0, "bias": 0.5}],
        **junk,
    }
    study.add_trial(optuna.trial.create_trial(state=TrialState.COMPLETE, value=0.0, user_attrs=attrs))
    extra = ("--report-only",)
    result = sb3_ddpg_ext(*compare_args(tiny_file, output, seeds=1, presets="ddpg-ext", extra=extra), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    assert "warning: trial 0 of study 'compare' is left out of the report" in result.stderr
