"""
Inputs that gave tracebacks or passed silently, each through the real entry point (``sb3_ddpg_ext.cli.main``): exit
status 2, one line on stderr naming the problem, nothing written (the working folder holds what it held before).
"""

import uuid
from pathlib import Path

import numpy as np
import pytest
import yaml
from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit
from test_compare import TINY_OVERRIDES
from test_reliability import assert_refused, sb3_ddpg_ext
from test_tuning import PG_URL, TINY_SPACE, postgres  # noqa: F401 (the fixture)

from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.common.constants import MAX_BUFFER_SIZE


def contents(root):
    return sorted(str(path.relative_to(root)) for path in root.rglob("*"))


@pytest.fixture
def work(tmp_path):
    """The working folder, with a tiny space file and a file that is not a database."""
    (tmp_path / "space.yml").write_text(TINY_SPACE)
    (tmp_path / "notdb.db").write_text("this is not an SQLite database\n" * 4)
    return tmp_path


def tune(*extra: str, space: str = "space.yml") -> list[str]:
    return [
        "tune", "--env", "Pendulum-v1", "--n-trials", "1", "--n-timesteps", "400", "--space", space,
        "--eval-freq", "200", "--n-eval-episodes", "1", "--no-progress-bar", *extra,
    ]  # fmt: skip


def compare(*extra: str, env=("Pendulum-v1",), steps=("300",)) -> list[str]:
    return [
        "compare", "--env", *env, "--presets", "ddpg-ext", "--seeds", "1", "--n-timesteps", *steps,
        "--eval-freq", "300", "--output", "out", "--no-progress", *extra,
    ]  # fmt: skip


def refused_and_nothing_written(work, arguments, *fragments):
    before = contents(work)
    assert_refused(sb3_ddpg_ext(*arguments, cwd=work), *fragments)
    assert contents(work) == before


@pytest.mark.parametrize(
    ("storage", "fragments"),
    [
        ("postgresql://u@127.0.0.1:99999/db", ["bad storage URL", "Port out of range"]),
        ("postgresql://postgres@127.0.0.1:5499/test", ["cannot reach the database at 127.0.0.1:5499"]),
        ("sqlite:///notdb.db", ["'notdb.db' is not an SQLite database"]),
        ("sqlite:///:memory:", ["in-memory SQLite database", "cannot share"]),
        ("sqlite://", ["in-memory SQLite database"]),
    ],
)
@pytest.mark.parametrize("command", ["tune", "compare"])
def test_storages_that_cannot_be_used(work, storage, fragments, command, monkeypatch):
    monkeypatch.chdir(work)
    arguments = tune("--storage", storage, "--output", "out") if command == "tune" else compare("--storage", storage)
    refused_and_nothing_written(work, arguments, *fragments)


@pytest.mark.parametrize("name", ["../../x", "a/b", "x" * 600, ".hidden", "..", ""])
@pytest.mark.parametrize("command", ["tune", "compare"])
def test_study_names_are_a_safe_pattern(work, name, command, monkeypatch):
    monkeypatch.chdir(work)
    arguments = tune("--study-name", name) if command == "tune" else compare("--study-name", name)
    refused_and_nothing_written(work, arguments, "bad study name")


def test_a_600_character_study_name_on_postgresql(work, monkeypatch, postgres):  # noqa: F811
    monkeypatch.chdir(work)
    name = f"long-{uuid.uuid4().hex[:8]}-" + "x" * 600
    postgres.append(name[:500])
    refused_and_nothing_written(
        work, tune("--storage", PG_URL, "--study-name", name, "--output", "out"), "bad study name"
    )


def test_deeply_nested_yaml_is_refused(work, monkeypatch):
    monkeypatch.chdir(work)
    (work / "deep.yml").write_text("Pendulum-v1:\n  policy_kwargs: " + "[" * 5000 + "]" * 5000 + "\n")
    (work / "deep_space.yml").write_text("net_arch: {choices: " + "[" * 5000 + "]" * 5000 + "}\n")
    (work / "deep_blocks.yml").write_text(
        "".join(" " * i + f"k{i}:\n" for i in range(0, 400, 2)) + " " * 400 + "v: 1\n"
    )
    train = ["train", "--log-folder", "logs", "--no-progress-bar"]
    refused_and_nothing_written(work, [*train, "--hyperparams", "deep.yml"], "deep.yml", "nested deeper than")
    refused_and_nothing_written(work, [*train, "--hyperparams", "deep_blocks.yml"], "nested deeper than")
    refused_and_nothing_written(work, tune("--output", "out", space="deep_space.yml"), "nested deeper than")


@pytest.mark.parametrize(
    "space", ["buffer_size: {choices: [1000000000000]}", "buffer_size: {low: 1000, high: 1000000000000}"]
)
def test_a_buffer_the_constructor_refuses_is_refused_in_a_space(work, monkeypatch, space):
    monkeypatch.chdir(work)
    (work / "big.yml").write_text(space + "\nlearning_starts: {choices: [100]}\n")
    arguments = tune("--output", "out", space="big.yml")
    refused_and_nothing_written(work, arguments, "key 'buffer_size'", f"at most {MAX_BUFFER_SIZE}")


@pytest.mark.parametrize("value", ["[1, 2]", "abc", "5"])
def test_env_kwargs_of_the_wrong_type(work, monkeypatch, value):
    monkeypatch.chdir(work)
    refused_and_nothing_written(work, compare("--override", f"env_kwargs={value}"), "key 'env_kwargs'", "mapping")
    (work / "entry.yml").write_text(f"Pendulum-v1:\n  n_timesteps: 100\n  policy: MlpPolicy\n  env_kwargs: {value}\n")
    train = ["train", "--log-folder", "logs", "--no-progress-bar", "--hyperparams", "entry.yml"]
    refused_and_nothing_written(work, train, "key 'env_kwargs'", "mapping")


def test_compare_refuses_a_discrete_env_up_front(work, monkeypatch):
    monkeypatch.chdir(work)
    refused_and_nothing_written(work, compare(env=("CartPole-v1",)), "CartPole-v1", "Discrete(2)")


def test_compare_refuses_a_repeated_env(work, monkeypatch):
    monkeypatch.chdir(work)
    arguments = compare(env=("Pendulum-v1", "Pendulum-v1"), steps=("300", "600"))
    refused_and_nothing_written(work, arguments, "--env repeats Pendulum-v1")


def test_numpy_integers_are_accepted_where_integers_are_meant():
    model = DDPG("MlpPolicy", "Pendulum-v1", train_freq=np.int64(2), seed=np.int64(0), buffer_size=np.int64(1000))
    assert model.train_freq == TrainFreq(2, TrainFrequencyUnit.STEP) and type(model.train_freq.frequency) is int
    assert model.seed == 0 and type(model.seed) is int
    model = DDPG("MlpPolicy", "Pendulum-v1", train_freq=(np.int32(3), "episode"), buffer_size=1000)
    assert model.train_freq == TrainFreq(3, TrainFrequencyUnit.EPISODE)


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"train_freq": True}, TypeError, "train_freq must be an integer, got True"),
        ({"train_freq": 0}, ValueError, "train_freq must be at least 1"),
        ({"train_freq": (2, "minute")}, ValueError, "unit must be 'step' or 'episode'"),
        ({"seed": True}, TypeError, "seed must be a non-negative integer or None, got True"),
        ({"seed": -1}, ValueError, "seed must be at least 0"),
    ],
)
def test_bad_integers_are_refused_by_the_constructor(kwargs, error, message):
    with pytest.raises(error, match=message):
        DDPG("MlpPolicy", "Pendulum-v1", **kwargs)


@pytest.mark.parametrize(
    ("value", "fragment"),
    [("{g: abc}", "fails on its first step: TypeError"), ("{render_mode: 5}", "cannot be made from the entry")],
)
def test_env_kwargs_values_the_env_cannot_run_with(work, monkeypatch, value, fragment):
    """Values the env's constructor takes and fails on later: refused before a run folder exists, not by the run."""
    monkeypatch.chdir(work)
    refused_and_nothing_written(work, compare("--override", f"env_kwargs={value}"), "key 'env_kwargs'", fragment)
    (work / "entry.yml").write_text(f"Pendulum-v1:\n  n_timesteps: 100\n  policy: MlpPolicy\n  env_kwargs: {value}\n")
    train = ["train", "--log-folder", "logs", "--no-progress-bar", "--hyperparams", "entry.yml"]
    refused_and_nothing_written(work, train, "key 'env_kwargs'", fragment)
    refused_and_nothing_written(
        work, tune("--hyperparams", "entry.yml", "--output", "out"), "key 'env_kwargs'", fragment
    )


# ----- issue 28: silent or misleading ---------------------------------------------------------------------------
def test_a_variant_or_an_override_cannot_change_a_comparisons_budget(work, monkeypatch):
    """A variant's n_timesteps was recorded in the cell's entry while the run trained --n-timesteps: refused."""
    monkeypatch.chdir(work)
    (work / "variants.yml").write_text("short:\n  n_timesteps: 100\nplain:\n  noise_std: 0.2\n")
    arguments = compare("--variants", "variants.yml")
    arguments[arguments.index("ddpg-ext")] = "ddpg-ext@short,ddpg-ext@plain"
    refused_and_nothing_written(work, arguments, "variant 'short' sets n_timesteps", "--n-timesteps")
    refused_and_nothing_written(work, compare("--override", "n_timesteps=100"), "--override n_timesteps")


@pytest.mark.parametrize("save_path", ["/tmp/sb3_ddpg_ext_compare_anywhere", "../../outside", "a/../../../x"])
def test_compare_refuses_a_callback_outside_the_run_folder_before_anything_runs(work, monkeypatch, save_path):
    """Refused when the grid is built (exit 2, no study, no run folder), not by the worker mid-grid (exit 1)."""
    monkeypatch.chdir(work)
    callback = {"stable_baselines3.common.callbacks.CheckpointCallback": {"save_freq": 100, "save_path": save_path}}
    (work / "variants.yml").write_text(yaml.safe_dump({"ckpt": {"callback": [callback]}}))
    arguments = compare("--variants", "variants.yml")
    arguments[arguments.index("ddpg-ext")] = "ddpg-ext,ddpg-ext@ckpt"
    refused_and_nothing_written(work, arguments, "CheckpointCallback's save_path", "leads outside the run folder")
    assert not Path("/tmp/sb3_ddpg_ext_compare_anywhere").exists()


def test_compare_runs_a_callback_inside_the_run_folder(work, monkeypatch):
    monkeypatch.chdir(work)
    callback = {"stable_baselines3.common.callbacks.CheckpointCallback": {"save_freq": 150, "save_path": "ckpt"}}
    (work / "variants.yml").write_text(yaml.safe_dump({"ckpt": {"callback": [callback]}}))
    arguments = compare("--variants", "variants.yml", *TINY_OVERRIDES)
    arguments[arguments.index("ddpg-ext")] = "ddpg-ext@ckpt"
    result = sb3_ddpg_ext(*arguments, cwd=work)
    assert result.returncode == 0, result.stderr
    assert list((work / "out" / "runs" / "ddpg-ext@ckpt" / "Pendulum-v1_seed0" / "ckpt").glob("*.zip"))


TD3_SPACE = TINY_SPACE + "policy_delay: {choices: [2]}\ntarget_policy_noise: {choices: [0.2]}\ntarget_noise_clip: {}\n"


def test_a_td3_space_is_probed_with_its_own_values(work, monkeypatch):
    """target_noise_clip was probed with the default space's target_policy_noise (0.1): "0.1 is not one of the
    choices [0.2]". The probe takes the given space's values, and the search runs."""
    monkeypatch.chdir(work)
    (work / "td3.yml").write_text(TD3_SPACE)
    arguments = tune("--output", "out", "--seeds-per-trial", "1", "--final-seeds", "0", space="td3.yml")
    result = sb3_ddpg_ext(*arguments, "--sampler", "random", "--pruner", "none", cwd=work)
    assert result.returncode == 0, result.stderr
    best = yaml.safe_load((work / "out" / "best_hyperparams.yml").read_text())
    (entry,) = [value for key, value in best.items() if isinstance(value, dict)]
    assert entry["target_policy_noise"] == 0.2 and entry["target_noise_clip"] in (0.3, 0.5, 1.0)
    # the probe still tries every value: a clip the entry's checks refuse is refused, naming it
    (work / "bad.yml").write_text(TD3_SPACE.replace("target_noise_clip: {}", "target_noise_clip: {choices: [-1.0]}"))
    arguments = tune("--output", "out2", space="bad.yml")
    refused_and_nothing_written(work, arguments, "target_noise_clip must be non-negative")
