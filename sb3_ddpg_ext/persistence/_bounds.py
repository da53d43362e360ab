"""
The bounds of weights-only loading (:mod:`sb3_ddpg_ext.persistence.manifest`): what a model file may ask for, checked
against what it holds before anything is allocated, so that a zip of a few kilobytes cannot ask for terabytes (a
replay buffer, networks, envs) and a shape that does not match the weights is an error naming the file.
"""

import itertools
import math
import os
from typing import Any

import numpy as np
import torch as th

__all__ = ["MAX_MANIFEST_BYTES", "MAX_N_ENVS", "ModelFileError", "check_bounds", "memory_limit"]

#: What a file may ask for, bounded before anything is allocated (a small zip must not ask for terabytes):
#: the manifest's size (JSON: the spaces, last observations and noise states it holds as numbers)
MAX_MANIFEST_BYTES = 16 * 2**20
#: a tensor file's size once decompressed, at most this many times its compressed size plus MAX_TENSOR_SLACK bytes
#: (trained weights barely compress; a file of zeros that inflates a thousandfold is not a model)
MAX_TENSOR_RATIO = 100
MAX_TENSOR_SLACK = 16 * 2**20
#: number of envs of a manifest (and of its action noise)
MAX_N_ENVS = 2**16


class ModelFileError(ValueError):
    """A model file that weights-only loading cannot (or will not) rebuild; the message says why and what to do."""


# ----- bounds --------------------------------------------------------------------------------------------------------
def _n_elements(value: Any) -> int:
    """The number of tensor elements in a (nested) state dict."""
    if isinstance(value, th.Tensor):
        return value.numel()
    if isinstance(value, dict):
        return sum(_n_elements(item) for item in value.values())
    if isinstance(value, (list, tuple)):
        return sum(_n_elements(item) for item in value)
    return 0


def _widths(value: Any) -> list[int]:
    return [int(width) for width in value if isinstance(width, int) and not isinstance(width, bool) and width > 0]


def _flat_features(space: Any) -> int:
    """The number of inputs the flattening features extractor gives ``space`` (``gymnasium.spaces.flatdim``, summed
    with Python integers so that a file's huge ``nvec`` cannot wrap around in int64)."""
    from gymnasium import spaces

    if isinstance(space, spaces.Dict):
        return sum(_flat_features(sub) for sub in space.spaces.values())
    if isinstance(space, spaces.MultiDiscrete):
        return sum(int(n) for n in np.ravel(space.nvec))
    if isinstance(space, spaces.Discrete):
        return int(space.n)
    return math.prod(int(n) for n in space.shape or ())


def _least_parameters(policy: str, policy_kwargs: dict[str, Any], observation_space: Any, action_space: Any) -> int:
    """
    A lower bound of the number of parameters of the actor and the critics that ``policy_kwargs`` ask for (hidden
    layers only, all ``n_critics`` critics, the flattened input where the policy flattens it): what the file's
    ``policy.pth`` must hold at least, twice (the target networks).
    """
    arch = policy_kwargs.get("net_arch")
    if isinstance(arch, dict):
        pi, qf = _widths(arch.get("pi", [])), _widths(arch.get("qf", []))
    else:
        pi = qf = _widths(arch) if isinstance(arch, list) else []
    n_critics = policy_kwargs.get("n_critics", 1)
    n_critics = n_critics if isinstance(n_critics, int) and not isinstance(n_critics, bool) and n_critics > 1 else 1
    n_actions = int(np.prod(action_space.shape))
    total = 0
    for hidden, n_out, copies in ((pi, n_actions, 1), (qf, 1, n_critics)):
        layers = [*hidden, n_out]
        weights = sum(a * b for a, b in itertools.pairwise(layers)) + sum(layers)
        first = hidden[0] if hidden else n_out
        features = policy_kwargs.get("features_extractor_kwargs") or {}
        features_dim = features.get("features_dim") if isinstance(features, dict) else None
        if isinstance(features_dim, int) and not isinstance(features_dim, bool):
            weights += features_dim * first
        elif policy == "MlpPolicy" and "features_extractor_class" not in policy_kwargs:
            weights += _flat_features(observation_space) * first
        total += copies * weights
    return total


def _replay_buffer_bytes(model: Any) -> int:
    """The memory SB3's replay buffer of the model will have (its arrays; HER's and n-step's alike)."""
    from gymnasium import spaces

    def nbytes(space: Any) -> int:
        if isinstance(space, spaces.Dict):
            return sum(nbytes(sub) for sub in space.spaces.values())
        return int(np.prod(space.shape or (1,), dtype=object)) * np.dtype(space.dtype or np.float32).itemsize

    n_envs = max(int(model.n_envs), 1)
    rows = max(int(model.buffer_size) // n_envs, 1) * n_envs
    observations = nbytes(model.observation_space) * (1 if model.optimize_memory_usage else 2)
    return rows * (observations + nbytes(model.action_space) + 3 * 4)  # rewards, dones, timeouts


#: The bound used when this machine's memory cannot be read (neither psutil nor the POSIX page counts answer)
FALLBACK_MEMORY = 256 * 2**30


def memory_limit() -> tuple[int, str]:
    """
    :return: the most a file may ask for, and how the message names it: this machine's memory as psutil reads it
        (a dependency), else as ``os.sysconf`` counts its pages, else :data:`FALLBACK_MEMORY`, said to be a guess
    """
    try:
        import psutil

        total = int(psutil.virtual_memory().total)
        return total, f"this machine's memory ({_gib(total)})"
    except Exception as error:  # psutil missing or unable to read this system: the reading below, then the guess
        reason = f"psutil: {' '.join(str(error).split()) or type(error).__name__}"
    try:
        total = int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
        if total > 0:
            return total, f"this machine's memory ({_gib(total)}, from os.sysconf; {reason})"
    except (AttributeError, ValueError, OSError):  # not a POSIX system
        pass
    return (
        FALLBACK_MEMORY,
        f"{_gib(FALLBACK_MEMORY)}, a bound used because this machine's memory cannot be read ({reason})",
    )


def _gib(n_bytes: int) -> str:
    return f"{n_bytes / 2**30:.1f} GiB"


def check_bounds(model: Any, params: dict[str, Any], policy: str) -> None:
    """
    Refuse a model file that asks for more than it holds, before the networks and the replay buffer are allocated:
    networks larger than the file's weights, a replay buffer larger than this machine's memory.

    :raises ModelFileError: naming what was asked and the bound
    """
    held = _n_elements(params.get("policy"))
    least = 2 * _least_parameters(policy, model.policy_kwargs, model.observation_space, model.action_space)
    if least > held:
        raise ModelFileError(
            f"its policy_kwargs and spaces ask for networks of at least {least} parameters (actor, "
            f"{model.policy_kwargs.get('n_critics', 1)} critic(s) and their targets), but its policy.pth holds {held}"
        )
    asked, (limit, named) = _replay_buffer_bytes(model), memory_limit()
    if asked > limit:
        raise ModelFileError(
            f"it asks for a replay buffer of {_gib(asked)} (buffer_size={model.buffer_size}, n_envs={model.n_envs}), "
            f"more than {named}; load it with a smaller buffer_size=..."
        )
