"""sb3-ddpg-ext: DDPG as a first-class Stable-Baselines3 algorithm."""

from sb3_ddpg_ext.ddpg import DDPG
from sb3_ddpg_ext.policies import CnnPolicy, DDPGPolicy, MlpPolicy, MultiInputPolicy

__version__ = "0.1.0"

__all__ = ["DDPG", "CnnPolicy", "DDPGPolicy", "MlpPolicy", "MultiInputPolicy", "__version__"]
