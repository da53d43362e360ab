"""
Safe by default (issue 20): what a run folder, a model file or a full disk can do through the real entry points.

Each test plants a payload that would write a sentinel file if it ran, and checks that it never appears, that the
command exits 2 with one line naming the problem, and that nothing is left half-written.
"""

import pickle
import shutil
import time
from pathlib import Path

import pytest
import yaml

from sb3_ddpg_ext import cli

pytest.importorskip("rl_zoo3")

from sb3_ddpg_ext import zoo


def one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    return lines[0]


# ----- zoo enjoy: the run folder's config.yml and args.yml ----------------------------------------------------------
@pytest.fixture(scope="module")
def zoo_run(tmp_path_factory):
    """A run folder the Zoo's train wrote (ddpg_ext, Pendulum-v1, a few steps)."""
    root = tmp_path_factory.mktemp("zoo")
    logs = root / "logs"
    arguments = ["train", "-f", str(logs), "-n", "50", "--eval-freq", "-1", "--env", "Pendulum-v1"]
    assert zoo.main([*arguments, "-params", "policy_kwargs:dict(net_arch=[8])", "learning_starts:10"]) == 0
    return logs


@pytest.fixture
def run_folder(zoo_run, tmp_path):
    logs = tmp_path / "logs"
    shutil.copytree(zoo_run, logs)
    stats = logs / "ddpg_ext" / "Pendulum-v1_1" / "Pendulum-v1"
    assert (stats / "config.yml").is_file() and (stats / "args.yml").is_file()
    return logs, stats


def enjoy(logs: Path, via_cli: bool, *extra: str) -> int:
    arguments = ["enjoy", "--env", "Pendulum-v1", "-f", str(logs), "--no-render", "-n", "5", *extra]
    return cli.main(["zoo", *arguments]) if via_cli else zoo.main(arguments)


def plant(path: Path, **values) -> None:
    """Rewrite a run folder's YAML file (as the Zoo wrote it) with some values replaced, as plain YAML."""
    from sb3_ddpg_ext.zoo.checks import _ZooYamlLoader

    content = dict(yaml.load(path.read_text(), Loader=_ZooYamlLoader))
    content.update(values)
    path.write_text(yaml.safe_dump(content))


PLANTS = {
    # The Zoo eval()s a string normalize (rl_zoo3.utils.get_saved_hyperparams)
    "normalize": lambda sentinel: f"__import__('os').system('touch {sentinel}')",
    # ...and imports and calls env_wrapper / vec_env_wrapper with the kwargs given (pydoc.pipepager runs a command)
    "env_wrapper": lambda sentinel: [{"pydoc.pipepager": {"cmd": f"touch {sentinel}"}}],
    "vec_env_wrapper": lambda sentinel: [{"pydoc.pipepager": {"cmd": f"touch {sentinel}"}}],
}


@pytest.mark.parametrize("via_cli", [False, True], ids=["python-m", "sb3-ddpg-ext"])
@pytest.mark.parametrize("key", sorted(PLANTS))
def test_enjoy_refuses_a_config_value_the_zoo_would_eval_or_call(run_folder, capsys, key, via_cli):
    logs, stats = run_folder
    sentinel = logs.parent / "SENTINEL"
    plant(stats / "config.yml", **{key: PLANTS[key](sentinel)})
    capsys.readouterr()
    assert enjoy(logs, via_cli) == 2
    line = one_line(capsys.readouterr().err)
    assert "config.yml" in line and f"key '{key}'" in line and "--unsafe-pickle" in line
    assert not sentinel.exists()


@pytest.mark.parametrize("key", sorted(PLANTS))
def test_the_payloads_do_run_when_the_folder_is_trusted(run_folder, capsys, key):
    """The reproduction: with --unsafe-pickle (the folder trusted, no checks) the Zoo runs each of them."""
    logs, stats = run_folder
    sentinel = logs.parent / "SENTINEL"
    plant(stats / "config.yml", **{key: PLANTS[key](sentinel)})
    try:
        enjoy(logs, False, "--unsafe-pickle")
    except Exception:  # what the Zoo does after the payload ran (pipepager returns None, not an env...)
        pass
    for _ in range(50):  # pipepager's shell runs beside the Zoo, which fails on what it returns
        if sentinel.exists():
            break
        time.sleep(0.1)
    assert sentinel.exists()


@pytest.mark.parametrize(
    "values",
    [
        {"env_wrapper": "gymnasium.wrappers.NotAWrapper"},
        {"env_wrapper": "os.system"},
        {"vec_env_wrapper": "gymnasium.wrappers.TimeLimit"},  # a gym wrapper is not a VecEnvWrapper
        {"normalize": "dict(norm_obs=nn.ReLU)"},  # safe_eval reads it, but the Zoo's eval would look nn up
        {"normalize": "dict(no_such_argument=True)"},
        {"normalize": 3},
        {"frame_stack": "4"},
        {"replay_buffer_class": 7},
        {"env_kwargs": "dict(g=9.81)"},
    ],
    ids=lambda values: "-".join(map(str, values.items())),
)
def test_enjoy_checks_every_value_it_uses(run_folder, capsys, values):
    logs, stats = run_folder
    plant(stats / "config.yml", **values)
    capsys.readouterr()
    assert enjoy(logs, False) == 2
    line = one_line(capsys.readouterr().err)
    assert f"key '{next(iter(values))}'" in line


def test_enjoy_checks_args_yml_and_the_command_line(run_folder, capsys):
    logs, stats = run_folder
    original = (stats / "args.yml").read_text()
    plant(stats / "args.yml", env_kwargs=[1, 2])
    capsys.readouterr()
    assert enjoy(logs, False) == 2
    line = one_line(capsys.readouterr().err)
    assert "args.yml" in line and "env_kwargs" in line
    (stats / "args.yml").write_text(original)
    sentinel = logs.parent / "SENTINEL"
    assert enjoy(logs, False, "--env-kwargs", f"g:__import__('os').system('touch {sentinel}')") == 2
    assert "--env-kwargs" in one_line(capsys.readouterr().err)
    assert not sentinel.exists()


def test_enjoy_runs_a_clean_run_folder(run_folder, capsys):
    """The Zoo's own files pass the checks, with a plain normalize and an allowed wrapper."""
    logs, stats = run_folder
    plant(
        stats / "config.yml",
        normalize="dict(norm_obs=True, norm_reward=False)",
        env_wrapper=[{"gymnasium.wrappers.TimeLimit": {"max_episode_steps": 20}}],
    )
    capsys.readouterr()
    with pytest.raises(ValueError, match=r"vecnormalize\.pkl"):  # checks passed: the Zoo's own missing-file error
        enjoy(logs, False)


def test_plot_from_file_needs_unsafe_pickle(tmp_path, capsys):
    sentinel = tmp_path / "SENTINEL"

    class Payload:
        def __reduce__(self):
            return (Path.touch, (sentinel,))

    results = tmp_path / "results.pkl"
    results.write_bytes(pickle.dumps({"results_table": Payload()}))
    for argv in (["zoo", "plot_from_file", "-i", str(results)], ["zoo", "plot_from_file", "-i", str(results)[:-4]]):
        assert cli.main(argv) == 2
        line = one_line(capsys.readouterr().err)
        assert "unpickles" in line and "--unsafe-pickle" in line
    assert not sentinel.exists()
