"""
Adaptive parameter-space noise (Plappert et al. 2018): a perturbed copy of the actor explores, and the size of the
perturbation adapts to a target distance between the perturbed and the unperturbed actions.

This is the torch part of :mod:`sb3_ddpg_ext.noise`; the NumPy action noises are in :mod:`sb3_ddpg_ext.noise.action`.
"""

import copy
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch as th
from torch import nn

from sb3_ddpg_ext.common.validation import check_bool, check_float, check_int, is_number
from sb3_ddpg_ext.noise.base import SeedLike, check_seed_like, generator_from_state, positive_int, state_keys

__all__ = ["AdaptiveParamNoise"]


def _perturbable(actor: nn.Module) -> set[str]:
    """Names of the parameters parameter noise perturbs: all but those of normalisation layers (as in Baselines)."""
    norm_types = (nn.LayerNorm, nn.GroupNorm, nn.modules.batchnorm._BatchNorm)
    skip = {
        f"{module_name}.{param_name}" if module_name else param_name
        for module_name, module in actor.named_modules()
        if isinstance(module, norm_types)
        for param_name, _ in module.named_parameters(recurse=False)
    }
    return {name for name, _ in actor.named_parameters() if name not in skip}


class AdaptiveParamNoise:
    """
    Adaptive parameter-space noise (Plappert et al. 2018, https://arxiv.org/abs/1706.01905), as in OpenAI Baselines.

    The env is explored with a copy of the actor whose weights carry Gaussian noise of std ``std``, resampled at the
    start of each episode. Every ``adaptation_interval`` steps a fresh perturbation is measured on a batch from the
    replay buffer: the distance ``d = sqrt(mean((mu(s) - mu_perturbed(s))**2))`` between the actions, in the
    actor's [-1, 1] scale. If ``d`` is above the target the std is divided by ``adaptation_coefficient``, otherwise
    multiplied by it, so that ``d`` stays near ``target_action_std``. Normalisation layers are not perturbed (the
    paper recommends layer normalisation in the actor: ``policy_kwargs=dict(layer_norm=True)``). With several envs,
    one perturbed actor acts for all of them and is resampled whenever any episode ends.

    :param initial_std: std of the weight perturbation at the start, > 0
    :param target_action_std: distance between perturbed and unperturbed actions to aim for, > 0 (Baselines'
        ``desired_action_stddev``); a noise schedule multiplies it
    :param adaptation_coefficient: factor by which the std changes at each adaptation, > 1
    :param adaptation_interval: env steps between two adaptations (Baselines: 50 training steps)
    :param batch_size: observations the distance is measured on (None: the model's ``batch_size``)
    :param seed: seed of the perturbations' generator (``None``: seeded from the model's seed)
    """

    def __init__(
        self,
        initial_std: float = 0.1,
        target_action_std: float = 0.2,
        adaptation_coefficient: float = 1.01,
        adaptation_interval: int = 50,
        batch_size: int | None = None,
        seed: SeedLike = None,
    ):
        self.initial_std = check_float("initial_std", initial_std, low=0.0, low_open=True)
        self.target_action_std = check_float("target_action_std", target_action_std, low=0.0, low_open=True)
        self.adaptation_coefficient = check_float("adaptation_coefficient", adaptation_coefficient, 1.0, low_open=True)
        self.adaptation_interval = positive_int("adaptation_interval", adaptation_interval)
        self.batch_size = None if batch_size is None else positive_int("batch_size", batch_size)
        self.std = self.initial_std
        self.target = self.target_action_std
        self.last_distance = math.nan
        self._seed = check_seed_like(seed)
        self._rng = np.random.default_rng(self._seed)
        self.seeded = self._seed is not None
        self._last_adaptation: int | None = None
        self._episode_seen: int | None = None
        self._perturb_pending = True
        self._perturbed_weights: dict[str, np.ndarray] | None = None
        self.perturbed_actor: nn.Module | None = None
        self._measure_actor: nn.Module | None = None

    def seed(self, seed: SeedLike = None) -> None:
        """
        Reseed the perturbations' generator.

        :param seed: an integer, a numpy ``SeedSequence``, or ``None`` for fresh entropy
        """
        self._seed = check_seed_like(seed)
        self._rng = np.random.default_rng(self._seed)
        self.seeded = True

    @property
    def generator(self) -> np.random.Generator:
        """The perturbations' own random generator."""
        return self._rng

    # ----- parameters and state, as plain data (what the model file's manifest records)
    def get_params(self) -> dict[str, Any]:
        """:return: the constructor's arguments that rebuild this noise (without its seed: see :meth:`get_state`)"""
        return {
            "initial_std": self.initial_std,
            "target_action_std": self.target_action_std,
            "adaptation_coefficient": self.adaptation_coefficient,
            "adaptation_interval": self.adaptation_interval,
            "batch_size": self.batch_size,
        }

    def get_state(self) -> dict[str, Any]:
        """
        What changes as the noise runs, as plain data: give it to :meth:`set_state` of a noise built with
        :meth:`get_params` to continue exactly where this one is.

        :return: ``std``, ``target``, ``last_distance``, ``seeded``, ``generator`` (the generator's
            ``bit_generator.state`` dict), ``last_adaptation`` and ``episode_seen`` (steps, or None),
            ``perturb_pending``, and ``perturbed_weights``, the exploring actor's weights (name -> array; None
            before it is made)
        """
        if self.perturbed_actor is not None:
            weights: dict[str, np.ndarray] | None = {
                name: value.detach().cpu().numpy().copy() for name, value in self.perturbed_actor.state_dict().items()
            }
        else:
            weights = None if self._perturbed_weights is None else dict(self._perturbed_weights)
        return {
            "std": self.std,
            "target": self.target,
            "last_distance": self.last_distance,
            "seeded": bool(self.seeded),
            "generator": dict(self._rng.bit_generator.state),
            "last_adaptation": self._last_adaptation,
            "episode_seen": self._episode_seen,
            "perturb_pending": bool(self._perturb_pending),
            "perturbed_weights": weights,
        }

    def set_state(self, state: Mapping[str, Any]) -> None:
        """
        Put back a state :meth:`get_state` returned (checked). The perturbed weights go into the exploring actor
        when it is bound (at once if it already is).

        :param state: the state, with exactly the keys of :meth:`get_state`
        :raises TypeError: for a value of the wrong type
        :raises ValueError: for missing or unknown keys, or a value out of range
        """
        owner = "AdaptiveParamNoise"
        state = state_keys(state, self.get_state(), owner)
        std = check_float(f"{owner} state's std", state["std"], low=0.0, low_open=True)
        target = check_float(f"{owner} state's target", state["target"], low=0.0)
        distance = state["last_distance"]
        if not is_number(distance) or isinstance(distance, (bool, np.bool_)):
            raise TypeError(f"{owner} state's last_distance must be a number (nan before the first), got {distance!r}")
        seeded = check_bool(f"{owner} state's seeded", state["seeded"])
        rng = generator_from_state(state["generator"], f"{owner} state's generator")
        steps = {
            key: None if state[key] is None else check_int(f"{owner} state's {key}", state[key], minimum=0)
            for key in ("last_adaptation", "episode_seen")
        }
        pending = check_bool(f"{owner} state's perturb_pending", state["perturb_pending"])
        weights = state["perturbed_weights"]
        if weights is not None:
            if not isinstance(weights, Mapping) or not all(isinstance(k, str) for k in weights):
                raise TypeError(f"{owner} state's perturbed_weights must map parameter names to arrays")
            weights = {name: np.asarray(value) for name, value in weights.items()}
        self.std, self.target, self.last_distance, self.seeded, self._rng = std, target, float(distance), seeded, rng
        self._last_adaptation, self._episode_seen = steps["last_adaptation"], steps["episode_seen"]
        self._perturb_pending = pending
        self._perturbed_weights = weights
        if weights is not None and self.perturbed_actor is not None:
            self.perturbed_actor.load_state_dict({name: th.as_tensor(value) for name, value in weights.items()})
            self._perturbed_weights = None

    def bind(self, actor: nn.Module) -> None:
        """
        Make the perturbed copies of ``actor`` (after loading, put back the saved perturbed weights).

        :param actor: the model's actor
        """
        # The copies need no optimiser: leave the actor's out of the deep copy
        memo: dict[int, Any] = {}
        if getattr(actor, "optimizer", None) is not None:
            memo[id(actor.optimizer)] = None
        self.perturbed_actor = copy.deepcopy(actor, memo)
        self._measure_actor = copy.deepcopy(actor, dict(memo))
        for module in (self.perturbed_actor, self._measure_actor):
            module.requires_grad_(False)
            module.train(False)
        if self._perturbed_weights is not None:
            state = {name: th.as_tensor(value) for name, value in self._perturbed_weights.items()}
            self.perturbed_actor.load_state_dict(state)
            self._perturbed_weights = None
        else:
            self._perturb_pending = True

    def _perturb(self, actor: nn.Module, target: nn.Module, std: float) -> None:
        target.load_state_dict(actor.state_dict())
        perturbable = _perturbable(target)
        with th.no_grad():
            for name, param in target.named_parameters():
                if name in perturbable:
                    noise = self._rng.standard_normal(tuple(param.shape))
                    param.add_(th.as_tensor(noise, dtype=param.dtype, device=param.device), alpha=std)

    def perturb(self, actor: nn.Module) -> None:
        """
        Resample the exploring actor: the actor's weights plus noise of std :attr:`std`.

        :param actor: the model's actor
        """
        assert self.perturbed_actor is not None, "bind() the parameter noise to the actor first"
        self._perturb(actor, self.perturbed_actor, self.std)
        self._perturb_pending = False

    def request_perturbation(self) -> None:
        """Resample the exploring actor before the next action (a new episode starts for every env)."""
        self._perturb_pending = True

    def adapt(self, distance: float) -> None:
        """
        Move the std towards the target: divide it by the coefficient if ``distance`` is above the target, else
        multiply it.

        :param distance: measured distance between perturbed and unperturbed actions
        """
        self.last_distance = float(distance)
        if distance > self.target:
            self.std /= self.adaptation_coefficient
        else:
            self.std *= self.adaptation_coefficient

    def measure(self, actor: nn.Module, observations: th.Tensor) -> float:
        """
        Perturb a copy of ``actor`` with the current std and return the action distance on ``observations``.

        :param actor: the model's actor
        :param observations: a batch of observations
        :return: ``sqrt(mean((mu(s) - mu_perturbed(s))**2))``
        """
        assert self._measure_actor is not None, "bind() the parameter noise to the actor first"
        self._perturb(actor, self._measure_actor, self.std)
        with th.no_grad():
            return float(th.sqrt(th.mean((actor(observations) - self._measure_actor(observations)) ** 2)).item())

    def before_action(self, model: Any, target_scale: float) -> None:
        """
        Adapt the std when due and resample the perturbation at episode starts (called before each action).

        :param model: the DDPG model
        :param target_scale: multiplier of :attr:`target_action_std` (the noise schedule's value)
        """
        self.target = self.target_action_std * target_scale
        buffer = model.replay_buffer
        due = self._last_adaptation is None or model.num_timesteps - self._last_adaptation >= self.adaptation_interval
        if due and buffer is not None and buffer.size() > 0:
            self._last_adaptation = model.num_timesteps
            batch_size = min(self.batch_size or model.batch_size, buffer.size())
            data = buffer.sample(batch_size, env=model._vec_normalize_env)
            self.adapt(self.measure(model.actor, data.observations))
        if self._perturb_pending or self._episode_seen != model._episode_num:
            self._episode_seen = model._episode_num
            self.perturb(model.actor)

    def __getstate__(self) -> dict[str, Any]:
        # The torch copies are not pickled: the perturbed weights are, as arrays, and bind() rebuilds the copies
        state = self.__dict__.copy()
        if self.perturbed_actor is not None:
            state["_perturbed_weights"] = {
                name: value.detach().cpu().numpy().copy() for name, value in self.perturbed_actor.state_dict().items()
            }
        state["perturbed_actor"] = None
        state["_measure_actor"] = None
        return state

    def __repr__(self) -> str:
        return (
            f"AdaptiveParamNoise(std={self.std:.4g}, target_action_std={self.target_action_std}, "
            f"adaptation_coefficient={self.adaptation_coefficient}, adaptation_interval={self.adaptation_interval})"
        )
