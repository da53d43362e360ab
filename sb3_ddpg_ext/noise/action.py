"""
Exploration noise for DDPG: Ornstein-Uhlenbeck and Gaussian action noise, and adaptive parameter-space noise.

The action noises (:class:`OUNoise`, :class:`GaussianNoise`, and the colored noise of
:mod:`sb3_ddpg_ext.noise.colored`) differ from SB3's in three ways:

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

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike, DTypeLike
from stable_baselines3.common.noise import (
    ActionNoise,
    NormalActionNoise,
    OrnsteinUhlenbeckActionNoise,
    VectorizedActionNoise,
)

from sb3_ddpg_ext.common.constants import NOISE_TYPES
from sb3_ddpg_ext.common.validation import check_float, check_int, is_integer
from sb3_ddpg_ext.noise.base import BaseNoise, SeedLike, as_array, state_array
from sb3_ddpg_ext.noise.colored import ColoredNoise, PinkNoise

__all__ = [
    "NOISE_TYPES",
    "BaseNoise",
    "GaussianNoise",
    "OUNoise",
    "from_sb3_noise",
    "make_action_noise",
    "noise_std",
]


def _check_theta_dt(theta: Any, dt: Any) -> tuple[float, float]:
    """OU's ``theta`` (>= 0) and ``dt`` (> 0), with ``theta * dt < 2``, as Python floats."""
    theta = check_float("theta", theta, low=0.0)
    dt = check_float("dt", dt, low=0.0, low_open=True)
    if theta * dt >= 2:
        raise ValueError(
            f"theta * dt must be below 2 for the process to stay bounded, got theta={theta:g}, dt={dt:g} "
            f"(theta * dt = {theta * dt:g})"
        )
    return theta, dt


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
        self._sigma = self._broadcast("sigma", sigma, low=0.0)

    @property
    def sigma(self) -> np.ndarray:
        """Std of the noise at ``scale`` 1."""
        return self._sigma.copy()

    @property
    def stationary_std(self) -> np.ndarray:
        return self._sigma.copy()

    def get_params(self) -> dict[str, Any]:
        return {**super().get_params(), "sigma": self._sigma.copy()}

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
        self._sigma = self._broadcast("sigma", sigma, low=0.0)
        self._theta, self._dt = _check_theta_dt(theta, dt)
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
        std = as_array("stationary_std", stationary_std, low=0.0)
        theta, dt = _check_theta_dt(theta, dt)
        if theta == 0:
            raise ValueError(
                "theta must be positive for the process to have a stationary std (theta=0 is a random walk), "
                f"got theta={theta}"
            )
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
        steps = check_int("steps", steps, minimum=0)
        a = self.autocorrelation
        if self._theta == 0:
            return self._sigma * math.sqrt(self._dt * steps)
        return self._sigma * math.sqrt(self._dt * (1.0 - a ** (2 * steps)) / (1.0 - a**2))

    @property
    def state(self) -> np.ndarray:
        """Current state ``x`` of the process, shape ``(n_envs, *action_shape)`` (a copy)."""
        return self._state.copy()

    def get_params(self) -> dict[str, Any]:
        return {
            **super().get_params(),
            "sigma": self._sigma.copy(),
            "theta": self._theta,
            "dt": self._dt,
            "initial_noise": None if self.initial_noise is None else np.array(self.initial_noise, dtype=np.float64),
        }

    def get_state(self) -> dict[str, Any]:
        """:return: the base class's state and ``state``, the process ``x`` of each env"""
        return {**super().get_state(), "state": self._state.copy()}

    def _checked_state(self, state: Any, owner: str) -> dict[str, Any]:
        return {"_state": state_array(state["state"], f"{owner} state's state", (self._n_envs, *self._mu.shape))}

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

    As in the Zoo, ``noise_std`` is ``sigma`` for every type, so for Ornstein-Uhlenbeck noise it is the scale of
    the increments, not the stationary std (which is about 1.83 times larger with the default theta and dt); for
    colored noise it is the std of each step, as for Gaussian noise.

    :param noise_type: ``"normal"`` or ``"ornstein-uhlenbeck"`` (the Zoo's names), ``"colored"`` or ``"pink"``
        (:data:`NOISE_TYPES`)
    :param noise_std: sigma, a number or one value per action dimension
    :param action_space: the action space (or the number of action dimensions)
    :param n_envs: number of parallel envs
    :param seed: seed of the noise's generator (``None``: seeded from the model's seed)
    :param kwargs: further arguments of :class:`OUNoise` (``theta``, ``dt``, ``initial_noise``), or of
        :class:`~sb3_ddpg_ext.noise.ColoredNoise` (``horizon``, needed, and ``beta``, needed for ``"colored"``;
        ``"pink"`` is beta 1 and takes none)
    :return: the noise
    """
    if is_integer(action_space):
        shape: tuple[int, ...] = (check_int("action_space (the number of action dimensions)", action_space, 1),)
    elif hasattr(action_space, "shape"):
        shape = tuple(action_space.shape)
    else:
        raise TypeError(f"action_space must be a Box or a number of action dimensions, got {action_space!r}")
    mean = np.zeros(shape)
    kind = noise_type.strip().lower() if isinstance(noise_type, str) else noise_type
    if kind == "normal":
        if kwargs:
            raise TypeError(f"normal noise takes no {sorted(kwargs)}")
        return GaussianNoise(mean, noise_std, n_envs=n_envs, seed=seed)
    if kind == "ornstein-uhlenbeck":
        return OUNoise(mean, noise_std, n_envs=n_envs, seed=seed, **kwargs)
    if kind in ("colored", "pink"):
        needed = ["horizon", "beta"] if kind == "colored" else ["horizon"]
        missing, extra = [k for k in needed if k not in kwargs], sorted(set(kwargs) - set(needed))
        if missing or extra:
            beta = " (pink noise is colored noise of beta 1: for another beta use 'colored')" if "beta" in extra else ""
            wanted = "horizon (the episode length) and beta" if kind == "colored" else "horizon (the episode length)"
            raise TypeError(f"{kind} noise takes {wanted}, got {sorted(kwargs) or 'none'}{beta}")
        if kind == "pink":
            return PinkNoise(mean, noise_std, kwargs["horizon"], n_envs=n_envs, seed=seed)
        return ColoredNoise(mean, noise_std, kwargs["beta"], kwargs["horizon"], n_envs=n_envs, seed=seed)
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


def from_sb3_noise(noise: ActionNoise | None, action_shape: tuple[int, ...] | None = None) -> ActionNoise | None:
    """
    SB3's Gaussian or Ornstein-Uhlenbeck noise as the package's equivalent, which has a ``scale`` a schedule sets.

    ``NormalActionNoise`` becomes a :class:`GaussianNoise`, ``OrnsteinUhlenbeckActionNoise`` an :class:`OUNoise`,
    with the same mean, sigma, theta, dt, initial noise, output dtype and current OU state: at scale 1 the process
    is SB3's. (SB3 resets its OU process to 0, not to the mean, when ``initial_noise`` is None; the conversion keeps
    that.) Inside SB3's ``VectorizedActionNoise`` (SB3's wrapping with several envs) the result has one state per
    env, ``n_envs`` of the wrapper, and :class:`sb3_ddpg_ext.DDPG` may resize it to its envs later. The new noise
    has its own generator, unseeded: :class:`sb3_ddpg_ext.DDPG` seeds it from the model's seed (call ``seed()``
    otherwise). Only these exact classes are converted (a subclass may draw differently); anything else, our
    noises and None included, is returned as given.

    :class:`sb3_ddpg_ext.DDPG` calls this when it is given SB3's noise together with a ``noise_schedule``.

    :param noise: an action noise, or None
    :param action_shape: the action space's shape, to give a scalar ``mean`` its shape (SB3 accepts a scalar mean;
        the package's noise needs one value per action dimension)
    :return: the converted noise, or ``noise`` itself
    """
    members: list[ActionNoise] | None = None
    base = noise
    if type(noise) is VectorizedActionNoise:  # (the package's noises are virtual subclasses of it: exact type)
        base, members = noise.base_noise, list(noise.noises)
    n_envs = 1 if members is None else len(members)
    if type(base) is not NormalActionNoise and type(base) is not OrnsteinUhlenbeckActionNoise:
        return noise
    mean = np.asarray(base._mu, dtype=np.float64)
    if mean.ndim == 0 and action_shape is not None:
        mean = np.full(action_shape, float(mean))
    converted: BaseNoise
    if type(base) is NormalActionNoise:
        converted = GaussianNoise(mean, base._sigma, n_envs=n_envs, dtype=base._dtype)
    else:
        assert isinstance(base, OrnsteinUhlenbeckActionNoise)
        initial = base.initial_noise
        if initial is None and np.any(mean != 0):
            initial = np.zeros_like(mean)  # SB3's reset value
        ou = OUNoise(mean, base._sigma, base._theta, base._dt, initial_noise=initial, n_envs=n_envs, dtype=base._dtype)
        for i, member in enumerate(members if members is not None else [base]):
            state = getattr(member, "noise_prev", None)  # where SB3's process is now
            if state is not None:
                ou._state[i] = np.broadcast_to(np.asarray(state, dtype=np.float64), mean.shape)
        converted = ou
    # Sized by SB3's wrapper, from the model's envs: the model may size it again
    converted._n_envs_from_model = members is not None
    return converted
