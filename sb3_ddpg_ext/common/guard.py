"""
The NaN and infinity guard of :class:`sb3_ddpg_ext.DDPG` (``check_finite=True``, the default): training stops with a
:class:`~sb3_ddpg_ext.common.errors.NonFiniteError` naming the quantity, the update number and the env step, instead of
training on to all-NaN weights and saving them.

What is checked, and why it costs (almost) nothing:

* the losses and the mean Q-value of each ``train()`` call: both update paths already bring them to the host for the
  logger (the fast path sums them on the device and reads the sums once per call), so the check reads floats that
  are already there: no extra device synchronisation per step. A NaN weight makes the next call's losses NaN, so
  weights gone bad are caught at the next call;
* each transition's reward and next observation, NumPy arrays on the host, before they enter the replay buffer;
* every weight, once at the end of ``learn`` and before each checkpoint (:mod:`sb3_ddpg_ext.persistence.checkpoint`),
  so that neither a saved model nor a checkpoint holds a NaN: the last checkpoint is always finite.
"""

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch as th
from torch import nn

from sb3_ddpg_ext.common.errors import NonFiniteError

__all__ = ["LOGGED_LOSSES", "NonFiniteError", "check_model", "check_transition", "check_update", "check_weights"]


def check_update(values: Mapping[str, float], n_updates: int, num_timesteps: int) -> None:
    """
    :param values: the update's logged values (``{"critic loss": ..., "actor loss": ..., "Q-value": ...}``)
    :param n_updates: updates done
    :param num_timesteps: env steps done
    :raises NonFiniteError: for the first value that is not finite
    """
    for quantity, value in values.items():
        if not math.isfinite(value):
            raise NonFiniteError(quantity, value, n_updates, num_timesteps)


def _first_bad(array: np.ndarray) -> Any:
    return array[~np.isfinite(array)].flat[0]


def check_transition(rewards: np.ndarray, observations: Any, n_updates: int, num_timesteps: int) -> None:
    """
    :param rewards: the envs' rewards of one step, shape ``(n_envs,)``
    :param observations: their next observations (an array, or a dict of arrays)
    :param n_updates: updates done
    :param num_timesteps: env steps done
    :raises NonFiniteError: naming the env (and the observation key)
    """
    rewards = np.asarray(rewards)
    if not np.isfinite(rewards).all():
        env = int(np.flatnonzero(~np.isfinite(rewards.reshape(len(rewards), -1)).all(axis=1))[0])
        raise NonFiniteError(f"the reward of env {env}", _first_bad(rewards), n_updates, num_timesteps)
    parts = observations.items() if isinstance(observations, Mapping) else [(None, observations)]
    for key, part in parts:
        array = np.asarray(part)
        if np.issubdtype(array.dtype, np.floating) and not np.isfinite(array).all():
            name = "the observation" if key is None else f"the observation {key!r}"
            raise NonFiniteError(name, _first_bad(array), n_updates, num_timesteps)


def check_weights(module: nn.Module, n_updates: int, num_timesteps: int) -> None:
    """
    :param module: the policy (actor, critic and their targets)
    :param n_updates: updates done
    :param num_timesteps: env steps done
    :raises NonFiniteError: naming the first parameter that holds a NaN or an infinity
    """
    with th.no_grad():
        flags = [th.isfinite(param).all() for param in module.parameters()]
        if not flags or bool(th.stack(flags).all()):  # one synchronisation for all the parameters
            return
        for (name, param), ok in zip(module.named_parameters(), flags):
            if not bool(ok):
                bad = param[~th.isfinite(param)].flatten()[0].item()
                raise NonFiniteError(f"the weights of {name}", bad, n_updates, num_timesteps)


#: The losses SB3's algorithms log (DDPG, TD3, SAC), checked by :func:`check_model`.
LOGGED_LOSSES = ("train/actor_loss", "train/critic_loss")


def check_model(model: Any) -> None:
    """
    The check any algorithm's model passes after ``learn`` and before each evaluation of a trial: its policy's
    weights (:func:`check_weights`), its floating-point buffers (the running statistics of CrossQ's batch
    renormalisation, which are not parameters) and the last losses its logger holds.

    :param model: an SB3 algorithm (``policy``, ``num_timesteps``; ``_n_updates`` and ``logger`` where it has them)
    :raises NonFiniteError: naming the first weight tensor, buffer or loss that is not finite
    """
    n_updates, num_timesteps = int(getattr(model, "_n_updates", 0)), int(model.num_timesteps)
    check_weights(model.policy, n_updates, num_timesteps)
    with th.no_grad():
        for name, buffer in model.policy.named_buffers():
            if buffer.is_floating_point() and not bool(th.isfinite(buffer).all()):
                bad = buffer[~th.isfinite(buffer)].flatten()[0].item()
                raise NonFiniteError(f"the statistics {name}", bad, n_updates, num_timesteps)
    logged = getattr(getattr(model, "_logger", None), "name_to_value", None) or {}
    check_update({key: float(logged[key]) for key in LOGGED_LOSSES if key in logged}, n_updates, num_timesteps)
