"""sb3-ddpg-ext: DDPG as a first-class Stable-Baselines3 algorithm."""

from typing import Any

from sb3_ddpg_ext.ddpg import DDPG
from sb3_ddpg_ext.noise import AdaptiveParamNoise, ColoredNoise, GaussianNoise, OUNoise, PinkNoise, make_action_noise
from sb3_ddpg_ext.policies import CnnPolicy, DDPGPolicy, MlpPolicy, MultiInputPolicy
from sb3_ddpg_ext.schedules import (
    ConstantSchedule,
    CosineSchedule,
    ExponentialSchedule,
    LinearSchedule,
    PiecewiseLinearSchedule,
    parse_schedule,
)
from sb3_ddpg_ext.version import __version__

__all__ = [
    "DDPG",
    "PRESETS",
    "AdaptiveParamNoise",
    "CnnPolicy",
    "ColoredNoise",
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
    "PinkNoise",
    "__version__",
    "get_preset",
    "list_presets",
    "make_action_noise",
    "parse_schedule",
]

# The presets are entries of the YAML reader (sb3_ddpg_ext.config): imported on first use, so that importing the
# algorithm does not load the reader (PEP 562)
_LAZY = ("PRESETS", "get_preset", "list_presets")


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        from sb3_ddpg_ext import presets

        return getattr(presets, name)
    raise AttributeError(f"module 'sb3_ddpg_ext' has no attribute {name!r}")
