"""
How ``tests/data/ddpg_v010.zip`` and ``ddpg_v010_expected.npz`` were made: run with release 0.1.0 (commit f736f56),
from the repository root, ``python tests/data/make_v010_fixture.py``. Kept to show what the fixture holds; running it
with later code would overwrite the fixture with that code's output, which is not what the test checks.
"""

import numpy as np

from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.noise import OUNoise

model = DDPG(
    "MlpPolicy",
    "Pendulum-v1",
    action_noise=OUNoise(mean=np.zeros(1), sigma=0.3 * np.ones(1)),
    noise_schedule="lin_1_0.1",
    actor_learning_rate=1e-4,
    critic_learning_rate=1e-3,
    critic_weight_decay=1e-2,
    learning_starts=50,
    batch_size=32,
    buffer_size=1000,
    policy_kwargs=dict(net_arch=[16, 16], critic_action_layer=1, output_layer_init=3e-3),
    seed=3,
)
model.learn(200)
model.save("tests/data/ddpg_v010.zip")
rng = np.random.default_rng(0)
observations = rng.uniform(-1, 1, size=(8, 3)).astype(np.float32)
actions, _ = model.predict(observations, deterministic=True)
noise = np.stack([model.action_noise() for _ in range(5)])
np.savez(
    "tests/data/ddpg_v010_expected.npz",
    observations=observations,
    actions=actions,
    noise=noise,
    noise_scale=np.array(model.action_noise.scale),
    num_timesteps=np.array(model.num_timesteps),
)
print(actions.ravel(), noise.ravel(), model.action_noise.scale)
