"""
A shared comparison or tuning database is input like any file: a stored cell passes the command line's rules before a
worker removes or builds anything, a run folder never resolves outside ``OUTPUT/runs/<method>/``, a study made by
``tune`` is refused by ``compare`` and the other way round, and junk results of a completed trial never crash the
report. Through the real entry point (``sb3_ddpg_ext.cli.main``).
"""

import os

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
    # The command's workers run its own grid's cells only: the planted ones are left waiting (put back, each once)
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


# ----------------------------------------------------------------------------------------------------------------
# What tune takes from its study: stored final checks, a trial's claims, the entry's comment, its read-back
# ----------------------------------------------------------------------------------------------------------------


def finished_search(tmp_path, space_file, value=-1000.0, seeds=None, output=None):
    """
    A search of one complete trial, stored without training (its value given), and the command that resumes it: the
    count is made, so the command trains nothing but a missing final check.
    """
    from test_tuning import tiny, tune_args

    from sb3_ddpg_ext.distributed import open_database
    from sb3_ddpg_ext.tuning import open_study as open_search

    settings = tiny(space_file, tmp_path, n_trials=1, **({} if output is None else {"output_dir": str(output)}))
    config, space = settings.resolve()
    study = open_search(open_database(None, settings.output_dir), settings, config, space)
    trial = study.ask()
    space.suggest(trial)
    trial.set_user_attr("seeds", settings.trial_seeds if seeds is None else seeds)
    study.tell(trial, value)
    return study, tune_args(space_file, settings.output_dir, "--n-trials", "1")


def folder(path):
    """:return: the folder's files (name, size, mtime), its study.db aside"""
    return {
        (p.name, p.stat().st_size, p.stat().st_mtime_ns) for p in path.iterdir() if not p.name.startswith("study.db")
    }


def one_error_line(result) -> str:
    """:return: the one line of a refusal (exit 2, no traceback, nothing else but the workers' thread lines)"""
    assert result.returncode == 2, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip() and "PyTorch thread(s)" not in line]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    return lines[0]


@pytest.fixture
def space_file(tmp_path):
    path = tmp_path / "space.yml"
    path.write_text(TINY_SPACE)
    return str(path)


@pytest.mark.parametrize(
    "stored", [float("inf"), float("-inf"), "-150.0", "abc", [1.0], {"return": 1.0}, True, None], ids=repr
)
def test_a_stored_final_check_that_no_check_writes_is_refused_and_nothing_is_written(tmp_path, space_file, stored):
    study, args = finished_search(tmp_path, space_file)
    study.set_user_attr("final_check:0:1000", stored)
    before = folder(tmp_path / "out")
    result = sb3_ddpg_ext(*args, "--final-seeds", "1", cwd=tmp_path)
    line = one_error_line(result)
    assert "holds final_check:0:1000 = " in line and "which no final check writes" in line
    assert folder(tmp_path / "out") == before  # no best_hyperparams.yml "status: tuned", no final_check.json


def test_a_stored_final_check_that_is_a_number_is_used_and_written_as_tuned(tmp_path, space_file):
    study, args = finished_search(tmp_path, space_file)
    study.set_user_attr("final_check:0:1000", -150.0)
    study.set_user_attr("final_check:0:1001", float("nan"))  # a seed that diverged
    result = sb3_ddpg_ext(*args, "--final-seeds", "2", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    text = (tmp_path / "out" / "best_hyperparams.yml").read_text()
    assert text.startswith("# status: tuned.") and "1 finite seeds, 1 diverged" in text


@pytest.mark.parametrize("seeds", ["[0]\nevil: 1\n#", [1], ["0"], [True], [0, 1]], ids=repr)
def test_a_trial_claiming_other_seeds_is_refused_and_nothing_is_written(tmp_path, space_file, seeds):
    _, args = finished_search(tmp_path, space_file, seeds=seeds)
    before = folder(tmp_path / "out")
    line = one_error_line(sb3_ddpg_ext(*args, cwd=tmp_path))
    assert "trial 0 (COMPLETE)" in line and "says it trained on seeds" in line and "this search's are [0]" in line
    assert folder(tmp_path / "out") == before


@pytest.mark.parametrize("value", [float("inf"), float("-inf")])
def test_a_complete_trial_with_an_infinite_value_is_refused(tmp_path, space_file, value):
    _, args = finished_search(tmp_path, space_file, value=value)
    before = folder(tmp_path / "out")
    line = one_error_line(sb3_ddpg_ext(*args, cwd=tmp_path))
    assert "trial 0 (COMPLETE)" in line and "which no trial of a search returns" in line
    assert folder(tmp_path / "out") == before


def test_text_that_reaches_the_entry_s_comment_stays_one_comment_line(tmp_path):
    import yaml

    odd = tmp_path / "a\nPendulum-v1: {}\n\u2028evil: 1\x85#"  # a folder whose name breaks lines (YAML's breaks too)
    odd.mkdir()
    space = odd / "space.yml"
    space.write_text(TINY_SPACE)
    _, args = finished_search(tmp_path, str(space))
    result = sb3_ddpg_ext(*args, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    text = (tmp_path / "out" / "best_hyperparams.yml").read_text()
    assert list(yaml.safe_load(text)) == ["Pendulum-v1"] and "evil" not in yaml.safe_load(text)["Pendulum-v1"]
    comment = [line for line in text.splitlines() if line.startswith("#")]
    assert any("a\\nPendulum-v1: {}\\n\\u2028evil: 1\\x85#" in line for line in comment), comment
    assert text.splitlines()[len(comment)] == "Pendulum-v1:"  # the comment, then the entry, nothing between


def test_a_best_entry_the_read_back_refuses_leaves_the_previous_files(tmp_path, space_file, monkeypatch):
    import sb3_ddpg_ext.tuning.export as export
    from sb3_ddpg_ext.config import HyperparamsError

    _, args = finished_search(tmp_path, space_file)
    assert sb3_ddpg_ext(*args, cwd=tmp_path).returncode == 0
    output = tmp_path / "out"
    good, before = (output / "best_hyperparams.yml").read_text(), folder(output)

    def refuse(env_id, path):
        raise HyperparamsError("refused for the test", file=path, entry=env_id)

    monkeypatch.setattr(export, "read_hyperparams", refuse)
    line = one_error_line(sb3_ddpg_ext(*args, cwd=tmp_path))
    assert "the best entry (trial 0) does not read back" in line and "refused for the test" in line
    assert (output / "best_hyperparams.yml").read_text() == good and folder(output) == before  # no temporary file


@pytest.mark.parametrize("option", ["--seeds-per-trial", "--final-seeds"])
def test_a_count_of_seeds_past_the_bound_is_refused_before_anything_is_allocated(tmp_path, space_file, option):
    from test_tuning import tiny, tune_args

    from sb3_ddpg_ext.tuning import TuningError
    from sb3_ddpg_ext.tuning.settings import MAX_SEEDS

    result = sb3_ddpg_ext(*tune_args(space_file, tmp_path / "out", option, str(10**12)), cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert (
        f"argument {option}: at most {MAX_SEEDS} seeds (each is a full training run), got 1000000000000"
        in (result.stderr.strip().splitlines()[-1])
    )
    assert not (tmp_path / "out").exists()
    name = option.lstrip("-").replace("-", "_")
    with pytest.raises(TuningError, match=f"{name} must be at most {MAX_SEEDS}, got 1000000000000"):
        tiny(space_file, tmp_path, **{name: 10**12}).resolve()
    tiny(space_file, tmp_path, **{name: MAX_SEEDS}).resolve()  # the bound itself is accepted


# ----------------------------------------------------------------------------------------------------------------
# A full disk under the study file
# ----------------------------------------------------------------------------------------------------------------


@pytest.fixture
def small_disk(tmp_path):
    """A 4 MiB tmpfs (mounting needs root: skipped where it is not permitted), unmounted afterwards."""
    import shutil
    import subprocess

    disk = tmp_path / "disk"
    disk.mkdir()
    mount = shutil.which("mount")
    if mount is None or os.geteuid() != 0:
        pytest.skip("mounting a small file system needs root and mount(8)")
    made = subprocess.run([mount, "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(disk)], capture_output=True, text=True)
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {made.stderr.strip()}")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def fill(disk):
    """Fill the file system to its last byte."""
    fd = os.open(disk / "filler", os.O_WRONLY | os.O_CREAT)
    try:
        for size in (65536, 1):
            try:
                while True:
                    os.write(fd, b"\0" * size)
            except OSError:
                pass
    finally:
        os.close(fd)


def test_tune_on_a_full_disk_exits_2_with_one_line_naming_the_database(tmp_path, space_file, small_disk):
    output = small_disk / "out"
    _, args = finished_search(tmp_path, space_file, output=output)
    before = folder(output)
    fill(small_disk)
    result = sb3_ddpg_ext(*args, "--n-trials", "3", cwd=tmp_path, subprocess_=True)  # 2 trials to store, 2 workers
    full = f"error: cannot write the database at the SQLite file {output / 'study.db'}: database or disk is full"
    assert one_error_line(result).startswith(full)  # then "(and 1 more worker errors)" where each worker met it
    assert folder(output) == before


@pytest.mark.filterwarnings("ignore::FutureWarning")
def test_compare_on_a_full_disk_exits_2_with_one_line_naming_the_database(tmp_path, tiny_file, small_disk):
    output = small_disk / "out"
    open_study(None, output)  # the comparison's storage and study, made before the disk fills
    fill(small_disk)
    result = sb3_ddpg_ext(*compare_args(tiny_file, output, seeds=1, presets="ddpg-ext"), cwd=tmp_path, subprocess_=True)
    line = one_error_line(result)
    assert (
        line == f"error: cannot write the database at the SQLite file {output / 'study.db'}: database or disk is full"
    )
    assert sorted(p.name for p in output.iterdir()) == ["study.db", "study.db.lock"]


def test_a_storage_on_a_full_disk_is_refused_when_its_tables_are_made(tmp_path, space_file, small_disk):
    from test_tuning import tune_args

    fill(small_disk)
    output = small_disk / "out"
    output.mkdir()
    line = one_error_line(sb3_ddpg_ext(*tune_args(space_file, output), cwd=tmp_path, subprocess_=True))
    assert line.startswith(f"error: cannot write the database at the SQLite file {output / 'study.db'}: ")
