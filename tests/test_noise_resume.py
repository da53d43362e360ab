"""Saving and loading the exploration noise: resumed runs continue the noise exactly (issue 3).

The env, the replay buffer (not saved by ``model.save``) and the policy also shape the actions, so these tests
compare what the noise itself produces: the scale and the value of every draw, recorded by the noise.
"""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.callbacks import BaseCallback

import sb3_ddpg_ext.noise
from sb3_ddpg_ext import DDPG, AdaptiveParamNoise, GaussianNoise, LinearSchedule, OUNoise
from sb3_ddpg_ext.noise.exploration import ExplorationController

DATA = Path(__file__).parent / "data"

EPISODE = 20  # steps per episode


# The Recording noises are classes of these tests: a manifest cannot record them, so their files load with
# weights_only=False (unpickled: our own files)
class RecordingOUNoise(OUNoise):
    """OU noise that records (scale, value) of each draw; the record is saved with the model."""

    def __call__(self) -> np.ndarray:
        value = super().__call__()
        self.__dict__.setdefault("record", []).append((self.scale, value.copy()))
        return value


class RecordingGaussianNoise(GaussianNoise):
    def __call__(self) -> np.ndarray:
        value = super().__call__()
        self.__dict__.setdefault("record", []).append((self.scale, value.copy()))
        return value


class SaveAndStop(BaseCallback):
    """Save the model when it reaches ``at`` steps (as SB3's CheckpointCallback would), then stop the run."""

    def __init__(self, at: int, path: str):
        super().__init__()
        self.at, self.path = at, path

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.at:
            self.model.save(self.path)
            return False
        return True


def make_env(n_envs: int = 1):
    from stable_baselines3.common.env_util import make_vec_env

    return make_vec_env(lambda: gym.make("Pendulum-v1", max_episode_steps=EPISODE), n_envs=n_envs)


def make_model(noise_cls, n_envs: int = 1, seed: int = 0, **kwargs) -> DDPG:
    noise = noise_cls(np.zeros(1), 0.3, n_envs=n_envs)
    return DDPG(
        "MlpPolicy",
        make_env(n_envs),
        action_noise=noise,
        noise_schedule=kwargs.pop("noise_schedule", "lin_1_0.1"),
        learning_starts=15,
        batch_size=16,
        policy_kwargs=dict(net_arch=[16, 16]),
        seed=seed,
        **kwargs,
    )


def assert_same_record(a, b):
    assert len(a) == len(b)
    for (scale_a, value_a), (scale_b, value_b) in zip(a, b):
        assert scale_a == scale_b
        np.testing.assert_array_equal(value_a, value_b)


@pytest.mark.parametrize(
    "noise_cls, n_envs",
    [(RecordingOUNoise, 1), (RecordingOUNoise, 2), (RecordingGaussianNoise, 1)],
    ids=["ou", "ou-2envs", "gaussian"],
)
def test_checkpoint_at_n_then_m_more_equals_n_plus_m(tmp_path, noise_cls, n_envs):
    """Run of N + M steps interrupted at N (saved as a checkpoint), loaded, continued for M: same noise."""
    n, m = 3 * EPISODE * n_envs, 2 * EPISODE * n_envs  # N at an episode end of every env
    path = str(tmp_path / "checkpoint.zip")

    uninterrupted = make_model(noise_cls, n_envs)
    uninterrupted.learn(n + m)

    interrupted = make_model(noise_cls, n_envs)
    interrupted.learn(n + m, callback=SaveAndStop(n, path))
    resumed = DDPG.load(path, env=make_env(n_envs), weights_only=False)
    assert resumed.action_noise.scale == pytest.approx(1 - 0.9 * (n - n_envs) / (n + m))  # the scale it was saved at
    resumed.learn(m, reset_num_timesteps=False)

    steps = (n + m) // n_envs
    assert len(uninterrupted.action_noise.record) == steps
    assert_same_record(resumed.action_noise.record, uninterrupted.action_noise.record)
    # and the schedule really moved: from 1 to 0.1 over N + M steps
    scales = [scale for scale, _ in uninterrupted.action_noise.record]
    assert scales[0] == 1.0 and scales[-1] == pytest.approx(1 - 0.9 * (n + m - n_envs) / (n + m))
    generators = resumed.action_noise.generator, uninterrupted.action_noise.generator
    assert generators[0].bit_generator.state == generators[1].bit_generator.state


def test_learn_save_load_learn_equals_learn_learn(tmp_path):
    """learn(N); save; load; learn(M, reset_num_timesteps=False) gives the noise of learn(N); learn(M, False)."""
    # N at an episode end: loading resets the env, so only then do both runs start an episode at step N
    n, m = 3 * EPISODE, 30
    straight = make_model(RecordingOUNoise, noise_schedule="cos_1_0.2")
    straight.learn(n)
    straight.learn(m, reset_num_timesteps=False)

    first = make_model(RecordingOUNoise, noise_schedule="cos_1_0.2")
    first.learn(n)
    first.save(tmp_path / "model.zip")
    second = DDPG.load(tmp_path / "model.zip", env=make_env(), weights_only=False)
    assert str(second.exploration.schedule) == "cos_1_0.2"
    second.learn(m, reset_num_timesteps=False)

    assert_same_record(second.action_noise.record, straight.action_noise.record)
    # In the second call progress_remaining runs from 1 - N / (N + M), not from 1
    scale_at_second_call = straight.action_noise.record[n][0]
    assert scale_at_second_call == pytest.approx(straight.exploration.schedule(1 - n / (n + m)))


def test_saved_noise_parameters_state_and_generator(tmp_path):
    model = make_model(RecordingOUNoise)
    model.learn(37)
    model.save(tmp_path / "model.zip")
    loaded = DDPG.load(tmp_path / "model.zip", weights_only=False)
    saved, restored = model.action_noise, loaded.action_noise
    assert type(restored) is RecordingOUNoise
    assert (restored.theta, restored.dt, restored.scale, restored.n_envs) == (
        saved.theta,
        saved.dt,
        saved.scale,
        saved.n_envs,
    )
    np.testing.assert_array_equal(restored.sigma, saved.sigma)
    np.testing.assert_array_equal(restored.state, saved.state)
    assert restored.generator.bit_generator.state == saved.generator.bit_generator.state
    assert loaded.exploration.schedule == model.exploration.schedule
    # The next draws are the same (loading did not reseed the noise from the model's seed)
    np.testing.assert_array_equal(np.array([restored() for _ in range(5)]), np.array([saved() for _ in range(5)]))


def test_same_seed_same_noise_in_training_different_seed_different():
    def record(seed):
        model = make_model(RecordingGaussianNoise, seed=seed)
        model.learn(40)
        return model.action_noise.record

    assert_same_record(record(3), record(3))
    values_3 = np.array([value for _, value in record(3)])
    values_4 = np.array([value for _, value in record(4)])
    assert not np.allclose(values_3, values_4)


def test_param_noise_state_is_saved(tmp_path):
    model = DDPG(
        "MlpPolicy",
        make_env(),
        param_noise=AdaptiveParamNoise(initial_std=0.05, adaptation_interval=5),
        learning_starts=10,
        batch_size=16,
        policy_kwargs=dict(net_arch=[16, 16], layer_norm=True),
        seed=0,
    )
    model.learn(45)
    model.save(tmp_path / "model.zip")
    loaded = DDPG.load(tmp_path / "model.zip", env=make_env(), weights_only=False)
    saved, restored = model.exploration.param_noise, loaded.exploration.param_noise
    assert restored.std == saved.std and restored.last_distance == saved.last_distance
    assert restored.generator.bit_generator.state == saved.generator.bit_generator.state
    saved_weights = saved.perturbed_actor.state_dict()
    for name, value in restored.perturbed_actor.state_dict().items():
        np.testing.assert_array_equal(value.numpy(), saved_weights[name].numpy())
    loaded.learn(20, reset_num_timesteps=False)  # and it keeps working
    assert loaded.exploration.param_noise.std != saved.std


def test_load_arguments_reach_the_exploration(tmp_path):
    """DDPG.load(path, noise_schedule=..., param_noise=...) replaces them, as the constructor would set them."""
    model = make_model(RecordingGaussianNoise)  # scheduled lin_1_0.1
    model.save(tmp_path / "model.zip")
    loaded = DDPG.load(tmp_path / "model.zip", env=make_env(), noise_schedule=0.25, weights_only=False)
    assert "noise_schedule" not in vars(loaded)
    loaded.learn(30)
    assert {scale for scale, _ in loaded.action_noise.record} == {0.25}
    loaded = DDPG.load(tmp_path / "model.zip", env=make_env(), noise_schedule=None, param_noise=0.2, weights_only=False)
    assert loaded.exploration.schedule is None
    assert loaded.exploration.param_noise.target_action_std == 0.2
    loaded.learn(30)  # the new parameter noise is bound to the loaded actor and runs


@pytest.mark.parametrize(
    "kwargs, error, words",
    [
        (dict(noise_schedule="lin_x"), ValueError, "lin_x"),
        (dict(noise_schedule=-0.5), ValueError, "non-negative"),
        (dict(param_noise="big"), TypeError, "param_noise"),
        (dict(train_impl="compiled"), ValueError, "train_impl"),
    ],
)
def test_load_rejects_bad_arguments(tmp_path, kwargs, error, words):
    make_model(RecordingGaussianNoise).save(tmp_path / "model.zip")
    with pytest.raises(error, match=words):
        DDPG.load(tmp_path / "model.zip", env=make_env(), **kwargs, weights_only=False)


def test_model_saved_by_release_010_loads_with_its_exploration():
    """Release 0.1.0 pickled ``sb3_ddpg_ext.noise.ExplorationController`` and ``sb3_ddpg_ext.noise.OUNoise``."""
    assert sb3_ddpg_ext.noise.ExplorationController is ExplorationController  # the old path, re-exported lazily
    model = DDPG.load(DATA / "ddpg_v010.zip", env=make_env(), weights_only=False)  # no manifest: trusted
    assert type(model.exploration) is ExplorationController
    assert model.exploration.schedule == LinearSchedule(1.0, floor=0.1)
    assert type(model.action_noise) is OUNoise and model.action_noise.n_envs == 1
    expected = np.load(DATA / "ddpg_v010_expected.npz")
    assert model.action_noise.scale == expected["noise_scale"]
    assert model.exploration.scale == expected["noise_scale"]
    # the saved generator and OU state continue where release 0.1.0 left them
    np.testing.assert_array_equal(np.stack([model.action_noise() for _ in range(5)]), expected["noise"])
    model.learn(20, reset_num_timesteps=False)  # and the controller drives it
    assert model.action_noise.scale < expected["noise_scale"]


def test_loading_with_the_same_param_noise_target_keeps_the_adapted_std(tmp_path):
    """One rule for DDPG.load and the Zoo's --trained-agent: the same target keeps the adapted noise, another resets."""
    from sb3_ddpg_ext.zoo import ZooDDPG

    model = DDPG(
        "MlpPolicy",
        "Pendulum-v1",
        param_noise=AdaptiveParamNoise(initial_std=0.05, target_action_std=0.2, adaptation_interval=5),
        learning_starts=20,
        batch_size=16,
        policy_kwargs=dict(net_arch=[8]),
        seed=0,
    )
    model.learn(80)
    adapted = model.exploration.param_noise.std
    assert adapted != 0.05
    model.save(tmp_path / "model.zip")
    for loader in (DDPG, ZooDDPG):
        same = loader.load(tmp_path / "model.zip", param_noise=0.2)
        assert same.exploration.param_noise.std == adapted
        other = loader.load(tmp_path / "model.zip", param_noise=0.3)
        assert other.exploration.param_noise.target_action_std == 0.3
        assert other.exploration.param_noise.std == other.exploration.param_noise.initial_std
