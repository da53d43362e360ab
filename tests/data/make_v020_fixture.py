"""
How ``tests/data/ddpg_v020.zip`` and ``ddpg_v020_expected.npz`` were made: with release 0.2.0's code (version 0.2.0),
from the repository root, ``python tests/data/make_v020_fixture.py``: two envs, an OU noise with a schedule, a
manifest of format 1 as 0.2.0 wrote it. Running it with later code would overwrite the fixture.
"""

import numpy as np
from stable_baselines3.common.env_util import make_vec_env

from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.noise import OUNoise

model = DDPG(
    "MlpPolicy",
    make_vec_env("Pendulum-v1", n_envs=2),
    action_noise=OUNoise(mean=np.zeros(1), sigma=0.3 * np.ones(1), theta=0.2, dt=0.05),
    noise_schedule="lin_1_0.3",
    learning_starts=50,
    batch_size=32,
    buffer_size=1000,
    policy_kwargs=dict(net_arch=[16, 16]),
    seed=7,
)
model.learn(200)
model.save("tests/data/ddpg_v020.zip")
rng = np.random.default_rng(0)
observations = rng.uniform(-1, 1, size=(8, 3)).astype(np.float32)
actions, _ = model.predict(observations, deterministic=True)
noise = np.stack([model.action_noise() for _ in range(5)])
np.savez(
    "tests/data/ddpg_v020_expected.npz",
    observations=observations,
    actions=actions,
    noise=noise,
    noise_scale=np.array(model.action_noise.scale),
    num_timesteps=np.array(model.num_timesteps),
)
print(actions.ravel(), noise.ravel(), model.action_noise.scale)
