"""
Safe by default (issue 20): what a run folder, a model file or a full disk can do through the real entry points.

Each test plants a payload that would write a sentinel file if it ran, and checks that it never appears, that the
command exits 2 with one line naming the problem, and that nothing is left half-written.
"""

import errno
import os
import pickle
import shutil
import time
import zipfile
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


# ----- weights-only loading, bounded --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_zip(tmp_path_factory):
    from sb3_ddpg_ext import DDPG

    path = tmp_path_factory.mktemp("model") / "small.zip"
    DDPG("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[8]), buffer_size=100, seed=0).save(path)
    return path


def rewrite(source: Path, target: Path, edit=None, replace: dict | None = None) -> Path:
    """A copy of a model zip with its manifest edited (``edit(manifest)``) or members replaced."""
    import json
    import zipfile

    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as new:
        for item in old.infolist():
            content = old.read(item.filename)
            if item.filename == "manifest.json" and edit is not None:
                manifest = json.loads(content)
                edit(manifest)
                content = json.dumps(manifest).encode()
            new.writestr(item.filename, (replace or {}).get(item.filename, content))
    return target


def _set(*keys_and_value):
    *keys, value = keys_and_value

    def edit(manifest):
        node = manifest
        for key in keys[:-1]:
            node = node[key]
        node[keys[-1]] = value

    return edit


HOSTILE = {
    # a few kilobytes asking for terabytes: refused before anything is allocated
    "buffer_size": (_set("arguments", "buffer_size", 10**15), "replay buffer"),
    "n_envs": (_set("n_envs", 10**12), "n_envs"),
    "net_arch": (_set("arguments", "policy_kwargs", "dict(net_arch=[100000, 100000])"), "at least"),
    "observation_space": (
        _set("observation_space", {"type": "Discrete", "n": 10**12, "start": 0}),
        "cannot rebuild|at least",
    ),
    # shapes that do not fit the weights (RuntimeError from torch)
    "shape": (_set("arguments", "policy_kwargs", "dict(net_arch=[7])"), "do not fit"),
    # numbers out of range (OverflowError), deep nesting (RecursionError), junk types
    "overflow": (
        _set("rollout", "_last_episode_starts", {"dtype": "int64", "shape": [1], "data": [2**70]}),
        r"_last_episode_starts: a value out of the range of int64",
    ),
    "nesting": (_set("arguments", "policy_kwargs", "dict(a=" * 100 + "1" + ")" * 100), "nested|not allowed"),
    "types": (_set("counters", ["not", "a", "dict"]), "counters"),
    "missing": (lambda manifest: manifest.pop("exploration"), "exploration"),
    # critics: the bound counts all of them (50 allowed by the constructor, but not held by the weights); a million is
    # refused by the constructor's own check of n_critics
    "n_critics": (_set("arguments", "policy_kwargs", "dict(net_arch=[8], n_critics=50)"), r"at least .*50 critic"),
    "n_critics_million": (
        _set("arguments", "policy_kwargs", "dict(net_arch=[8], n_critics=1000000)"),
        r"n_critics must be at most 100, got 1000000",
    ),
    "policy_delay": (_set("arguments", "policy_delay", 10**18), r"policy_delay must be at most 1000"),
    "target_policy_noise": (
        _set("arguments", "target_policy_noise", 1e300),
        r"target_policy_noise must be in \[0, 10\]",
    ),
    "target_noise_clip": (_set("arguments", "target_noise_clip", 1e300), r"target_noise_clip must be in \[0, 10\]"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_a_hostile_manifest_is_one_model_file_error(small_zip, tmp_path, case):
    from sb3_ddpg_ext import DDPG
    from sb3_ddpg_ext.persistence.manifest import ModelFileError

    edit, match = HOSTILE[case]
    path = rewrite(small_zip, tmp_path / f"{case}.zip", edit)
    assert path.stat().st_size < 64 * 1024
    with pytest.raises(ModelFileError, match=match) as caught:
        DDPG.load(path)
    assert "\n" not in str(caught.value) and str(path) in str(caught.value)


def test_many_critics_are_refused_before_anything_is_allocated(small_zip, tmp_path, monkeypatch):
    """The networks bound counts every critic, and refuses before the model is set up (a 12.8 KB zip asked for more
    than 6 GB when it counted one)."""
    from sb3_ddpg_ext import DDPG
    from sb3_ddpg_ext.persistence.manifest import ModelFileError

    def allocate(self):
        raise AssertionError("the networks were being built")

    monkeypatch.setattr(DDPG, "_setup_model", allocate)
    path = rewrite(small_zip, tmp_path / "critics.zip", _set("arguments", "policy_kwargs", "dict(n_critics=100)"))
    with pytest.raises(ModelFileError, match=r"at least \d+ parameters \(actor, 100 critic\(s\)"):
        DDPG.load(path)


def _buffer_refusal(small_zip, tmp_path) -> str:
    from sb3_ddpg_ext import DDPG
    from sb3_ddpg_ext.persistence.manifest import ModelFileError

    path = rewrite(small_zip, tmp_path / "big.zip", _set("arguments", "buffer_size", 10**13))
    with pytest.raises(ModelFileError, match="replay buffer") as caught:
        DDPG.load(path)
    return str(caught.value)


def test_the_memory_bound_is_this_machines_memory(small_zip, tmp_path, monkeypatch):
    """psutil (a dependency) reads it; without psutil, the POSIX page counts; without both, a bound said to be one."""
    import configparser

    import psutil

    from sb3_ddpg_ext.persistence import _bounds

    requires = configparser.ConfigParser()
    requires.read(Path(__file__).parents[1] / "setup.cfg")
    assert any(line.startswith("psutil>=") for line in requires["options"]["install_requires"].split())
    total = psutil.virtual_memory().total
    assert f"more than this machine's memory ({total / 2**30:.1f} GiB);" in _buffer_refusal(small_zip, tmp_path)

    def broken():
        raise OSError("cannot read /proc/meminfo")

    monkeypatch.setattr(psutil, "virtual_memory", broken)
    message = _buffer_refusal(small_zip, tmp_path)
    assert "GiB, from os.sysconf; psutil: cannot read /proc/meminfo)" in message
    monkeypatch.setattr(_bounds.os, "sysconf", lambda name: (_ for _ in ()).throw(ValueError(name)))
    message = _buffer_refusal(small_zip, tmp_path)
    assert "more than 256.0 GiB, a bound used because this machine's memory cannot be read (psutil:" in message


@pytest.mark.parametrize(
    "values, match",
    [
        ({"policy_kwargs": "dict(net_arch=[8], n_critics=1000000)"}, r"n_critics must be at most 100, got 1000000"),
        ({"policy_delay": 10**18}, r"policy_delay must be at most 1000"),
        ({"target_policy_noise": 1e300}, r"target_policy_noise must be in \[0, 10\]"),
        ({"target_noise_clip": 1e300}, r"target_noise_clip must be in \[0, 10\]"),
    ],
    ids=["n_critics", "policy_delay", "target_policy_noise", "target_noise_clip"],
)
def test_a_hyperparameter_file_cannot_ask_for_a_million_critics(tmp_path, capsys, values, match):
    """train with such an entry: exit 2, one line naming the value, nothing trained (the constructor's bounds)."""
    import re

    entry = tmp_path / "entry.yml"
    base = {"n_timesteps": 200, "policy": "MlpPolicy", "learning_starts": 50, "policy_kwargs": "dict(net_arch=[8])"}
    entry.write_text(yaml.safe_dump({"Pendulum-v1": {**base, **values}}))
    common = ["--log-folder", str(tmp_path / "logs"), "--no-progress-bar", "--n-eval-episodes", "1"]
    assert cli.main(["train", "--hyperparams", str(entry), *common]) == 2
    assert re.search(match, one_line(capsys.readouterr().err))
    assert not (tmp_path / "logs").exists()  # refused when the entry is read: not even an empty logs/ddpg_ext/
    # tune and compare refuse it the same way, before a study or an output folder exists, with no trial's traceback
    budget = ["--n-timesteps", "200", "--output", str(tmp_path / "out")]
    for command in (
        ["tune", "--env", "Pendulum-v1", "--hyperparams", str(entry), "--n-trials", "1", "--n-jobs", "1", *budget],
        ["compare", "--env", "Pendulum-v1", "--presets", "ddpg-ext", "--hyperparams", str(entry), "--seeds", "1",
         "--eval-freq", "100", "--no-progress", *budget],
    ):  # fmt: skip
        assert cli.main(command) == 2
        captured = capsys.readouterr()
        assert re.search(match, one_line(captured.err)) and "Traceback" not in captured.out + captured.err
        assert not (tmp_path / "out").exists()


def test_a_search_space_cannot_offer_a_million_critics(tmp_path, capsys):
    """A space file's choice that the constructor refuses: tune exits 2 naming the file and the key, before a study."""
    space = tmp_path / "space.yml"
    space.write_text("n_critics: {choices: [1, 1000000]}\nlearning_starts: {choices: [100]}\n")
    args = ["tune", "--env", "Pendulum-v1", "--space", str(space), "--n-trials", "2", "--n-jobs", "1",
            "--n-timesteps", "500", "--output", str(tmp_path / "out")]  # fmt: skip
    assert cli.main(args) == 2
    err = one_line(capsys.readouterr().err)
    assert "space.yml, key 'n_critics'" in err and "n_critics must be at most 100, got 1000000" in err
    assert not (tmp_path / "out").exists()


def test_a_buffer_the_file_asks_for_can_be_made_smaller(small_zip, tmp_path):
    from sb3_ddpg_ext import DDPG

    path = rewrite(small_zip, tmp_path / "big.zip", _set("arguments", "buffer_size", 10**15))
    assert DDPG.load(path, buffer_size=1000).buffer_size == 1000


def test_a_zip_bomb_of_weights_is_refused(small_zip, tmp_path, monkeypatch):
    """A tensor file that inflates a thousandfold is refused before torch reads it (the bound scaled down here)."""
    import io

    import torch as th

    from sb3_ddpg_ext import DDPG
    from sb3_ddpg_ext.persistence import manifest
    from sb3_ddpg_ext.persistence.manifest import ModelFileError

    monkeypatch.setattr(manifest, "MAX_TENSOR_SLACK", 1024)
    buffer = io.BytesIO()
    th.save({"zeros": th.zeros(2**18)}, buffer)
    path = rewrite(small_zip, tmp_path / "bomb.zip", replace={"policy.pth": buffer.getvalue()})
    with pytest.raises(ModelFileError, match="inflates"):
        DDPG.load(path)
    monkeypatch.setattr(manifest, "MAX_MANIFEST_BYTES", 100)
    with pytest.raises(ModelFileError, match="larger than"):
        DDPG.load(small_zip)


def test_hostile_model_files_through_the_commands(small_zip, tmp_path, capsys):
    """zoo enjoy of a hostile zip: exit 2, one line (train --resume: see test_resume_refuses_a_hostile_model)."""
    run = tmp_path / "logs" / "ddpg_ext" / "Pendulum-v1_1"
    run.mkdir(parents=True)
    rewrite(small_zip, run / "Pendulum-v1.zip", _set("arguments", "buffer_size", 10**15))
    capsys.readouterr()
    assert enjoy(tmp_path / "logs", True) == 2
    line = one_line(capsys.readouterr().err)
    assert "replay buffer" in line and "--unsafe-pickle" not in line  # unpickling would not help: not named
    rewrite(small_zip, run / "Pendulum-v1.zip", _set("arguments", "policy_kwargs", "dict(net_arch=[7])"))
    capsys.readouterr()
    assert enjoy(tmp_path / "logs", True) == 2
    assert "do not fit" in one_line(capsys.readouterr().err)


def short_run(tmp_path: Path, capsys, *arguments: str) -> int:
    entry = tmp_path / "entry.yml"
    values = {"n_timesteps": 200, "policy": "MlpPolicy", "learning_starts": 50, "batch_size": 16}
    entry.write_text(yaml.safe_dump({"Pendulum-v1": {**values, "policy_kwargs": "dict(net_arch=[8])"}}))
    common = ["--log-folder", str(tmp_path / "logs"), "--no-progress-bar", "--n-eval-episodes", "1"]
    status = cli.main(["train", "--hyperparams", str(entry), *common, *arguments])
    capsys.readouterr()
    return status


@pytest.mark.parametrize(
    "edit, match",
    [
        (_set("arguments", "buffer_size", 10**15), "replay buffer"),
        (_set("arguments", "policy_kwargs", "dict(net_arch=[7])"), "do not fit"),
    ],
    ids=["buffer", "shape"],
)
def test_resume_refuses_a_hostile_model(tmp_path, capsys, edit, match):
    """train --resume of a checkpoint whose model.zip asks too much: exit 2, one line, the folder as it was."""
    from sb3_ddpg_ext.run.folder import RunFolder

    assert short_run(tmp_path, capsys, "--save-freq", "100") == 0
    folder = RunFolder(next((tmp_path / "logs" / "ddpg_ext").iterdir()))
    folder.update_info(status="running")
    checkpoint = folder.checkpoint_dir / (folder.checkpoint_dir / "latest").read_text().strip()
    model = checkpoint / "model.zip"
    rewrite(model, tmp_path / "hostile.zip", edit).replace(model)
    before = {path: path.read_bytes() for path in folder.path.rglob("*") if path.is_file()}
    assert cli.main(["train", "--resume", str(folder.path), "--no-progress-bar"]) == 2
    assert match in one_line(capsys.readouterr().err)
    assert {path: path.read_bytes() for path in folder.path.rglob("*") if path.is_file()} == before


# ----- full disk ----------------------------------------------------------------------------------------------------
class _FullFile:
    """A file on a full disk: the first write gets half of its data on disk, then ENOSPC."""

    def __init__(self, file):
        self._file = file

    def write(self, data):
        self._file.write(data[: len(data) // 2])
        self._file.flush()
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def __getattr__(self, name):
        return getattr(self._file, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        self._file.close()

    def __iter__(self):
        return iter(self._file)


def disk_full_for(monkeypatch, *names: str) -> None:
    """Writes to the files whose name contains one of ``names`` (their temporary files too) fail with ENOSPC, whether
    they are opened by name (``open``, ``Path.open``: SB3's and NumPy's writes) or from a descriptor (``os.fdopen``)."""
    import builtins
    import io
    import pathlib

    def hit(name, mode) -> bool:
        return any(char in str(mode) for char in "wax+") and any(part in Path(str(name)).name for part in names)

    real_open, real_path_open, real_fdopen = builtins.open, pathlib.Path.open, os.fdopen

    def fake_open(file, mode="r", *args, **kwargs):
        handle = real_open(file, mode, *args, **kwargs)
        return _FullFile(handle) if isinstance(file, (str, os.PathLike)) and hit(file, mode) else handle

    def fake_path_open(self, mode="r", *args, **kwargs):
        handle = real_path_open(self, mode, *args, **kwargs)
        return _FullFile(handle) if hit(self, mode) else handle

    def fake_fdopen(fd, mode="r", *args, **kwargs):
        handle = real_fdopen(fd, mode, *args, **kwargs)
        return _FullFile(handle) if hit(os.readlink(f"/proc/self/fd/{fd}"), mode) else handle

    monkeypatch.setattr(builtins, "open", fake_open)
    monkeypatch.setattr(io, "open", fake_open)
    monkeypatch.setattr(pathlib.Path, "open", fake_path_open)
    monkeypatch.setattr(os, "fdopen", fake_fdopen)


def leftovers(folder: Path) -> list[Path]:
    return [path for path in folder.rglob("*") if path.name.startswith(".") or ".tmp" in path.name]


@pytest.mark.skipif(not Path("/proc/self/fd").is_dir(), reason="finds a descriptor's file name through /proc")
@pytest.mark.parametrize(
    "names, arguments",
    [
        (("model.zip",), []),
        (("evaluations",), ["--eval-freq", "100"]),
        (("best_model",), ["--eval-freq", "100"]),
        (("model.zip", "run.yml"), []),  # run.yml's write fails too, once the run has begun
    ],
    ids=["model", "evaluations", "best-model", "model-and-run.yml"],
)
def test_a_full_disk_leaves_no_half_file_and_marks_the_run_failed(tmp_path, capsys, monkeypatch, names, arguments):
    entry = tmp_path / "entry.yml"
    values = {"n_timesteps": 200, "policy": "MlpPolicy", "learning_starts": 50, "batch_size": 16}
    entry.write_text(yaml.safe_dump({"Pendulum-v1": {**values, "policy_kwargs": "dict(net_arch=[8])"}}))
    disk_full_for(monkeypatch, *[name for name in names if name != "run.yml"])
    if "run.yml" in names:
        from sb3_ddpg_ext.run.folder import RunFolder

        write_info = RunFolder.write_info

        def full_disk_once_running(folder, info):
            if info.get("status") != "running":
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            write_info(folder, info)

        monkeypatch.setattr(RunFolder, "write_info", full_disk_once_running)
    common = ["--log-folder", str(tmp_path / "logs"), "--no-progress-bar", "--n-eval-episodes", "1"]
    status = cli.main(["train", "--hyperparams", str(entry), "--eval-freq", "-1", *common, *arguments])
    monkeypatch.undo()
    line = one_line(capsys.readouterr().err)
    assert status == 1 and "No space left on device" in line
    run = next((tmp_path / "logs" / "ddpg_ext").iterdir())
    assert leftovers(run) == []
    assert not (run / "model.zip").exists()
    info = yaml.safe_load((run / "run.yml").read_text())  # whole either way
    if "run.yml" in names:
        assert info["status"] == "running" and "could not be marked failed" in line
    else:
        assert info["status"] == "failed" and "No space left" in info["error"]
    for name in ("evaluations.npz", "best_model.zip"):
        if (run / name).exists():  # from an earlier evaluation: whole
            zipfile.ZipFile(run / name).testzip()


def test_tunes_plots_on_a_full_disk_leave_no_half_file(tmp_path, monkeypatch):
    """The plotly library beside the HTML plots: written whole or not at all, and a half one is replaced."""
    import plotly.graph_objects as go

    from sb3_ddpg_ext.tuning.export import PLOTLY_JS, _write_html

    figure = go.Figure(go.Scatter(x=[0, 1], y=[1, 0]))
    disk_full_for(monkeypatch, PLOTLY_JS)
    with pytest.raises(OSError, match="No space left"):
        _write_html(figure, tmp_path / "history.html")
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == []
    (tmp_path / PLOTLY_JS).write_text("half a library")  # as plotly's own write_html left it
    _write_html(figure, tmp_path / "history.html")
    assert (tmp_path / PLOTLY_JS).stat().st_size > 1_000_000 and (tmp_path / "history.html").is_file()
    assert leftovers(tmp_path) == []


def test_a_corrupt_zip_member_is_one_model_file_error(small_zip, tmp_path):
    from sb3_ddpg_ext import DDPG
    from sb3_ddpg_ext.persistence.manifest import ModelFileError

    data = bytearray(small_zip.read_bytes())
    with zipfile.ZipFile(small_zip) as archive:
        info = archive.getinfo("policy.pth")
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    for offset in range(start + 10, start + min(info.compress_size, 200)):
        data[offset] ^= 0xFF  # the deflated stream garbled
    path = tmp_path / "corrupt.zip"
    path.write_bytes(bytes(data))
    with pytest.raises(ModelFileError, match=r"corrupt|readable|cannot be read") as caught:
        DDPG.load(path)
    assert "\n" not in str(caught.value)


def test_a_full_disk_at_the_start_leaves_no_run_folder(tmp_path, capsys, monkeypatch):
    entry = tmp_path / "entry.yml"
    entry.write_text(yaml.safe_dump({"Pendulum-v1": {"n_timesteps": 200, "policy": "MlpPolicy"}}))
    disk_full_for(monkeypatch, "run.yml")
    status = cli.main(["train", "--hyperparams", str(entry), "--log-folder", str(tmp_path / "logs")])
    monkeypatch.undo()
    assert status == 1 and "cannot begin the run" in one_line(capsys.readouterr().err)
    assert list((tmp_path / "logs" / "ddpg_ext").iterdir()) == []
