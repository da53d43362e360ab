"""
Exploration noise for DDPG: Ornstein-Uhlenbeck, Gaussian and colored (pink...) action noise, and adaptive
parameter-space noise.

* :mod:`sb3_ddpg_ext.noise.action`: the action noises (NumPy), :func:`make_action_noise`, :func:`noise_std` and
  :func:`from_sb3_noise`;
* :mod:`sb3_ddpg_ext.noise.colored`: colored noise (:class:`ColoredNoise`, :class:`PinkNoise`; Eberhard et al. 2023);
* :mod:`sb3_ddpg_ext.noise.param`: adaptive parameter-space noise (torch);
* :mod:`sb3_ddpg_ext.noise.base`: their base class, seeding and argument checks.

The controller that drives them from the model's progress is
:class:`sb3_ddpg_ext.noise.exploration.ExplorationController`. It is also importable from here, where release 0.1.0 had
it (its saved models name it so), but only lazily: the controller imports the noise, so this package cannot import the
controller when it loads.
"""

from typing import TYPE_CHECKING, Any

from sb3_ddpg_ext.noise.action import (
    NOISE_TYPES,
    BaseNoise,
    GaussianNoise,
    OUNoise,
    from_sb3_noise,
    make_action_noise,
    noise_std,
)
from sb3_ddpg_ext.noise.colored import ColoredNoise, PinkNoise
from sb3_ddpg_ext.noise.param import AdaptiveParamNoise

if TYPE_CHECKING:
    from sb3_ddpg_ext.noise.exploration import ExplorationController

__all__ = [
    "NOISE_TYPES",
    "AdaptiveParamNoise",
    "BaseNoise",
    "ColoredNoise",
    "ExplorationController",
    "GaussianNoise",
    "OUNoise",
    "PinkNoise",
    "from_sb3_noise",
    "make_action_noise",
    "noise_std",
]

# Names that moved to other modules, for the old import paths and the pickles of release 0.1.0 (PEP 562)
_MOVED = {"ExplorationController": "sb3_ddpg_ext.noise.exploration"}


def __getattr__(name: str) -> Any:
    if name in _MOVED:
        import importlib

        return getattr(importlib.import_module(_MOVED[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_MOVED))
