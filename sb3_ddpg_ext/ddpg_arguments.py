"""
The checks of :class:`sb3_ddpg_ext.DDPG`'s own arguments, beside the algorithm (its layer, not ``common/``'s: they
are DDPG's rules, not shared ones): one call for the constructor and for ``_setup_model`` (which ``DDPG.load`` runs
after setting the saved values and its keyword arguments), so that a value reaching a model from a file, a zip's
``data`` or ``load(**kwargs)`` passes the same checks as a constructor argument; the bounds of TD3's options; the
action space DDPG accepts; a policy that is another algorithm's. The rules themselves (NumPy scalars accepted,
booleans refused where a number is meant, one message style) are :mod:`sb3_ddpg_ext.common.validation`'s.
``sb3_ddpg_ext.common.arguments``, 0.2.0's path, is an alias of this module.
"""

from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces

from sb3_ddpg_ext.common.constants import CRITIC_LOSSES, TRAIN_IMPLS
from sb3_ddpg_ext.common.validation import (
    check_bool,
    check_choice,
    check_float,
    check_int,
    check_learning_rate,
    check_seed,
)

__all__ = [
    "MAX_N_CRITICS",
    "MAX_POLICY_DELAY",
    "MAX_TARGET_NOISE",
    "ForeignPolicyError",
    "UnsupportedActionSpaceError",
    "check_action_space",
    "check_ddpg_arguments",
    "check_policy_kwargs",
    "check_train_freq",
    "foreign_policy_message",
]

#: The upper bounds of TD3's options, so that a hyperparameter file, a search space or a model file cannot ask for
#: what no run needs (``n_critics=10**6`` allocates a million critics before the first step):
#: critics of ``policy_kwargs["n_critics"]`` (TD3 uses 2, REDQ's ensembles 10; 100 leaves room for larger ensembles)
MAX_N_CRITICS = 100
#: gradient steps between two actor updates (TD3 uses 2; beyond 1000 the actor hardly learns in any budget we run)
MAX_POLICY_DELAY = 1000
#: ``target_policy_noise`` (a std) and ``target_noise_clip``, in units of the actor's output, which tanh bounds to
#: [-1, 1]: the target action is clipped to that range, so a std or clip above 10 acts as 10 does (TD3: 0.2 and 0.5)
MAX_TARGET_NOISE = 10.0


class UnsupportedActionSpaceError(ValueError, AssertionError):
    """
    The env's action space cannot be used by DDPG (not a bounded ``Box``).

    A ``ValueError`` with a message naming the space; also an ``AssertionError``, the type SB3 raises for an
    unsupported space, so that code (and SB3's own tests) written for SB3's DDPG catch it as before.
    """


class ForeignPolicyError(ValueError):
    """A policy without DDPG's networks (an actor, a critic and their targets): another algorithm's, such as SAC's
    when ``DDPG.load(..., weights_only=False)`` reads SAC's zip. The message names the algorithm it belongs to."""


def foreign_policy_message(policy_class: Any) -> str:
    """
    :param policy_class: a policy class DDPG cannot train
    :return: a message naming it and the algorithms of SB3 (and sb3-contrib, where installed) whose policy it is
    """
    import importlib

    owners = []
    for package in ("stable_baselines3", "sb3_contrib"):
        try:
            module = importlib.import_module(package)
        except ImportError:  # sb3-contrib is optional
            continue
        for name in getattr(module, "__all__", []):
            aliases = getattr(getattr(module, name, None), "policy_aliases", None)
            if isinstance(aliases, dict) and policy_class in aliases.values():
                owners.append(f"{package}.{name}")
    name = f"{getattr(policy_class, '__module__', '?')}.{getattr(policy_class, '__qualname__', policy_class)}"
    if owners:
        return (
            f"the model's policy is {name}, the policy of {' and '.join(owners)}, not of DDPG: load it with "
            f"{owners[0]}.load"
        )
    return (
        f"the model's policy {name} has no actor, actor_target, critic and critic_target, which DDPG trains: it is "
        "another algorithm's; load it with that algorithm's load"
    )


def check_ddpg_arguments(values: Mapping[str, Any]) -> dict[str, Any]:
    """
    Check the type and range of each argument DDPG constrains (:mod:`sb3_ddpg_ext.common.validation`'s rules).

    :param values: the arguments by name: the constructor's, or the attributes of the model being set up
    :return: the checked arguments by name, NumPy scalars converted to Python numbers
    :raises TypeError: for a value of the wrong type (a boolean where a number is meant included)
    :raises ValueError: for a value out of its range
    """
    v = values
    return {
        "learning_rate": check_learning_rate("learning_rate", v["learning_rate"]),
        "actor_learning_rate": check_learning_rate("actor_learning_rate", v["actor_learning_rate"], allow_none=True),
        "critic_learning_rate": check_learning_rate("critic_learning_rate", v["critic_learning_rate"], allow_none=True),
        # (no upper bound here: a loaded file's buffer is bounded by memory, persistence._bounds; files and spaces are
        # bounded by the reader, MAX_BUFFER_SIZE)
        "buffer_size": check_int("buffer_size", v["buffer_size"], minimum=1),
        "learning_starts": check_int("learning_starts", v["learning_starts"], minimum=0),
        "batch_size": check_int("batch_size", v["batch_size"], minimum=1),
        "tau": check_float("tau", v["tau"], low=0.0, high=1.0, low_open=True),
        "gamma": check_float("gamma", v["gamma"], low=0.0, high=1.0),
        "train_freq": check_train_freq("train_freq", v["train_freq"]),
        "seed": check_seed("seed", v.get("seed")),
        "gradient_steps": check_int("gradient_steps", v["gradient_steps"], minimum=-1),  # -1: as many as env steps
        "n_steps": check_int("n_steps", v["n_steps"], minimum=1),
        "critic_weight_decay": check_float("critic_weight_decay", v["critic_weight_decay"], low=0.0),
        "max_grad_norm": (
            None
            if v["max_grad_norm"] is None
            else check_float("max_grad_norm", v["max_grad_norm"], low=0.0, low_open=True)
        ),
        # TD3's options (Fujimoto et al. 2018), SB3 TD3's names; absent from models saved before 0.2: DDPG's values
        "policy_delay": check_int("policy_delay", v.get("policy_delay", 1), minimum=1, maximum=MAX_POLICY_DELAY),
        "target_policy_noise": check_float(
            "target_policy_noise", v.get("target_policy_noise", 0.0), low=0.0, high=MAX_TARGET_NOISE
        ),
        "target_noise_clip": check_float(
            "target_noise_clip", v.get("target_noise_clip", 0.5), low=0.0, high=MAX_TARGET_NOISE
        ),
        "policy_kwargs": check_policy_kwargs(v.get("policy_kwargs")),
        "critic_loss": check_choice("critic_loss", v["critic_loss"], CRITIC_LOSSES),
        "train_impl": check_choice("train_impl", v["train_impl"], TRAIN_IMPLS),
        # (models saved by release 0.1.0 have no check_finite: the guard is on for them)
        "check_finite": check_bool("check_finite", v.get("check_finite", True)),
    }


def check_policy_kwargs(policy_kwargs: Any) -> Any:
    """
    The one entry of ``policy_kwargs`` that sizes the model many times over, checked before the policy is built:
    ``n_critics`` (1 to :data:`MAX_N_CRITICS`). The rest is the policy's to check (:mod:`sb3_ddpg_ext.policies`).

    :return: ``policy_kwargs`` as given, with ``n_critics`` as a Python int (None stays None)
    :raises TypeError: for ``policy_kwargs`` that is not a mapping, or an ``n_critics`` that is not an integer
    :raises ValueError: for an ``n_critics`` out of its range
    """
    if policy_kwargs is None:
        return None
    if not isinstance(policy_kwargs, Mapping):
        raise TypeError(f"policy_kwargs must be a dict, got {policy_kwargs!r}")
    if "n_critics" not in policy_kwargs:
        return policy_kwargs
    n_critics = check_int("n_critics", policy_kwargs["n_critics"], minimum=1, maximum=MAX_N_CRITICS)
    return policy_kwargs if type(policy_kwargs["n_critics"]) is int else {**policy_kwargs, "n_critics": n_critics}


def check_train_freq(name: str, value: Any) -> Any:
    """
    SB3's ``train_freq``: a positive integer, or a pair ``(n, "step" | "episode")`` (SB3's ``TrainFreq`` included).

    :return: the value with its frequency as a Python int (SB3 refuses a NumPy integer there), in the same form
    :raises TypeError: for a frequency that is not an integer
    :raises ValueError: for a frequency below 1 or an unknown unit
    """
    if isinstance(value, tuple | list):
        if len(value) != 2:
            raise ValueError(f"{name} must be an integer or a pair (n, 'step' | 'episode'), got {value!r}")
        frequency, unit = value
        if getattr(unit, "value", unit) not in ("step", "episode"):
            raise ValueError(f"{name}'s unit must be 'step' or 'episode', got {unit!r}")
        checked = check_int(name, frequency, minimum=1)
        if hasattr(value, "_fields"):  # SB3's TrainFreq (a loaded model's) stays one
            return value._replace(frequency=checked)  # type: ignore[union-attr]
        return (checked, unit)
    return check_int(name, value, minimum=1)


def check_action_space(action_space: spaces.Space) -> None:
    """:raises UnsupportedActionSpaceError: for an action space that is not a bounded Box"""
    if not isinstance(action_space, spaces.Box):
        raise UnsupportedActionSpaceError(
            f"DDPG needs a continuous (gymnasium.spaces.Box) action space, got {action_space}; "
            "for discrete actions use DQN or PPO"
        )
    if not (np.all(np.isfinite(action_space.low)) and np.all(np.isfinite(action_space.high))):
        raise UnsupportedActionSpaceError(
            f"DDPG needs a bounded action space (its actor ends in tanh), got low={action_space.low}, "
            f"high={action_space.high}; wrap the env in gymnasium.wrappers.ClipAction or give finite bounds"
        )
