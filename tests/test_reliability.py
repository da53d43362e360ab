"""
The bad inputs of ``docs/reliability.rst``, through the real ``sb3-ddpg-ext`` entry point: exit status 2, one line
on stderr naming the problem, no traceback, and no run folder left behind.
"""

import contextlib
import io
import pickle
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
import yaml

from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.cli import main
from sb3_ddpg_ext.common.errors import NonFiniteError
from sb3_ddpg_ext.persistence.checkpoint import latest_checkpoint
from sb3_ddpg_ext.run.folder import RunFolder


def sb3_ddpg_ext(*arguments: str, cwd: Path, subprocess_: bool = False) -> subprocess.CompletedProcess:
    """Run the command: in this process through ``main`` (what the console script calls), or as a subprocess."""
    if subprocess_:
        command = [sys.executable, "-m", "sb3_ddpg_ext.cli", *arguments]
        return subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=cwd)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main(list(arguments))
        except SystemExit as exit_:  # argparse's errors
            status = int(exit_.code or 0)
    return subprocess.CompletedProcess(arguments, status, out.getvalue(), err.getvalue())


def assert_refused(result: subprocess.CompletedProcess, *fragments: str) -> None:
    assert result.returncode == 2, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines, result.stderr
    for fragment in fragments:
        assert fragment in lines[-1], lines[-1]


def entry(tmp_path: Path, **keys) -> Path:
    values = {"n_timesteps": 200, "policy": "MlpPolicy", "learning_starts": 50, "batch_size": 16, **keys}
    path = tmp_path / "entry.yml"
    path.write_text(yaml.safe_dump({"Pendulum-v1": values}))
    return path


def train(tmp_path: Path, *arguments: str) -> subprocess.CompletedProcess:
    return sb3_ddpg_ext(
        "train", "--log-folder", str(tmp_path / "logs"), "--no-progress-bar", "--n-eval-episodes", "1", *arguments,
        cwd=tmp_path,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("arguments", "fragments"),
    [
        (["--seed", "-1"], ["--seed", "expected a non-negative integer, got -1"]),
        (["--num-threads", "0"], ["--num-threads", "got 0"]),
        (["--n-eval-episodes", "0"], ["--n-eval-episodes", "expected a positive integer, got 0"]),
        (["--n-timesteps", "0"], ["--n-timesteps", "expected a positive integer, got 0"]),
        (["--device", "nonsense"], ["unknown device 'nonsense'"]),
        (["--device", "cuda:7"], ["device 'cuda:7'"]),
        (["--preset", "nope"], ["--preset", "invalid choice"]),
        (["--save-freq", "-1"], ["--save-freq", "expected a non-negative integer, got -1"]),
    ],
)
def test_bad_arguments(tmp_path, arguments, fragments):
    assert_refused(train(tmp_path, *arguments), *fragments)
    assert not (tmp_path / "logs").exists()


def test_bad_hyperparameter_files(tmp_path):
    binary = tmp_path / "binary.yml"
    binary.write_bytes(bytes(range(256)) * 4)
    assert_refused(train(tmp_path, "--hyperparams", str(binary)), "not a text file")
    python = tmp_path / "code.py"
    python.write_text("hyperparams = {}\n")
    assert_refused(train(tmp_path, "--hyperparams", str(python)), "must be YAML")
    assert_refused(train(tmp_path, "--hyperparams", str(tmp_path / "missing.yml")), "no such hyperparameter file")
    assert not (tmp_path / "logs").exists()


def test_bad_log_folder(tmp_path):
    """Through the console entry point as a user runs it (a subprocess), like the kill test."""
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    result = sb3_ddpg_ext("train", "--log-folder", str(a_file), "--no-progress-bar", cwd=tmp_path, subprocess_=True)
    assert_refused(result, "cannot make the log folder", "is a file")


@pytest.mark.parametrize(
    ("keys", "fragments"),
    [
        ({"env_kwargs": {"bogus": 1}}, ["key 'env_kwargs'", "refuses these keyword arguments"]),
        ({"policy_kwargs": "dict(optimizer_kwargs=dict(lr=0.1))"}, ["DDPG refused the entry", "'lr'"]),
        ({"policy_kwargs": "dict(optimizer_kwargs=dict(betas=5))"}, ["DDPG refused the entry"]),
        ({"policy": "MultiInputPolicy"}, ["key 'policy'", "MultiInputPolicy is for Dict observations"]),
        ({"replay_buffer_class": "HerReplayBuffer"}, ["key 'replay_buffer_class'", "needs Dict observations"]),
        ({"tau": True}, ["key 'tau'"]),
        ({"train_impl": "bogus"}, ["key 'train_impl'"]),
        ({"learning_rate": -1.0}, ["key 'learning_rate'"]),
        ({"noise_type": "normal", "noise_std": 0.1, "noise_theta": 0.5}, ["key 'noise_theta'", "Ornstein-Uhlenbeck"]),
        ({"noise_type": "ornstein-uhlenbeck", "noise_std": 0.1, "noise_theta": -1}, ["key 'noise_theta'"]),
    ],
)
def test_entries_the_env_or_algorithm_refuse(tmp_path, keys, fragments):
    assert_refused(train(tmp_path, "--hyperparams", str(entry(tmp_path, **keys))), *fragments)
    # refused while being built, after the run folder was made: it is removed again
    assert not list((tmp_path / "logs").glob("*/*")) if (tmp_path / "logs").exists() else True


@pytest.mark.parametrize("save_path", ["/tmp/sb3_ddpg_ext_anywhere", "../../outside"])
def test_callback_paths_stay_in_the_run_folder(tmp_path, save_path):
    callback = {"stable_baselines3.common.callbacks.CheckpointCallback": {"save_freq": 100, "save_path": save_path}}
    path = entry(tmp_path, callback=[callback])
    assert_refused(train(tmp_path, "--hyperparams", str(path)), "leads outside the run folder")
    assert not Path("/tmp/sb3_ddpg_ext_anywhere").exists()


def test_relative_callback_paths_resolve_inside_the_run_folder(tmp_path):
    callback = {"stable_baselines3.common.callbacks.CheckpointCallback": {"save_freq": 100, "save_path": "saves"}}
    result = train(tmp_path, "--hyperparams", str(entry(tmp_path, callback=[callback])))
    assert result.returncode == 0, result.stderr
    run = tmp_path / "logs" / "ddpg_ext" / "Pendulum-v1_1"
    assert list((run / "saves").glob("rl_model_*_steps.zip"))
    assert not (tmp_path / "saves").exists()


def test_a_diverging_run_is_marked_failed(tmp_path):
    result = train(tmp_path, "--hyperparams", str(entry(tmp_path, learning_rate=1e37)))
    assert result.returncode == 1, result.stderr
    assert "Traceback" not in result.stderr
    folder = RunFolder(tmp_path / "logs" / "ddpg_ext" / "Pendulum-v1_1")
    assert folder.status == "failed"
    assert folder.read_info()["error"]


class NanRewardAt(gym.Wrapper):
    """Pendulum whose reward is NaN at one step."""

    def __init__(self, env: gym.Env, step: int = 150):
        super().__init__(env)
        self.nan_step, self.t = step, 0

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        self.t += 1
        return observation, float("nan") if self.t == self.nan_step else reward, terminated, truncated, info


@pytest.mark.parametrize("impl", ["fast", "reference"])
def test_a_nan_reward_stops_training_with_the_quantity_named(impl):
    model = DDPG(
        "MlpPolicy",
        NanRewardAt(gym.make("Pendulum-v1")),
        learning_starts=50,
        batch_size=16,
        policy_kwargs=dict(net_arch=[8]),
        train_impl=impl,
    )
    with pytest.raises(NonFiniteError, match=r"the reward of env 0 is nan at update \d+ \(env step 150\)"):
        model.learn(300)
    assert all(th.isfinite(param).all() for param in model.policy.parameters())


@pytest.mark.parametrize("impl", ["fast", "reference"])
def test_a_diverging_learning_rate_stops_training_with_the_quantity_named(impl):
    model = DDPG(
        "MlpPolicy", "Pendulum-v1", learning_rate=1e37, learning_starts=50, batch_size=16,
        policy_kwargs=dict(net_arch=[8]), train_impl=impl,
    )  # fmt: skip
    with pytest.raises(NonFiniteError, match=r"(loss|Q-value|weights).* at update \d+"):
        model.learn(300)


def test_check_finite_false_trains_on():
    model = DDPG(
        "MlpPolicy", NanRewardAt(gym.make("Pendulum-v1")), learning_starts=50, batch_size=16,
        policy_kwargs=dict(net_arch=[8]), check_finite=False,
    )  # fmt: skip
    model.learn(200)
    assert model.num_timesteps == 200


def test_a_diverging_run_keeps_its_last_finite_checkpoint(tmp_path):
    # The learning rates jump to 1e30 after 40% of training: the run diverges after a few finite checkpoints
    schedule = "pw_1:0.001_0.6:0.001_0.59:1e30_0:1e30"
    path = entry(tmp_path, n_timesteps=600, actor_learning_rate=schedule, critic_learning_rate=schedule)
    result = train(tmp_path, "--hyperparams", str(path), "--save-freq", "100")
    folder = RunFolder(tmp_path / "logs" / "ddpg_ext" / "Pendulum-v1_1")
    assert result.returncode == 1, result.stderr
    assert folder.status == "failed" and not folder.model_file.exists()
    error = folder.read_info()["error"]
    assert "NonFiniteError" in error and "at update" in error
    assert "the last checkpoint, finite, is" in error
    model = DDPG.load(latest_checkpoint(folder.checkpoint_dir) / "model.zip")
    assert all(th.isfinite(param).all() for param in model.policy.parameters())


def test_paths_outside_the_run_folder_with_the_flag(tmp_path):
    outside = tmp_path / "outside"
    callback = {"stable_baselines3.common.callbacks.CheckpointCallback": {"save_freq": 100, "save_path": str(outside)}}
    path = entry(tmp_path, callback=[callback])
    result = train(tmp_path, "--hyperparams", str(path), "--allow-paths-outside-run")
    assert result.returncode == 0, result.stderr
    assert list(outside.glob("rl_model_*_steps.zip"))


@pytest.mark.parametrize(
    ("change", "fragments"),
    [
        ({"seed": "__import__('os')"}, ["run.yml", "key 'seed'", "seed must be a non-negative integer"]),
        ({"seed": -3}, ["key 'seed'"]),
        ({"n_eval_episodes": 0}, ["key 'n_eval_episodes'", "at least 1"]),
        ({"checkpoint_replay_buffer": "yes"}, ["key 'checkpoint_replay_buffer'"]),
        ({"env_id": ["Pendulum-v1"]}, ["run.yml", "env_id must be an env id"]),
        ({"env_id": "Pendulum-v7"}, ["unknown env id 'Pendulum-v7'"]),
    ],
)
def test_resume_checks_the_run_folders_values(tmp_path, change, fragments):
    """A run folder is input like any file: its run.yml passes the command line's checks before anything runs."""
    folder = RunFolder(tmp_path / "run")
    folder.path.mkdir()
    folder.write_hyperparams(entry(tmp_path).read_text())
    folder.write_info({"status": "running", "env_id": "Pendulum-v1", "seed": 0, "n_eval_episodes": 1, **change})
    before = sorted(p.name for p in folder.path.iterdir())
    assert_refused(sb3_ddpg_ext("train", "--resume", str(folder.path), cwd=tmp_path), *fragments)
    assert sorted(p.name for p in folder.path.iterdir()) == before and folder.status == "running"


def test_resume_refuses_an_unreadable_checkpoint(tmp_path):
    folder = RunFolder(tmp_path / "run")
    folder.path.mkdir()
    folder.write_hyperparams(entry(tmp_path).read_text())
    folder.write_info({"status": "running", "env_id": "Pendulum-v1", "seed": 0, "n_eval_episodes": 1})
    checkpoint = folder.checkpoint_dir / "step_100"
    checkpoint.mkdir(parents=True)
    (checkpoint / "state.json").write_text("{not json")
    (folder.checkpoint_dir / "latest").write_text("step_100\n")
    assert_refused(sb3_ddpg_ext("train", "--resume", str(folder.path), cwd=tmp_path), "checkpoint cannot be read")
    assert folder.status == "running"


@pytest.mark.skipif(not Path("/proc/self/fd").is_dir(), reason="finds a descriptor's file name through /proc")
@pytest.mark.parametrize("full", ["model.zip", "vecnormalize"])
def test_compare_save_models_on_a_full_disk_leaves_no_half_file_and_marks_the_run_failed(tmp_path, monkeypatch, full):
    """SB3's TD3 ``model.zip`` and ``vecnormalize.pkl`` were written in place: a full disk left a 0-byte
    ``vecnormalize.pkl`` and ``run.yml`` "running". Each is whole or absent, and the run is marked failed."""
    from test_security import disk_full_for, leftovers

    values = {"n_timesteps": 200, "policy": "MlpPolicy", "learning_starts": 50, "batch_size": 16, "normalize": True}
    path = tmp_path / "entry.yml"
    path.write_text(yaml.safe_dump({"Pendulum-v1": {**values, "policy_kwargs": "dict(net_arch=[8])"}}))
    disk_full_for(monkeypatch, full)  # the first write to the file gets half of its data on disk, then ENOSPC
    result = sb3_ddpg_ext(
        "compare", "--env", "Pendulum-v1", "--presets", "td3", "--hyperparams", str(path), "--seeds", "1",
        "--n-timesteps", "200", "--eval-freq", "200", "--n-eval-episodes", "1", "--output", str(tmp_path / "out"),
        "--no-progress", "--save-models", "--override", "buffer_size=1000", cwd=tmp_path,
    )  # fmt: skip
    monkeypatch.undo()
    assert result.returncode == 1, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert "did not finish" in lines[-1] and "No space left on device" in result.stderr
    run = tmp_path / "out" / "runs" / "td3" / "Pendulum-v1_seed0"
    assert leftovers(run) == []
    assert not (run / "model.zip").exists()  # written last: a model.zip always has its vecnormalize.pkl
    if (run / "vecnormalize.pkl").exists():
        with open(run / "vecnormalize.pkl", "rb") as file:
            assert isinstance(pickle.load(file).obs_rms.mean, np.ndarray)  # whole
    info = yaml.safe_load((run / "run.yml").read_text())
    assert info["status"] == "failed" and "No space left on device" in info["error"]
    # the disk has room again: the rerun saves both, whole
    result = sb3_ddpg_ext(*result.args, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    from stable_baselines3 import TD3
    from stable_baselines3.common.vec_env import VecNormalize

    assert TD3.load(run / "model.zip", device="cpu").num_timesteps == 200
    with open(run / "vecnormalize.pkl", "rb") as file:
        assert isinstance(pickle.load(file), VecNormalize)
    assert yaml.safe_load((run / "run.yml").read_text())["status"] == "completed"
