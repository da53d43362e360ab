"""
Exploration noise for DDPG: Ornstein-Uhlenbeck and Gaussian action noise, and adaptive parameter-space noise.

The action noises (:class:`OUNoise`, :class:`GaussianNoise`) differ from SB3's in three ways:

* each draws from its **own generator** (``numpy.random.Generator``), seeded from ``seed`` or, when that is ``None``,
  from the model's seed when :class:`sb3_ddpg_ext.DDPG` builds it; the generator's state is saved with the model;
* they are **natively vectorised**: with ``n_envs > 1`` they keep one independent state per env, return an array
  of shape ``(n_envs, *action_shape)`` and ``reset(indices)`` resets exactly the listed envs. They are registered
  as virtual subclasses of SB3's ``VectorizedActionNoise`` so that SB3 does not wrap them (its wrapper deep-copies
  the noise, which would copy the generator and give every env the same noise);
* they have a ``scale``, a multiplier of the noise around its mean, which a schedule sets during training
  (``DDPG(noise_schedule=...)``).

**Ornstein-Uhlenbeck noise and dt.** :class:`OUNoise` runs the discretised process
``x <- x + theta * (mean - x) * dt + sigma * sqrt(dt) * N(0, 1)``. With ``a = 1 - theta * dt`` this is an AR(1)
process ``x - mean <- a * (x - mean) + sigma * sqrt(dt) * N(0, 1)``, so once stationary its variance ``V`` solves
``V = a**2 * V + sigma**2 * dt``::

    stationary std = sigma * sqrt(dt / (1 - (1 - theta * dt)**2)) = sigma / sqrt(theta * (2 - theta * dt))

and its lag-1 autocorrelation is ``a = 1 - theta * dt``. SB3 (and OpenAI Baselines) use ``dt = 0.01``; rllab's
``OUStrategy`` has no ``dt``, which is ``dt = 1``. With ``theta = 0.15`` the stationary std is about ``1.83 *
sigma`` for ``dt = 0.01`` and ``1.90 * sigma`` for ``dt = 1``: nearly the same. What ``dt`` changes is the *time
scale*: successive values are correlated over about ``1 / (theta * dt)`` steps, 667 steps for ``dt = 0.01`` and 7
for ``dt = 1``, and started from ``mean`` the process takes that long to grow to its stationary std. With ``dt =
0.01`` and episodes of 200 steps (Pendulum) the noise is reset before it gets there: :meth:`OUNoise.std_after` gives
the std after ``t`` steps. :meth:`OUNoise.from_stationary_std` builds the process from the stationary std you want.
"""

import copy
import math
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from numpy.typing import ArrayLike, DTypeLike
from stable_baselines3.common.noise import (
    ActionNoise,
    NormalActionNoise,
    OrnsteinUhlenbeckActionNoise,
    VectorizedActionNoise,
)
from torch import nn

from sb3_ddpg_ext.schedules import Schedule, parse_schedule

__all__ = [
    "NOISE_TYPES",
    "AdaptiveParamNoise",
    "BaseNoise",
    "ExplorationController",
    "GaussianNoise",
    "OUNoise",
    "make_action_noise",
    "noise_std",
]

# Distinct streams derived from the model's seed, so that the action noise and the parameter noise do not draw
# the same numbers (and neither draws NumPy's global ones).
_ACTION_NOISE_STREAM = 0x0A17
_PARAM_NOISE_STREAM = 0x9A2A

SeedLike = int | np.random.SeedSequence | None


def _seed_sequence(model_seed: int, stream: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(entropy=abs(int(model_seed)), spawn_key=(stream,))


def _check_seed(seed: Any) -> SeedLike:
    if seed is None or isinstance(seed, np.random.SeedSequence):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise TypeError(f"seed must be a non-negative integer, a numpy SeedSequence or None, got {seed!r}")
    return int(seed)


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


class BaseNoise(ActionNoise):
    """
    Base class of the action noises: own generator, one state per env, a ``scale``.

    :param mean: mean of the noise, an array of the action's shape (one value per action dimension)
    :param n_envs: number of parallel envs, each with its own state; with 1 the noise has the action's shape, with
        more it has shape ``(n_envs, *action_shape)``
    :param seed: seed of the noise's generator; ``None`` leaves it to be seeded from the model's seed (or from fresh
        entropy if the model has no seed)
    :param dtype: type of the output noise
    """

    def __init__(self, mean: ArrayLike, n_envs: int = 1, seed: SeedLike = None, dtype: DTypeLike = np.float32):
        super().__init__()
        mean_array = np.array(mean, dtype=np.float64)
        if mean_array.ndim == 0:
            raise ValueError(
                f"mean must be an array with one value per action dimension, got the scalar {mean!r}; "
                "write e.g. np.zeros(env.action_space.shape)"
            )
        if not np.all(np.isfinite(mean_array)):
            raise ValueError(f"mean must be finite, got {mean_array}")
        self._mu = mean_array
        self._n_envs = _positive_int("n_envs", n_envs)
        self._dtype = dtype
        self._seed = _check_seed(seed)
        self._rng = np.random.default_rng(self._seed)
        # Seeded explicitly (here or by ``seed()``, e.g. from the model's seed): the model then leaves it alone
        self.seeded = self._seed is not None
        # Set to True when DDPG resized the noise to its number of envs (it may resize it again on load)
        self._n_envs_from_model = False
        self._scale = 1.0

    def _broadcast(self, name: str, value: ArrayLike) -> np.ndarray:
        array = np.array(value, dtype=np.float64)
        try:
            return np.broadcast_to(array, self._mu.shape).copy()
        except ValueError as error:
            raise ValueError(
                f"{name} of shape {array.shape} does not match mean of shape {self._mu.shape}: {name}={value!r}"
            ) from error

    # ----- properties
    @property
    def mean(self) -> np.ndarray:
        """Mean of the noise, of the action's shape."""
        return self._mu.copy()

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of the action the noise is for (the shape of ``mean``)."""
        return self._mu.shape

    @property
    def n_envs(self) -> int:
        """Number of envs, each with its own noise state."""
        return self._n_envs

    @property
    def scale(self) -> float:
        """Multiplier of the noise around its mean, set by the noise schedule (1: the noise as built)."""
        return self._scale

    @scale.setter
    def scale(self, value: float) -> None:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise TypeError(f"noise scale must be a number, got {value!r}")
        if not math.isfinite(value) or value < 0:
            raise ValueError(f"noise scale must be a finite, non-negative number, got {value}")
        self._scale = float(value)

    @property
    def stationary_std(self) -> np.ndarray:
        """Std of the noise (per action dimension) at ``scale`` 1, once the process is stationary."""
        raise NotImplementedError

    @property
    def current_std(self) -> np.ndarray:
        """Std of the noise (per action dimension) at the current ``scale``: ``scale * stationary_std``."""
        return self._scale * self.stationary_std

    @property
    def generator(self) -> np.random.Generator:
        """The noise's own random generator."""
        return self._rng

    # ----- seeding, resizing, resetting
    def seed(self, seed: SeedLike = None) -> None:
        """
        Reseed the noise's generator (and reset the noise).

        :param seed: an integer, a numpy ``SeedSequence``, or ``None`` for fresh entropy
        """
        self._seed = _check_seed(seed)
        self._rng = np.random.default_rng(self._seed)
        self.seeded = True
        self.reset()

    def set_n_envs(self, n_envs: int) -> None:
        """
        Change the number of envs (each gets a fresh state, as after ``reset()``).

        :param n_envs: the new number of envs
        """
        self._n_envs = _positive_int("n_envs", n_envs)
        self._resize()
        self.reset()

    def _resize(self) -> None:
        """Reallocate the per-env state for ``self._n_envs`` envs."""

    def _env_indices(self, indices: Iterable[int] | None) -> list[int]:
        if indices is None:
            return list(range(self._n_envs))
        chosen = [int(i) for i in indices]
        bad = [i for i in chosen if not 0 <= i < self._n_envs]
        if bad:
            raise ValueError(
                f"reset(indices={chosen}) names envs {bad}, but this noise has n_envs={self._n_envs}: "
                f"build it with n_envs=env.num_envs (or let sb3_ddpg_ext.DDPG size it)"
            )
        return chosen

    def reset(self, indices: Iterable[int] | None = None) -> None:
        """
        Reset the noise state of the listed envs (all envs when ``indices`` is None) to its initial value.

        :param indices: the envs whose episode ended
        """
        self._reset(self._env_indices(indices))

    def _reset(self, indices: list[int]) -> None:
        """Reset the state of the given envs (nothing to do for a memoryless noise)."""

    def _standard_normal(self) -> np.ndarray:
        return self._rng.standard_normal((self._n_envs, *self._mu.shape))

    def _output(self, per_env: np.ndarray) -> np.ndarray:
        out = per_env[0] if self._n_envs == 1 else per_env
        return out.astype(self._dtype)


# SB3 wraps any noise that is not a VectorizedActionNoise when there are several envs, deep-copying it once per env.
# Ours already keeps one state per env, and a deep copy would copy its generator too (every env the same noise).
VectorizedActionNoise.register(BaseNoise)  # type: ignore[type-abstract]


class GaussianNoise(BaseNoise):
    """
    Gaussian action noise ``mean + scale * sigma * N(0, 1)``, independent across steps and envs.

    :param mean: mean of the noise, an array of the action's shape
    :param sigma: std of the noise (a number or an array of the action's shape), >= 0
    :param n_envs: number of parallel envs; with more than 1 the noise has shape ``(n_envs, *action_shape)``
    :param seed: seed of the noise's generator (``None``: seeded from the model's seed)
    :param dtype: type of the output noise
    """

    def __init__(
        self,
        mean: ArrayLike,
        sigma: ArrayLike,
        n_envs: int = 1,
        seed: SeedLike = None,
        dtype: DTypeLike = np.float32,
    ):
        super().__init__(mean, n_envs=n_envs, seed=seed, dtype=dtype)
        self._sigma = self._broadcast("sigma", sigma)
        if not np.all(np.isfinite(self._sigma)) or np.any(self._sigma < 0):
            raise ValueError(f"sigma must be finite and non-negative, got sigma={self._sigma}")

    @property
    def sigma(self) -> np.ndarray:
        """Std of the noise at ``scale`` 1."""
        return self._sigma.copy()

    @property
    def stationary_std(self) -> np.ndarray:
        return self._sigma.copy()

    def __call__(self) -> np.ndarray:
        return self._output(self._mu + self._scale * self._sigma * self._standard_normal())

    def __repr__(self) -> str:
        return f"GaussianNoise(mean={self._mu}, sigma={self._sigma}, n_envs={self._n_envs}, scale={self._scale})"


class OUNoise(BaseNoise):
    """
    Ornstein-Uhlenbeck action noise: temporally correlated, mean-reverting (Uhlenbeck and Ornstein 1930).

    Each call advances ``x <- x + theta * (mean - x) * dt + sigma * sqrt(dt) * N(0, 1)`` (one state per env) and
    returns ``mean + scale * (x - mean)``; the schedule's ``scale`` therefore acts at once and does not change the
    process itself. The stationary std is ``sigma / sqrt(theta * (2 - theta * dt))`` (see the module's
    documentation); ask for it directly with :meth:`from_stationary_std`.

    :param mean: mean the process reverts to, an array of the action's shape
    :param sigma: scale of the random increments (a number or an array of the action's shape), >= 0
    :param theta: rate of mean reversion, >= 0 (0: a random walk, which has no stationary std)
    :param dt: time step of the discretisation, > 0, with ``theta * dt < 2``. SB3 uses 0.01 (the default here too),
        rllab effectively 1: same stationary std to within 4%, but a correlation time ``1 / (theta * dt)`` of 667
        and 7 steps respectively
    :param initial_noise: state of the process after a reset (a number or an array of the action's shape;
        ``None``: the mean)
    :param n_envs: number of parallel envs; with more than 1 the noise has shape ``(n_envs, *action_shape)``
    :param seed: seed of the noise's generator (``None``: seeded from the model's seed)
    :param dtype: type of the output noise
    """

    def __init__(
        self,
        mean: ArrayLike,
        sigma: ArrayLike,
        theta: float = 0.15,
        dt: float = 1e-2,
        initial_noise: ArrayLike | None = None,
        n_envs: int = 1,
        seed: SeedLike = None,
        dtype: DTypeLike = np.float32,
    ):
        super().__init__(mean, n_envs=n_envs, seed=seed, dtype=dtype)
        self._sigma = self._broadcast("sigma", sigma)
        if not np.all(np.isfinite(self._sigma)) or np.any(self._sigma < 0):
            raise ValueError(f"sigma must be finite and non-negative, got sigma={self._sigma}")
        for name, value in (("theta", theta), ("dt", dt)):
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise TypeError(f"{name} must be a number, got {value!r}")
        if not math.isfinite(theta) or theta < 0:
            raise ValueError(f"theta must be a finite, non-negative number, got theta={theta}")
        if not math.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt must be a finite, positive number, got dt={dt}")
        if theta * dt >= 2:
            raise ValueError(
                f"theta * dt must be below 2 for the process to stay bounded, got theta={theta}, dt={dt} "
                f"(theta * dt = {theta * dt})"
            )
        self._theta = float(theta)
        self._dt = float(dt)
        self._initial = self._mu.copy() if initial_noise is None else self._broadcast("initial_noise", initial_noise)
        self.initial_noise = None if initial_noise is None else self._initial.copy()
        self._state = np.empty((self._n_envs, *self._mu.shape))
        self.reset()

    @classmethod
    def from_stationary_std(
        cls,
        mean: ArrayLike,
        stationary_std: ArrayLike,
        theta: float = 0.15,
        dt: float = 1e-2,
        **kwargs: Any,
    ) -> "OUNoise":
        """
        Build the process whose stationary std is ``stationary_std``: ``sigma = std * sqrt(theta * (2 - theta * dt))``.

        :param mean: mean the process reverts to, an array of the action's shape
        :param stationary_std: the std wanted once the process is stationary (number or array), >= 0
        :param theta: rate of mean reversion, > 0 (a random walk has no stationary std)
        :param dt: time step, > 0
        :param kwargs: ``initial_noise``, ``n_envs``, ``seed``, ``dtype``, as for :class:`OUNoise`
        :return: the noise
        """
        std = np.array(stationary_std, dtype=np.float64)
        if not np.all(np.isfinite(std)) or np.any(std < 0):
            raise ValueError(f"stationary_std must be finite and non-negative, got {stationary_std!r}")
        if isinstance(theta, bool) or not isinstance(theta, (int, float, np.integer, np.floating)) or theta <= 0:
            raise ValueError(f"theta must be positive for the process to have a stationary std, got theta={theta!r}")
        if isinstance(dt, bool) or not isinstance(dt, (int, float, np.integer, np.floating)) or dt <= 0:
            raise ValueError(f"dt must be a finite, positive number, got dt={dt!r}")
        if theta * dt >= 2:
            raise ValueError(f"theta * dt must be below 2, got theta={theta}, dt={dt}")
        sigma = std * math.sqrt(theta * (2.0 - theta * dt))
        return cls(mean, sigma, theta=theta, dt=dt, **kwargs)

    @property
    def sigma(self) -> np.ndarray:
        """Scale of the random increments."""
        return self._sigma.copy()

    @property
    def theta(self) -> float:
        """Rate of mean reversion."""
        return self._theta

    @property
    def dt(self) -> float:
        """Time step of the discretisation."""
        return self._dt

    @property
    def autocorrelation(self) -> float:
        """Lag-1 autocorrelation of the stationary process, ``1 - theta * dt``."""
        return 1.0 - self._theta * self._dt

    @property
    def stationary_std(self) -> np.ndarray:
        """``sigma * sqrt(dt / (1 - (1 - theta * dt)**2))``, infinite when ``theta`` is 0."""
        if self._theta == 0:
            return np.full(self._mu.shape, np.inf)
        return self._sigma / math.sqrt(self._theta * (2.0 - self._theta * self._dt))

    def std_after(self, steps: int) -> np.ndarray:
        """
        Std of the process ``steps`` steps after a reset to its mean (at ``scale`` 1).

        ``sigma * sqrt(dt * (1 - a**(2 * steps)) / (1 - a**2))`` with ``a = 1 - theta * dt``: it approaches
        :attr:`stationary_std` after about ``1 / (theta * dt)`` steps.

        :param steps: number of steps since the reset, >= 0
        :return: the std per action dimension
        """
        if steps < 0:
            raise ValueError(f"steps must be non-negative, got {steps}")
        a = self.autocorrelation
        if self._theta == 0:
            return self._sigma * math.sqrt(self._dt * steps)
        return self._sigma * math.sqrt(self._dt * (1.0 - a ** (2 * steps)) / (1.0 - a**2))

    @property
    def state(self) -> np.ndarray:
        """Current state ``x`` of the process, shape ``(n_envs, *action_shape)`` (a copy)."""
        return self._state.copy()

    def _resize(self) -> None:
        self._state = np.empty((self._n_envs, *self._mu.shape))

    def _reset(self, indices: list[int]) -> None:
        self._state[indices] = self._initial

    def __call__(self) -> np.ndarray:
        self._state += (
            self._theta * (self._mu - self._state) * self._dt
            + self._sigma * math.sqrt(self._dt) * self._standard_normal()
        )
        return self._output(self._mu + self._scale * (self._state - self._mu))

    def __repr__(self) -> str:
        return (
            f"OUNoise(mean={self._mu}, sigma={self._sigma}, theta={self._theta}, dt={self._dt}, "
            f"n_envs={self._n_envs}, scale={self._scale})"
        )


NOISE_TYPES = ("normal", "ornstein-uhlenbeck")


def make_action_noise(
    noise_type: str,
    noise_std: float | ArrayLike,
    action_space: spaces.Box | int,
    n_envs: int = 1,
    seed: SeedLike = None,
    **kwargs: Any,
) -> BaseNoise:
    """
    Build an action noise from the RL Zoo's ``noise_type`` and ``noise_std`` hyperparameters.

    As in the Zoo, ``noise_std`` is ``sigma`` for both types, so for Ornstein-Uhlenbeck noise it is the scale of
    the increments, not the stationary std (which is about 1.83 times larger with the default theta and dt).

    :param noise_type: ``"normal"`` or ``"ornstein-uhlenbeck"`` (the Zoo's names)
    :param noise_std: sigma, a number or one value per action dimension
    :param action_space: the action space (or the number of action dimensions)
    :param n_envs: number of parallel envs
    :param seed: seed of the noise's generator (``None``: seeded from the model's seed)
    :param kwargs: further arguments of :class:`OUNoise` (``theta``, ``dt``, ``initial_noise``)
    :return: the noise
    """
    shape = (int(action_space),) if isinstance(action_space, (int, np.integer)) else action_space.shape
    mean = np.zeros(shape)
    kind = noise_type.strip().lower() if isinstance(noise_type, str) else noise_type
    if kind == "normal":
        if kwargs:
            raise TypeError(f"normal noise takes no {sorted(kwargs)}")
        return GaussianNoise(mean, noise_std, n_envs=n_envs, seed=seed)
    if kind == "ornstein-uhlenbeck":
        return OUNoise(mean, noise_std, n_envs=n_envs, seed=seed, **kwargs)
    raise ValueError(f"unknown noise_type {noise_type!r}: expected one of {NOISE_TYPES}")


def noise_std(noise: ActionNoise | None) -> float | None:
    """
    The std of an action noise, averaged over action dimensions, at its current scale (stationary std for OU).

    :param noise: one of ours, SB3's ``NormalActionNoise`` or ``OrnsteinUhlenbeckActionNoise`` (also inside a
        ``VectorizedActionNoise``), or None
    :return: the std, or None for noises it does not know
    """
    if isinstance(noise, BaseNoise):
        return float(np.mean(noise.current_std))
    if isinstance(noise, VectorizedActionNoise):
        noise = noise.base_noise
    if isinstance(noise, NormalActionNoise):
        return float(np.mean(noise._sigma))
    if isinstance(noise, OrnsteinUhlenbeckActionNoise):
        theta, dt = noise._theta, noise._dt
        return float(np.mean(noise._sigma)) / math.sqrt(theta * (2 - theta * dt)) if theta > 0 else math.inf
    return None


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
        for name, value in (("initial_std", initial_std), ("target_action_std", target_action_std)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < math.inf:
                raise ValueError(f"{name} must be a finite, positive number, got {name}={value!r}")
        if isinstance(adaptation_coefficient, bool) or not isinstance(adaptation_coefficient, (int, float)):
            raise TypeError(f"adaptation_coefficient must be a number, got {adaptation_coefficient!r}")
        if not 1 < adaptation_coefficient < math.inf:
            raise ValueError(f"adaptation_coefficient must be above 1, got {adaptation_coefficient}")
        self.initial_std = float(initial_std)
        self.target_action_std = float(target_action_std)
        self.adaptation_coefficient = float(adaptation_coefficient)
        self.adaptation_interval = _positive_int("adaptation_interval", adaptation_interval)
        self.batch_size = None if batch_size is None else _positive_int("batch_size", batch_size)
        self.std = self.initial_std
        self.target = self.target_action_std
        self.last_distance = math.nan
        self._seed = _check_seed(seed)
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
        self._seed = _check_seed(seed)
        self._rng = np.random.default_rng(self._seed)
        self.seeded = True

    @property
    def generator(self) -> np.random.Generator:
        """The perturbations' own random generator."""
        return self._rng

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


class ExplorationController:
    """
    The exploration of a :class:`sb3_ddpg_ext.DDPG`: applies the noise schedule, runs parameter noise, seeds and
    sizes the action noise, logs. The model holds one as ``model.exploration``; it is saved with the model.

    The action noise itself stays where SB3 keeps it, ``model.action_noise``.

    :param noise_schedule: multiplier of the noise as a function of ``progress_remaining`` (anything
        :func:`sb3_ddpg_ext.schedules.parse_schedule` takes), or None for none
    :param param_noise: an :class:`AdaptiveParamNoise`, a number (its ``target_action_std``), or None
    """

    def __init__(
        self,
        noise_schedule: "float | str | Schedule | Callable[[float], float] | None" = None,
        param_noise: "AdaptiveParamNoise | float | None" = None,
    ):
        self.set_noise_schedule(noise_schedule)
        self.set_param_noise(param_noise)

    def set_noise_schedule(self, noise_schedule: "float | str | Schedule | Callable[[float], float] | None") -> None:
        """
        Replace the noise schedule (``DDPG.load(path, noise_schedule=...)`` comes here too).

        :param noise_schedule: as for the constructor
        """
        self.schedule = None if noise_schedule is None else parse_schedule(noise_schedule)
        self.scale = 1.0 if self.schedule is None else self._scheduled(1.0)

    def set_param_noise(self, param_noise: "AdaptiveParamNoise | float | None") -> None:
        """
        Replace the parameter noise (``DDPG.load(path, param_noise=...)`` comes here too).

        :param param_noise: as for the constructor
        """
        if param_noise is None or isinstance(param_noise, AdaptiveParamNoise):
            self.param_noise = param_noise
        elif isinstance(param_noise, (int, float)) and not isinstance(param_noise, bool):
            self.param_noise = AdaptiveParamNoise(target_action_std=float(param_noise))
        else:
            raise TypeError(
                f"param_noise must be an AdaptiveParamNoise, a target action std (number) or None, got {param_noise!r}"
            )

    def _scheduled(self, progress_remaining: float) -> float:
        assert self.schedule is not None
        value = self.schedule(progress_remaining)
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise TypeError(
                f"noise_schedule must return a number, got {value!r} at progress_remaining={progress_remaining}"
            )
        if not math.isfinite(value) or value < 0:
            raise ValueError(
                f"noise_schedule must return a finite, non-negative number, got {value} "
                f"at progress_remaining={progress_remaining}"
            )
        return float(value)

    def _check_action_noise(self, model: Any) -> None:
        noise = model.action_noise
        if noise is None:
            if self.schedule is not None and self.param_noise is None:
                raise ValueError(
                    f"noise_schedule={self.schedule!r} was given but there is no noise to scale: "
                    "pass action_noise (OUNoise or GaussianNoise) or param_noise"
                )
            return
        if not isinstance(noise, BaseNoise):
            if self.schedule is not None:
                raise TypeError(
                    f"noise_schedule needs an action noise with a scale, from sb3_ddpg_ext.noise (OUNoise, "
                    f"GaussianNoise); got {noise!r}. SB3's noise classes work unscheduled."
                )
            return
        if model.action_space is not None and noise.shape != model.action_space.shape:
            raise ValueError(
                f"the action noise has shape {noise.shape} (its mean) but the action space {model.action_space} has "
                f"shape {model.action_space.shape}: build it with mean=np.zeros({model.action_space.shape})"
            )
        n_envs = model.env.num_envs if model.env is not None else model.n_envs
        if n_envs is not None and noise.n_envs != n_envs:
            if noise.n_envs == 1 or noise._n_envs_from_model:
                noise.set_n_envs(n_envs)
                noise._n_envs_from_model = True
            else:
                raise ValueError(
                    f"the action noise has n_envs={noise.n_envs} but the model has {n_envs} envs: build it with "
                    f"n_envs={n_envs} (or 1, and the model sizes it)"
                )
        if not noise.seeded and model.seed is not None:
            noise.seed(_seed_sequence(model.seed, _ACTION_NOISE_STREAM))

    def setup(self, model: Any) -> None:
        """
        Check the action noise against the model, seed the noises from the model's seed, make the perturbed actor.

        Called from ``DDPG._setup_model`` (also when loading, where the saved generators are kept).

        :param model: the DDPG model
        """
        self._check_action_noise(model)
        if self.param_noise is not None:
            if not self.param_noise.seeded and model.seed is not None:
                self.param_noise.seed(_seed_sequence(model.seed, _PARAM_NOISE_STREAM))
            self.param_noise.bind(model.actor)

    def setup_learn(self, model: Any) -> None:
        """
        Before SB3's ``_setup_learn``, at the start of each ``learn`` call: size and seed an action noise set after
        construction; resample the parameter perturbation (SB3 resets the action noise at this point too).

        :param model: the DDPG model
        """
        self._check_action_noise(model)
        if self.param_noise is not None:
            self.param_noise.request_perturbation()

    def progress_remaining(self, model: Any) -> float:
        """
        SB3's progress remaining, ``1 - num_timesteps / total_timesteps``, computed now.

        SB3 updates ``model._current_progress_remaining`` after each step; at the first step of a ``learn`` call it
        still holds the previous call's last value, which this avoids.

        :param model: the DDPG model
        :return: the progress remaining
        """
        total = model._total_timesteps
        return 1.0 - float(model.num_timesteps) / float(total) if total > 0 else 1.0

    def before_action(self, model: Any, learning_starts: int) -> None:
        """
        Set the noise scale from the schedule; parameter noise: adapt, resample. Called before each action.

        :param model: the DDPG model
        :param learning_starts: steps of uniform random actions before the policy acts
        """
        if self.schedule is not None:
            self.scale = self._scheduled(self.progress_remaining(model))
            if isinstance(model.action_noise, BaseNoise):
                model.action_noise.scale = self.scale
        if self.param_noise is not None and model.num_timesteps >= learning_starts:
            self.param_noise.before_action(model, self.scale)

    def uses_perturbed_actor(self, model: Any, learning_starts: int) -> bool:
        """
        :param model: the DDPG model
        :param learning_starts: steps of uniform random actions before the policy acts
        :return: whether the next action comes from the perturbed actor
        """
        return self.param_noise is not None and model.num_timesteps >= learning_starts

    def perturbed_action(
        self, model: Any, action_noise: ActionNoise | None, n_envs: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        The action of the perturbed actor (plus action noise, if any), as SB3's ``_sample_action`` returns it.

        :param model: the DDPG model
        :param action_noise: the action noise to add, or None
        :param n_envs: number of envs
        :return: the action for the env and the scaled action for the replay buffer
        """
        assert self.param_noise is not None and self.param_noise.perturbed_actor is not None
        obs_tensor, _ = model.policy.obs_to_tensor(model._last_obs)
        with th.no_grad():
            scaled_action = self.param_noise.perturbed_actor(obs_tensor).cpu().numpy()
        scaled_action = scaled_action.reshape((n_envs, *model.action_space.shape))
        if action_noise is not None:
            scaled_action = np.clip(scaled_action + action_noise(), -1, 1)
        return model.policy.unscale_action(scaled_action), scaled_action

    def record(self, model: Any) -> None:
        """
        Log the noise: ``rollout/noise_std`` (mean over action dimensions, stationary std for OU, at the current
        scale), ``rollout/noise_scale``; for parameter noise ``rollout/param_noise_std``,
        ``rollout/param_noise_distance`` and ``rollout/param_noise_target``.

        :param model: the DDPG model
        """
        std = noise_std(model.action_noise)
        if std is not None:
            model.logger.record("rollout/noise_std", std)
        if self.schedule is not None:
            model.logger.record("rollout/noise_scale", self.scale)
        if self.param_noise is not None:
            model.logger.record("rollout/param_noise_std", self.param_noise.std)
            model.logger.record("rollout/param_noise_distance", self.param_noise.last_distance)
            model.logger.record("rollout/param_noise_target", self.param_noise.target)

    def __repr__(self) -> str:
        return f"ExplorationController(noise_schedule={self.schedule!r}, param_noise={self.param_noise!r})"
