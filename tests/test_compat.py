"""Models saved by release 0.1.0 load and act identically after the package's split (``tests/data/``)."""

from pathlib import Path

import gymnasium as gym
import numpy as np

from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.noise import OUNoise
from sb3_ddpg_ext.schedules import LinearSchedule

DATA = Path(__file__).parent / "data"


def test_release_010_model_loads_and_acts_identically():
    expected = np.load(DATA / "ddpg_v010_expected.npz")
    model = DDPG.load(DATA / "ddpg_v010.zip", device="cpu")
    assert model.num_timesteps == int(expected["num_timesteps"])
    assert model.exploration.schedule == LinearSchedule(1, 0.1)
    assert isinstance(model.action_noise, OUNoise)
    assert model.action_noise.scale == float(expected["noise_scale"])
    actions, _ = model.predict(expected["observations"], deterministic=True)
    np.testing.assert_array_equal(actions, expected["actions"])
    noise = np.stack([model.action_noise() for _ in range(len(expected["noise"]))])
    np.testing.assert_array_equal(noise, expected["noise"])


def test_release_010_model_trains_on():
    model = DDPG.load(DATA / "ddpg_v010.zip", env=gym.make("Pendulum-v1"), device="cpu")
    model.learn(60, reset_num_timesteps=False)
    assert model.num_timesteps == 260
    for param in model.policy.parameters():
        assert np.all(np.isfinite(param.detach().numpy()))
