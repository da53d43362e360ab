"""
Kill-safe runs: a run killed with SIGKILL at a random point and resumed from its last checkpoint ends with weights
bit-identical to the same run uninterrupted, with identical logged noise (several envs, OU noise, a schedule).
"""

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch as th
from gymnasium.wrappers import RescaleAction
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.noise import OUNoise
from sb3_ddpg_ext.persistence.checkpoint import (
    RunCheckpointCallback,
    check_checkpoint,
    complete_checkpoints,
    continue_from_checkpoint,
    latest_checkpoint,
    load_checkpoint,
)
from sb3_ddpg_ext.run.folder import RunFolder

ENTRY = """
Pendulum-v1:
  n_timesteps: 1400
  policy: 'MlpPolicy'
  n_envs: 2
  learning_starts: 100
  batch_size: 32
  buffer_size: 5000
  noise_type: 'ornstein-uhlenbeck'
  noise_std: 0.3
  noise_schedule: 'lin_1_0.1'
  train_impl: '{impl}'
  policy_kwargs: "dict(net_arch=[32, 32])"
"""


def same_weights(a: DDPG, b: DDPG) -> bool:
    return all(th.equal(x, y) for x, y in zip(a.policy.state_dict().values(), b.policy.state_dict().values()))


def train_command(entry: Path, log_folder: Path, *extra: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "sb3_ddpg_ext.cli",
        "train",
        "--hyperparams",
        str(entry),
        "--log-folder",
        str(log_folder),
        "--save-freq",
        "200",
        "--eval-freq",
        "400",
        "--n-eval-episodes",
        "1",
        "--seed",
        "2",
        "--no-progress-bar",
        *extra,
    ]


@pytest.mark.slow
@pytest.mark.parametrize("impl", ["reference", "fast"])
def test_sigkill_at_a_random_point_then_resume_is_bit_identical(tmp_path, impl):
    entry = tmp_path / "entry.yml"
    entry.write_text(ENTRY.format(impl=impl))
    whole = subprocess.run(train_command(entry, tmp_path / "whole"), capture_output=True, text=True, timeout=300)
    assert whole.returncode == 0, whole.stderr

    run = tmp_path / "killed" / "ddpg_ext" / "Pendulum-v1_1"
    process = subprocess.Popen(train_command(entry, tmp_path / "killed"), stdout=subprocess.DEVNULL)
    # A random point: a random checkpoint among the first ones (step 200 to 1000 of 1400), then a random fraction of
    # the time to the next one, so the kill lands mid-run on a quiet machine as on a busy one
    rng = random.Random()
    target = rng.choice([200, 400, 600, 800, 1000])

    def reached() -> int:
        latest = latest_checkpoint(run / "checkpoints")
        return -1 if latest is None else int(latest.name.split("_")[1])

    deadline = time.time() + 240
    while reached() < target and process.poll() is None and time.time() < deadline:
        time.sleep(0.01)
    time.sleep(rng.uniform(0.0, 0.2))
    process.send_signal(signal.SIGKILL)
    process.wait()
    # Finished before the kill (or killed while exiting, after run.yml said completed): nothing to resume
    if process.returncode == 0 or RunFolder(run).status == "completed":
        pytest.skip("the run finished before the random kill point")
    assert RunFolder(run).status == "running" and not (run / "model.zip").exists()
    resumed = subprocess.run(
        [sys.executable, "-m", "sb3_ddpg_ext.cli", "train", "--resume", str(run), "--no-progress-bar"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert RunFolder(run).status == "completed"

    reference = DDPG.load(tmp_path / "whole" / "ddpg_ext" / "Pendulum-v1_1" / "model.zip")
    assert same_weights(reference, DDPG.load(run / "model.zip"))
    logged = [pd.read_csv(path / "progress.csv") for path in (tmp_path / "whole" / "ddpg_ext" / "Pendulum-v1_1", run)]
    columns = ["time/total_timesteps", "rollout/noise_std", "rollout/noise_scale", "train/critic_loss"]
    pd.testing.assert_frame_equal(logged[0][columns], logged[1][columns])
    evaluations = [
        np.load(path / "evaluations.npz") for path in (tmp_path / "whole" / "ddpg_ext" / "Pendulum-v1_1", run)
    ]
    np.testing.assert_array_equal(evaluations[0]["timesteps"], evaluations[1]["timesteps"])
    np.testing.assert_array_equal(evaluations[0]["results"], evaluations[1]["results"])


class StopAt(BaseCallback):
    """Stops training at a step, as a kill would (nothing is saved at that point)."""

    def __init__(self, step: int):
        super().__init__()
        self.step = step

    def _on_step(self) -> bool:
        return self.num_timesteps < self.step


def make_model(env, train_impl: str = "reference", **kwargs) -> DDPG:
    noise = OUNoise(np.zeros(1), 0.3 * np.ones(1))
    kwargs.setdefault("policy_kwargs", dict(net_arch=[16, 16]))
    return DDPG(
        "MlpPolicy",
        env,
        action_noise=noise,
        noise_schedule="lin_1_0.1",
        learning_starts=50,
        batch_size=32,
        buffer_size=2000,
        seed=3,
        train_impl=train_impl,
        **kwargs,
    )


def resume_to(path: Path, env, total: int) -> DDPG:
    """The Python API's resume: load_checkpoint, then learn the rest."""
    model, restore, _ = load_checkpoint(path, DDPG, env)
    model.learn(total - model.num_timesteps, callback=[restore], reset_num_timesteps=False)
    return model


def test_python_api_resumes_exactly(tmp_path):
    total = 600
    whole = make_model(make_vec_env("Pendulum-v1", n_envs=2, seed=1))
    whole.learn(total)
    stopped = make_model(make_vec_env("Pendulum-v1", n_envs=2, seed=1))
    stop = random.Random(0).randrange(250, 550)
    stopped.learn(total, callback=[RunCheckpointCallback(100, tmp_path / "ckpt"), StopAt(stop)])
    resumed = resume_to(tmp_path / "ckpt", make_vec_env("Pendulum-v1", n_envs=2, seed=1), total)
    assert resumed.num_timesteps == total
    assert same_weights(whole, resumed)
    # continue_from_checkpoint, deprecated, still does the same (and says what to use)
    with pytest.warns(DeprecationWarning, match="load_checkpoint"):
        again = continue_from_checkpoint(tmp_path / "ckpt", DDPG, make_vec_env("Pendulum-v1", n_envs=2, seed=1), total)
    assert same_weights(whole, again)


def test_one_rule_for_a_complete_checkpoint(tmp_path):
    """latest_checkpoint, complete_checkpoints, load_checkpoint and resume all go by check_checkpoint."""
    model = make_model(make_vec_env("Pendulum-v1", n_envs=1, seed=1))
    model.learn(300, callback=RunCheckpointCallback(100, tmp_path / "ckpt", include_replay_buffer=True))
    directory = tmp_path / "ckpt"
    assert [path.name for path in complete_checkpoints(directory)] == ["step_200", "step_100"]
    (directory / "step_200" / "replay_buffer.pkl").unlink()  # state.json says it holds one
    with pytest.raises(ValueError, match=r"replay_buffer\.pkl is missing"):
        check_checkpoint(directory / "step_200")
    assert latest_checkpoint(directory) is None  # the lenient rule (state.json alone) took it for complete
    assert [path.name for path in complete_checkpoints(directory)] == ["step_100"]
    with pytest.raises(FileNotFoundError, match="no complete checkpoint"):
        load_checkpoint(directory, DDPG, make_vec_env("Pendulum-v1", n_envs=1, seed=1))
    (directory / "latest").write_text("step_100\n")
    assert latest_checkpoint(directory) == directory / "step_100"
    (directory / "latest").write_text("../ckpt/step_100\n")  # complete, but not named as a checkpoint of this folder
    assert latest_checkpoint(directory) is None


def test_python_api_resumes_exactly_on_the_fast_path(tmp_path):
    """
    Resumed from step 500 (a fixed point: this test is deterministic), from which, when the fast path's actions were
    SB3's only to rounding (see below), the resumed run drifted by an ulp (not every resume point shows it).
    """
    total = 600
    whole = make_model(make_vec_env("Pendulum-v1", n_envs=2, seed=1), "fast")
    whole.learn(total)
    stopped = make_model(make_vec_env("Pendulum-v1", n_envs=2, seed=1), "fast")
    stopped.learn(total, callback=[RunCheckpointCallback(100, tmp_path / "ckpt"), StopAt(551)])
    resumed = resume_to(tmp_path / "ckpt", make_vec_env("Pendulum-v1", n_envs=2, seed=1), total)
    assert resumed.num_timesteps == total and resumed._fast_update is not None
    assert same_weights(whole, resumed)


# TD3's three options; a delay of 3 so that the resumed run must count its updates from the checkpoint's
TD3_KWARGS = dict(policy_kwargs=dict(net_arch=[16, 16], n_critics=2), policy_delay=3, target_policy_noise=0.2)


@pytest.mark.parametrize("impl", ["reference", "fast"])
def test_td3_settings_resume_exactly(tmp_path, impl):
    """The smoothing noise comes from torch's generator: its state is in the checkpoint (rng.pt)."""
    total = 600
    whole = make_model(make_vec_env("Pendulum-v1", n_envs=2, seed=1), impl, **TD3_KWARGS)
    whole.learn(total)
    stopped = make_model(make_vec_env("Pendulum-v1", n_envs=2, seed=1), impl, **TD3_KWARGS)
    stopped.learn(total, callback=[RunCheckpointCallback(100, tmp_path / "ckpt"), StopAt(551)])
    resumed = resume_to(tmp_path / "ckpt", make_vec_env("Pendulum-v1", n_envs=2, seed=1), total)
    assert resumed.num_timesteps == total and (resumed._fast_update is not None) == (impl == "fast")
    assert (resumed.policy_delay, resumed.target_policy_noise, resumed.critic.n_critics) == (3, 0.2, 2)
    assert same_weights(whole, resumed)


@pytest.mark.parametrize("bounds", [(-2.0, 2.0), (-0.3, 2.7)])
def test_fast_acting_is_sb3s_bit_for_bit(bounds):
    """
    A resumed process takes its first action with SB3's ``_sample_action`` (the fast update is built by the first
    ``train()``), the uninterrupted run with the fast path's ``sample_action``: the two must agree bit for bit, SB3's
    ``unscale_action``/``scale_action`` round trip included, or the resumed run drifts from there by an ulp.
    """
    rescale = dict(min_action=bounds[0], max_action=bounds[1])
    env = make_vec_env("Pendulum-v1", n_envs=2, seed=0, wrapper_class=RescaleAction, wrapper_kwargs=rescale)
    noise = NormalActionNoise(np.zeros(1), 0.3 * np.ones(1))
    model = DDPG("MlpPolicy", env, action_noise=noise, learning_starts=50, policy_kwargs=dict(net_arch=[16, 16]))
    model.learn(60)
    fast = model._fast_update
    assert fast is not None
    rng = np.random.default_rng(0)
    for i in range(200):
        model._last_obs = rng.normal(scale=3.0, size=(2, 3)).astype(np.float32)
        for action_noise in (None, noise):
            np.random.seed(i)
            ours = fast.sample_action(model.policy, model._last_obs, action_noise, 2)
            np.random.seed(i)
            sb3 = OffPolicyAlgorithm._sample_action(model, 0, action_noise, 2)
            assert ours is not None
            for a, b in zip(ours, sb3):  # the env's action and the buffer's
                assert a.dtype == b.dtype and np.array_equal(a, b)


def test_checkpoint_without_the_buffer_says_it_is_not_exact(tmp_path):
    model = make_model(make_vec_env("Pendulum-v1", n_envs=1, seed=1))
    model.learn(200, callback=RunCheckpointCallback(100, tmp_path / "ckpt", include_replay_buffer=False))
    checkpoint = latest_checkpoint(tmp_path / "ckpt")
    assert checkpoint is not None and not (checkpoint / "replay_buffer.pkl").exists()
    state = json.loads((checkpoint / "state.json").read_text())
    assert state["exact"] is False and "replay buffer" in state["not_exact_because"][0]


def test_an_env_whose_state_cannot_be_saved_is_named(tmp_path):
    pytest.importorskip("Box2D")
    env = make_vec_env("LunarLanderContinuous-v3", n_envs=1, seed=0)
    model = DDPG("MlpPolicy", env, learning_starts=10, batch_size=8, buffer_size=500, policy_kwargs=dict(net_arch=[8]))
    model.learn(120, callback=RunCheckpointCallback(50, tmp_path / "ckpt"))
    state = json.loads((latest_checkpoint(tmp_path / "ckpt") / "state.json").read_text())
    assert state["exact"] is False and "LunarLander" in " ".join(state["not_exact_because"])
    resumed = resume_to(tmp_path / "ckpt", make_vec_env("LunarLanderContinuous-v3", seed=0), 150)
    assert resumed.num_timesteps >= 150


def test_resume_refuses_a_completed_run_and_a_folder_that_is_not_a_run(tmp_path, capsys):
    from sb3_ddpg_ext.cli import main

    assert main(["train", "--resume", str(tmp_path)]) == 2
    assert "not a run folder" in capsys.readouterr().err
    folder = RunFolder(tmp_path / "run")
    folder.path.mkdir()
    folder.write_info({"status": "completed", "env_id": "Pendulum-v1"})
    assert main(["train", "--resume", str(folder.path)]) == 2
    assert "already completed" in capsys.readouterr().err
    assert os.listdir(folder.path) == ["run.yml"]
