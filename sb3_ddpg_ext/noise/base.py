"""
What the action noise and the parameter noise share: seeding from the model's seed, the checks of their array
arguments, their generators' state as plain data, and :class:`BaseNoise`, the base class of the action noises (own
generator, one state per env, a scale).

The scalar checks are :mod:`sb3_ddpg_ext.common.validation`'s (NumPy scalars accepted, booleans refused).

**State kept by its owner.** Each noise gives its constructor's arguments with ``get_params()`` and what changes as
it runs with ``get_state()``, as plain data (numbers, booleans, NumPy arrays, the generator's
``bit_generator.state`` dict), and takes the latter back with ``set_state()``, which checks it. The model file's
manifest (:mod:`sb3_ddpg_ext.persistence`) writes and reads noise through these methods only, so that the noise's
private attributes can change without breaking saved models.
"""

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, DTypeLike
from stable_baselines3.common.noise import ActionNoise, VectorizedActionNoise

from sb3_ddpg_ext.common.validation import check_bool, check_float, check_int, check_seed, is_integer

__all__ = ["BaseNoise", "SeedLike", "generator_from_state"]

SeedLike = int | np.random.SeedSequence | None

#: The bit generators a noise's ``set_state`` rebuilds from a ``bit_generator.state`` dict (NumPy's, by name)
BIT_GENERATORS: dict[str, type[np.random.BitGenerator]] = {
    "PCG64": np.random.PCG64,
    "PCG64DXSM": np.random.PCG64DXSM,
    "SFC64": np.random.SFC64,
    "Philox": np.random.Philox,
    "MT19937": np.random.MT19937,
}


def generator_from_state(state: Any, name: str = "generator") -> np.random.Generator:
    """
    A generator in the state ``state`` (a ``Generator.bit_generator.state`` dict).

    :param state: the state dict, whose ``"bit_generator"`` names one of :data:`BIT_GENERATORS`
    :param name: named in errors
    :return: a new generator
    :raises ValueError: for another bit generator or a state NumPy refuses
    """
    kind = state.get("bit_generator") if isinstance(state, Mapping) else None
    if kind not in BIT_GENERATORS:
        raise ValueError(
            f"{name} must be a bit generator's state dict naming one of {sorted(BIT_GENERATORS)}, got {state!r:.200}"
        )
    bit_generator = BIT_GENERATORS[kind]()
    try:
        bit_generator.state = dict(state)  # NumPy checks the keys and the integers
    except (TypeError, ValueError, KeyError, OverflowError) as error:
        raise ValueError(f"{name}: bad {kind} state: {error!r}") from None
    return np.random.Generator(bit_generator)


def state_keys(state: Any, expected: Iterable[str], owner: str) -> Mapping[str, Any]:
    """``state`` as a mapping with exactly the keys ``expected`` (a ``set_state`` argument)."""
    if not isinstance(state, Mapping):
        raise TypeError(f"{owner}.set_state takes a dict (as get_state returns), got {state!r:.200}")
    missing, extra = sorted(set(expected) - set(state)), sorted(set(state) - set(expected))
    if missing or extra:
        raise ValueError(f"{owner}.set_state: the state lacks the keys {missing} or has unknown keys {extra}")
    return state


def state_array(value: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """A finite float array of the given shape (a state's array), as float64."""
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise TypeError(f"{name} must be an array of numbers, got {value!r:.200}") from error
    if array.shape != shape or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, of shape {shape}, got shape {array.shape}")
    return array


def check_seed_like(seed: Any) -> SeedLike:
    """A noise's seed: a non-negative integer (Python or NumPy), a numpy ``SeedSequence``, or None."""
    if seed is None or isinstance(seed, np.random.SeedSequence):
        return seed
    if not is_integer(seed):
        raise TypeError(f"seed must be a non-negative integer, a numpy SeedSequence or None, got {seed!r}")
    return check_seed("seed", seed)


def positive_int(name: str, value: Any) -> int:
    """An integer >= 1 (Python or NumPy, not a boolean)."""
    return check_int(name, value, minimum=1)


def as_array(name: str, value: Any, low: float | None = None) -> np.ndarray:
    """
    A number or an array of numbers as a float64 array, finite and at least ``low``.

    A scalar goes through :func:`~sb3_ddpg_ext.common.validation.check_float` (NumPy scalars accepted, booleans
    refused); an array (or a list) must hold finite numbers, not booleans.
    """
    if not isinstance(value, np.ndarray) and np.ndim(value) == 0:
        return np.array(check_float(name, value, low=low), dtype=np.float64)
    if np.asarray(value).dtype.kind == "b":
        raise TypeError(f"{name} must be a number or an array of numbers, got the booleans {value!r}")
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise TypeError(f"{name} must be a number or an array of numbers, got {value!r}") from error
    if not np.all(np.isfinite(array)) or (low is not None and np.any(array < low)):
        what = "finite" if low is None else ("finite and non-negative" if low == 0 else f"finite and >= {low:g}")
        raise ValueError(f"{name} must be {what}, got {name}={array}")
    return array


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
        mean_array = as_array("mean", mean)
        if mean_array.ndim == 0:
            raise ValueError(
                f"mean must be an array with one value per action dimension, got the scalar {mean!r}; "
                "write e.g. np.zeros(env.action_space.shape)"
            )
        self._mu = mean_array
        self._n_envs = positive_int("n_envs", n_envs)
        self._dtype = dtype
        self._seed = check_seed_like(seed)
        self._rng = np.random.default_rng(self._seed)
        # Seeded explicitly (here or by ``seed()``, e.g. from the model's seed): the model then leaves it alone
        self.seeded = self._seed is not None
        # Set to True when DDPG resized the noise to its number of envs (it may resize it again on load)
        self._n_envs_from_model = False
        self._scale = 1.0

    def _broadcast(self, name: str, value: ArrayLike, low: float | None = None) -> np.ndarray:
        array = as_array(name, value, low=low)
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
    def dtype(self) -> np.dtype:
        """Type of the output noise."""
        return np.dtype(self._dtype)

    @property
    def scale(self) -> float:
        """Multiplier of the noise around its mean, set by the noise schedule (1: the noise as built)."""
        return self._scale

    @scale.setter
    def scale(self, value: float) -> None:
        self._scale = check_float("noise scale", value, low=0.0)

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

    # ----- the noise's parameters and state, as plain data (what the model file's manifest records)
    def get_params(self) -> dict[str, Any]:
        """
        The constructor's arguments that rebuild this noise (without its seed: the generator is in the state).

        :return: ``mean`` (array), ``n_envs``, ``dtype`` (its name), and each class's own (``sigma``...)
        """
        return {"mean": self._mu.copy(), "n_envs": self._n_envs, "dtype": self.dtype.name}

    def get_state(self) -> dict[str, Any]:
        """
        What changes as the noise runs, as plain data: give it to :meth:`set_state` of a noise built with
        :meth:`get_params` to continue exactly where this one is.

        :return: ``scale``, ``seeded``, ``n_envs_from_model`` (whether the model sized it), ``generator`` (the
            generator's ``bit_generator.state`` dict), and each class's own per-env state (arrays)
        """
        return {
            "scale": self._scale,
            "seeded": bool(self.seeded),
            "n_envs_from_model": bool(self._n_envs_from_model),
            "generator": dict(self._rng.bit_generator.state),
        }

    def set_state(self, state: Mapping[str, Any]) -> None:
        """
        Put back a state :meth:`get_state` returned (checked: the keys, types, shapes, finiteness).

        :param state: the state, with exactly the keys of :meth:`get_state`
        :raises TypeError: for a value of the wrong type
        :raises ValueError: for missing or unknown keys, or a value out of range or of the wrong shape
        """
        owner = type(self).__name__
        state = state_keys(state, self.get_state(), owner)
        own = self._checked_state(state, owner)  # the class's own part, checked before anything changes
        scale = check_float(f"{owner} state's scale", state["scale"], low=0.0)
        seeded = check_bool(f"{owner} state's seeded", state["seeded"])
        from_model = check_bool(f"{owner} state's n_envs_from_model", state["n_envs_from_model"])
        rng = generator_from_state(state["generator"], f"{owner} state's generator")
        self._scale, self.seeded, self._n_envs_from_model, self._rng = scale, seeded, from_model, rng
        self.__dict__.update(own)

    def _checked_state(self, state: Mapping[str, Any], owner: str) -> dict[str, Any]:
        """The class's own part of ``state``, checked, as the private attributes it sets (none for the base)."""
        return {}

    # ----- seeding, resizing, resetting
    def seed(self, seed: SeedLike = None) -> None:
        """
        Reseed the noise's generator (and reset the noise).

        :param seed: an integer, a numpy ``SeedSequence``, or ``None`` for fresh entropy
        """
        self._seed = check_seed_like(seed)
        self._rng = np.random.default_rng(self._seed)
        self.seeded = True
        self.reset()

    def set_n_envs(self, n_envs: int) -> None:
        """
        Change the number of envs (each gets a fresh state, as after ``reset()``).

        :param n_envs: the new number of envs
        """
        self._n_envs = positive_int("n_envs", n_envs)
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
