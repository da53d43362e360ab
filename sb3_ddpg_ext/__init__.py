"""sb3-ddpg-ext: DDPG as a first-class Stable-Baselines3 algorithm."""

from sb3_ddpg_ext.ddpg import DDPG
from sb3_ddpg_ext.noise import AdaptiveParamNoise, GaussianNoise, OUNoise, make_action_noise
from sb3_ddpg_ext.policies import CnnPolicy, DDPGPolicy, MlpPolicy, MultiInputPolicy
from sb3_ddpg_ext.presets import PRESETS, get_preset, list_presets
from sb3_ddpg_ext.schedules import (
    ConstantSchedule,
    CosineSchedule,
    ExponentialSchedule,
    LinearSchedule,
    PiecewiseLinearSchedule,
    parse_schedule,
)

__version__ = "0.1.0"

__all__ = [
    "DDPG",
    "PRESETS",
    "AdaptiveParamNoise",
    "CnnPolicy",
    "ConstantSchedule",
    "CosineSchedule",
    "DDPGPolicy",
    "ExponentialSchedule",
    "GaussianNoise",
    "LinearSchedule",
    "MlpPolicy",
    "MultiInputPolicy",
    "OUNoise",
    "PiecewiseLinearSchedule",
    "__version__",
    "get_preset",
    "list_presets",
    "make_action_noise",
    "parse_schedule",
]
