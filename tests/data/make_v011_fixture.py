"""
How ``tests/data/ddpg_v011.zip`` and ``ddpg_v011_expected.npz`` were made: with the last commit of the 0.1 layout
(62e27ea, before the package was regrouped by job for 0.2.0), from the repository root,
``python tests/data/make_v011_fixture.py``. Its pickled ``data`` names the module paths of that layout
(``sb3_ddpg_ext.exploration``, ``sb3_ddpg_ext.noise.action``, ``sb3_ddpg_ext.noise.param``), and it has a manifest,
so ``tests/test_compat.py`` checks both loading paths. Running it with later code would overwrite the fixture.
"""

import numpy as np

from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.noise import AdaptiveParamNoise, GaussianNoise
from sb3_ddpg_ext.schedules import LinearSchedule

model = DDPG(
    "MlpPolicy",
    "Pendulum-v1",
    action_noise=GaussianNoise(mean=np.zeros(1), sigma=0.2 * np.ones(1)),
    noise_schedule="cos_1_0.2",
    param_noise=AdaptiveParamNoise(target_action_std=0.1),
    learning_rate=LinearSchedule(1e-3, 1e-4),
    learning_starts=50,
    batch_size=32,
    buffer_size=1000,
    policy_kwargs=dict(net_arch=[16, 16], layer_norm=True),
    seed=5,
)
model.learn(200)
model.save("tests/data/ddpg_v011.zip")
rng = np.random.default_rng(0)
observations = rng.uniform(-1, 1, size=(8, 3)).astype(np.float32)
actions, _ = model.predict(observations, deterministic=True)
noise = np.stack([model.action_noise() for _ in range(5)])
np.savez(
    "tests/data/ddpg_v011_expected.npz",
    observations=observations,
    actions=actions,
    noise=noise,
    noise_scale=np.array(model.action_noise.scale),
    num_timesteps=np.array(model.num_timesteps),
)
print(actions.ravel(), noise.ravel(), model.action_noise.scale)
