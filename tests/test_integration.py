"""DDPG with SB3's machinery: HER and Dict observations, several envs, VecNormalize, callbacks, loggers, CNNs."""

from pathlib import Path

import numpy as np
import pytest
import torch as th
from conftest import SMALL
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EveryNTimesteps
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import BitFlippingEnv, FakeImageEnv, SimpleMultiObsEnv
from stable_baselines3.common.logger import configure
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

from sb3_ddpg_ext import DDPG


def test_her_with_dict_observations(tmp_path):
    env = BitFlippingEnv(n_bits=4, continuous=True, max_steps=4)
    model = DDPG(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs=dict(n_sampled_goal=2, goal_selection_strategy="future"),
        buffer_size=2_000,
        learning_starts=40,
        batch_size=32,
        policy_kwargs=SMALL,
        seed=0,
    )
    model.learn(200)
    assert model._n_updates > 0
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs)
    assert action.shape == (4,)
    model.save(tmp_path / "her")
    model.save_replay_buffer(tmp_path / "her_buffer")
    # HER needs the env at load time, as in SB3
    loaded = DDPG.load(tmp_path / "her.zip", env=env, weights_only=False)  # MultiBinary: no manifest form
    loaded.load_replay_buffer(tmp_path / "her_buffer.pkl")
    np.testing.assert_allclose(loaded.predict(obs)[0], action)
    loaded.learn(50, reset_num_timesteps=False)


def test_multi_input_policy_without_her():
    model = DDPG(
        "MultiInputPolicy",
        SimpleMultiObsEnv(random_start=False, discrete_actions=False),
        policy_kwargs=SMALL,
        buffer_size=1_000,
        batch_size=16,
        learning_starts=40,
        seed=0,
    )
    model.learn(60)
    assert model._n_updates > 0


def test_cnn_policy():
    env = FakeImageEnv(screen_height=36, screen_width=36, n_channels=1, discrete=False)
    model = DDPG(
        "CnnPolicy",
        env,
        buffer_size=200,
        batch_size=8,
        learning_starts=10,
        policy_kwargs=dict(net_arch=[16], features_extractor_kwargs=dict(features_dim=16)),
        seed=0,
    )
    model.learn(20)
    assert model._n_updates > 0


@pytest.mark.parametrize("vec_env_cls", [DummyVecEnv, SubprocVecEnv])
def test_several_envs(vec_env_cls):
    env = make_vec_env("Pendulum-v1", n_envs=2, seed=0, vec_env_cls=vec_env_cls)
    model = DDPG(
        "MlpPolicy",
        env,
        learning_starts=20,
        policy_kwargs=SMALL,
        seed=0,
        action_noise=NormalActionNoise(np.zeros(1), 0.1 * np.ones(1)),
    )
    model.learn(100)
    assert model.num_timesteps == 100
    assert model.replay_buffer.size() == 50  # 50 steps x 2 envs
    env.close()


def test_vec_normalize(tmp_path):
    env = VecNormalize(make_vec_env("Pendulum-v1", n_envs=1, seed=0), gamma=0.99)
    model = DDPG("MlpPolicy", env, learning_starts=20, policy_kwargs=SMALL, seed=0)
    model.learn(100)
    assert env.obs_rms.count > 100
    env.save(tmp_path / "vecnormalize.pkl")
    model.save(tmp_path / "m")
    env2 = VecNormalize.load(tmp_path / "vecnormalize.pkl", make_vec_env("Pendulum-v1", n_envs=1, seed=0))
    loaded = DDPG.load(tmp_path / "m.zip", env=env2)
    loaded.learn(50, reset_num_timesteps=False)


def test_callback_hooks_all_called():
    class Recorder(BaseCallback):
        def __init__(self):
            super().__init__()
            self.calls: list[str] = []

        def _on_training_start(self):
            self.calls.append("training_start")

        def _on_rollout_start(self):
            self.calls.append("rollout_start")

        def _on_step(self):
            self.calls.append("step")
            return True

        def _on_rollout_end(self):
            self.calls.append("rollout_end")

        def _on_training_end(self):
            self.calls.append("training_end")

    rec = Recorder()
    model = DDPG("MlpPolicy", "Pendulum-v1", learning_starts=10, policy_kwargs=SMALL, seed=0)
    model.learn(30, callback=[rec, EveryNTimesteps(10, CheckpointCallback(1, save_path="ckpt"))])
    assert rec.calls[0] == "training_start" and rec.calls[-1] == "training_end"
    assert rec.calls.count("step") == 30
    assert {"rollout_start", "rollout_end"} <= set(rec.calls)
    assert len(list(Path("ckpt").glob("*.zip"))) == 3  # EveryNTimesteps fired at 10, 20 and 30


def test_callback_can_stop_training():
    class StopAt(BaseCallback):
        def _on_step(self):
            return self.num_timesteps < 25

    model = DDPG("MlpPolicy", "Pendulum-v1", learning_starts=10, policy_kwargs=SMALL, seed=0)
    model.learn(1000, callback=StopAt())
    assert model.num_timesteps == 25


def test_loggers_stdout_csv_tensorboard(tmp_path, capsys):
    model = DDPG(
        "MlpPolicy",
        "Pendulum-v1",
        learning_starts=10,
        policy_kwargs=SMALL,
        seed=0,
        tensorboard_log=str(tmp_path / "tb"),
        verbose=1,
    )
    model.learn(420, log_interval=1, tb_log_name="ddpg_run")
    out = capsys.readouterr().out
    # SB3's stdout table: the "train/" group, then its keys indented
    assert "| train/" in out and "|    actor_loss" in out and "|    critic_loss" in out
    events = list((tmp_path / "tb").rglob("events.out.tfevents.*"))
    assert events, "tensorboard event file written"
    assert events[0].parent.name == "ddpg_run_1"
    # the summaries' tags are stored as plain strings in the event records
    written = b"".join(path.read_bytes() for path in events)
    for key in (b"train/actor_loss", b"train/critic_loss", b"train/q_mean", b"rollout/ep_rew_mean"):
        assert key in written, key
    model.set_logger(configure(str(tmp_path / "csv"), ["csv"]))
    model.learn(210, log_interval=1, reset_num_timesteps=False)
    assert "train/critic_loss" in (tmp_path / "csv" / "progress.csv").read_text()


def test_progress_bar(capsys):
    model = DDPG("MlpPolicy", "Pendulum-v1", learning_starts=10, policy_kwargs=SMALL, seed=0)
    model.learn(30, progress_bar=True)
    assert model.num_timesteps == 30
    assert "30/30" in capsys.readouterr().out  # the bar, drawn to the end


def test_device_auto_takes_cuda_when_available():
    model = DDPG("MlpPolicy", "Pendulum-v1", policy_kwargs=SMALL, device="auto")
    expected = "cuda" if th.cuda.is_available() else "cpu"
    assert model.device.type == expected
    assert next(model.policy.parameters()).device.type == expected
