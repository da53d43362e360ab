"""
The names :func:`sb3_ddpg_ext.config.safe_eval` knows (:data:`SAFE_NAMES`): everything else is rejected.

The table is built on first use; :data:`SAFE_NAMES` is a read-only view of it.
"""

from collections.abc import Callable, Iterator, Mapping
from typing import Any

from torch import nn

from sb3_ddpg_ext import schedules

__all__ = ["SAFE_NAMES"]


def _linear_schedule(initial_value: float) -> Callable[[float], float]:
    """The RL Zoo's ``linear_schedule(x)``: from ``x`` at the start of training to 0 at its end."""
    return schedules.LinearSchedule(initial_value)


def _build_safe_names() -> tuple[dict[str, Any], dict[str, Callable[..., Any]]]:
    """The names (and the callables) :func:`safe_eval` knows; everything else is rejected."""
    import torch as th
    from stable_baselines3.common import buffers
    from stable_baselines3.common import torch_layers as layers
    from stable_baselines3.common.sb2_compat.rmsprop_tf_like import RMSpropTFLike
    from stable_baselines3.her.her_replay_buffer import HerReplayBuffer

    names: dict[str, Any] = {}
    activations = (
        "ReLU", "ReLU6", "LeakyReLU", "ELU", "SELU", "CELU", "GELU", "SiLU", "Mish", "Tanh", "Sigmoid", "Softplus",
        "Softsign", "Hardtanh", "Hardswish", "Tanhshrink", "Identity",
    )  # fmt: skip
    for name in activations:
        for prefix in ("nn", "th.nn", "torch.nn"):
            names[f"{prefix}.{name}"] = getattr(nn, name)
    for name in ("Adam", "AdamW", "SGD", "RMSprop", "RAdam", "NAdam", "Adamax", "Adagrad"):
        for prefix in ("th.optim", "torch.optim"):
            names[f"{prefix}.{name}"] = getattr(th.optim, name)
    names["RMSpropTFLike"] = RMSpropTFLike
    for name in ("ReplayBuffer", "DictReplayBuffer", "NStepReplayBuffer"):
        if hasattr(buffers, name):
            names[name] = getattr(buffers, name)
    names["HerReplayBuffer"] = HerReplayBuffer
    for name in ("FlattenExtractor", "NatureCNN", "CombinedExtractor"):
        names[name] = getattr(layers, name)
    callables: dict[str, Callable[..., Any]] = {"dict": dict, "linear_schedule": _linear_schedule}
    for name in ("ConstantSchedule", "LinearSchedule", "ExponentialSchedule", "CosineSchedule"):
        callables[name] = getattr(schedules, name)
    return names, callables


_SAFE: tuple[dict[str, Any], dict[str, Callable[..., Any]]] | None = None


def safe_tables() -> tuple[dict[str, Any], dict[str, Callable[..., Any]]]:
    """:return: the names (values) and the callables of the whitelist, built on first use"""
    global _SAFE
    if _SAFE is None:
        _SAFE = _build_safe_names()
    return _SAFE


def names_help() -> str:
    """:return: a summary of the whitelist, for messages"""
    return (
        "activation functions such as nn.ReLU, optimisers such as th.optim.Adam, HerReplayBuffer, dict(...), schedules"
    )


class _SafeNames(Mapping):
    """Read-only view of the names :func:`safe_eval` accepts (built on first use)."""

    def __getitem__(self, key: str) -> Any:
        names, callables = safe_tables()
        return names[key] if key in names else callables[key]

    def __iter__(self) -> Iterator[str]:
        names, callables = safe_tables()
        return iter([*names, *callables])

    def __len__(self) -> int:
        names, callables = safe_tables()
        return len(names) + len(callables)


#: Names accepted by :func:`safe_eval`: activation functions (``nn.ReLU``, ``th.nn.Tanh``, ...), optimisers
#: (``th.optim.Adam``, ...), replay buffers (``HerReplayBuffer``, ...), features extractors and the callables
#: ``dict``, ``linear_schedule`` and the schedule classes of :mod:`sb3_ddpg_ext.schedules`.
SAFE_NAMES: Mapping[str, Any] = _SafeNames()
