"""
Colored action noise (Eberhard et al. 2023, "Pink Noise Is All You Need: Colored Noise Exploration in Deep
Reinforcement Learning", ICLR 2023): Gaussian noise whose power spectrum falls as ``1 / f**beta``.

``beta = 0`` is white noise (independent steps, as :class:`~sb3_ddpg_ext.noise.GaussianNoise`), ``beta = 2`` red
(Brownian-like) noise, close to Ornstein-Uhlenbeck noise above its corner frequency, and ``beta = 1`` pink noise,
halfway between, which the paper recommends as the default action noise for continuous control. As in the paper, each
env draws a sequence of ``horizon`` steps (the episode length) at the start of each episode and plays it one step per
action; a sequence that runs out before the episode ends is followed by a fresh one.

**How a sequence is drawn** (Timmer and Koenig 1995, "On generating power law noise", the method of the
``colorednoise`` package): random Fourier coefficients of std ``f**(-beta / 2)`` at the frequencies ``f = k /
horizon`` of a real FFT, the zero frequency given the amplitude of the lowest one, transformed back by NumPy's
``irfft``. The sequence is then divided by the exact std of one step, so that every step is ``N(0, 1)`` whatever
``beta`` and ``horizon`` (``colorednoise`` 2.2 draws the same sequences, one constant factor apart, but divides by
an approximation that leaves out the zero frequency: at a horizon of 1000 its pink steps have a variance of 1.08, its
red ones 1.33). ``sigma`` is therefore the std
of each step, as it is for :class:`~sb3_ddpg_ext.noise.GaussianNoise`: the same ``noise_std`` gives the same size of
noise for both, and only its correlation in time differs.

Written here, not taken from ``colorednoise`` or the paper's package ``pink-noise-rl`` (module ``pink``), because:
both draw from a ``numpy.random.Generator`` they are given (so they could take ours), but ``pink``'s SB3 action noise
keeps one process for all envs (SB3's wrapper deep-copies it per env, generator included, so every env would get the
same noise), never draws a new sequence at an episode's end (its ``reset`` is SB3's no-op), and keeps its state in
attributes of its inner process that are not an interface; ``colorednoise`` is one function (about twenty lines of
NumPy), whose order of draws and normalisation would then decide what our saved runs replay, and which fails for a
horizon of one step (an IndexError). Its method is kept here (the same draws, in the same order), with the
normalisation made exact.
"""

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, DTypeLike

from sb3_ddpg_ext.common.validation import check_float, check_int
from sb3_ddpg_ext.noise.base import BaseNoise, SeedLike, state_array

__all__ = ["MAX_BETA", "MAX_HORIZON", "ColoredNoise", "PinkNoise", "check_beta", "check_horizon", "powerlaw_sequence"]

#: The largest spectral exponent ``beta``: red noise. The paper studies colors from white (0) to red (2), the
#: Ornstein-Uhlenbeck process is red above its corner frequency, and beyond 2 a sequence of one episode is mostly its
#: lowest frequency (a slow swing, nearly a constant offset for the episode): no longer a color of exploration noise.
MAX_BETA = 2.0
#: The longest sequence, in steps: the noise keeps ``n_envs * horizon`` values per action dimension in memory and
#: in its saved state (longer episodes continue with fresh sequences).
MAX_HORIZON = 100_000


def check_beta(name: str, value: Any) -> float:
    """
    A spectral exponent: a finite number from 0 (white noise) to :data:`MAX_BETA` (red noise); 1 is pink noise.

    :param name: named in errors
    :param value: the value
    :return: it, as a Python float
    """
    return check_float(name, value, low=0.0, high=MAX_BETA)


def check_horizon(name: str, value: Any) -> int:
    """
    A sequence length: an integer of at least one step (and at most :data:`MAX_HORIZON`).

    :param name: named in errors
    :param value: the value
    :return: it, as a Python int
    """
    return check_int(name, value, minimum=1, maximum=MAX_HORIZON)


def powerlaw_sequence(rng: np.random.Generator, beta: float, horizon: int, shape: tuple[int, ...]) -> np.ndarray:
    """
    Independent sequences of Gaussian noise with power spectrum ``1 / f**beta`` (Timmer and Koenig 1995), each step
    ``N(0, 1)``.

    :param rng: the generator to draw from
    :param beta: the spectral exponent (see :func:`check_beta`)
    :param horizon: the sequences' length
    :param shape: one independent sequence for each element of this shape (the action's)
    :return: an array of shape ``(horizon, *shape)``
    """
    n_freqs = horizon // 2 + 1  # the frequencies 0, 1 / horizon, ..., of NumPy's rfft
    frequencies = np.fft.rfftfreq(horizon)
    if horizon > 1:
        frequencies[0] = frequencies[1]  # the zero frequency has no power law: give it the lowest one's amplitude
        amplitudes = frequencies ** (-beta / 2.0)
    else:
        amplitudes = np.ones(1)
    # Real and imaginary parts, time last (as colorednoise lays them out); the zero frequency and, for an even
    # length, the highest one are real: their real part carries the whole variance of the coefficient
    real = rng.standard_normal((*shape, n_freqs))
    imag = rng.standard_normal((*shape, n_freqs))
    real_only = [0, n_freqs - 1] if horizon % 2 == 0 else [0]
    imag[..., real_only] = 0.0
    real[..., real_only] *= math.sqrt(2.0)
    sequence = np.fft.irfft(amplitudes * (real + 1j * imag), n=horizon, axis=-1)
    # Each step is a sum of the coefficients with weights 1 / horizon (real ones) or 2 / horizon (the others), so its
    # variance is (2 a_0**2 + 4 a_1**2 + ... [+ 2 a_last**2 for an even length]) / horizon**2, the same for every step
    weights = np.full(n_freqs, 4.0)
    weights[real_only] = 2.0
    std = math.sqrt(float(np.sum(weights * amplitudes**2))) / horizon
    return np.moveaxis(sequence / std, -1, 0)


class ColoredNoise(BaseNoise):
    """
    Colored action noise ``mean + scale * sigma * x``, where ``x`` is Gaussian noise with power spectrum
    ``1 / f**beta`` (Eberhard et al. 2023): 0 white, 1 pink, 2 red.

    Each env plays its own sequence of ``horizon`` steps, drawn from the noise's generator when the env's episode
    starts (at its first step after ``reset``) and when the sequence runs out. Every step is ``N(0, 1)``, so
    ``sigma`` is the std of each step, as for :class:`~sb3_ddpg_ext.noise.GaussianNoise` (within one episode the
    sequence's own std varies around it, more the redder the noise). See the module's documentation for how the
    sequences are drawn.

    :param mean: mean of the noise, an array of the action's shape
    :param sigma: std of each step (a number or an array of the action's shape), >= 0
    :param beta: the spectrum's exponent, from 0 (white) to :data:`MAX_BETA` (red); 1 is pink noise
    :param horizon: length of each sequence, in steps (>= 1): the episode length, e.g. the env's
        ``spec.max_episode_steps``, as in the paper. A longer horizon is cut at each episode's end; a shorter one
        restarts within the episode, and the noise then has no correlation over more than ``horizon`` steps
    :param n_envs: number of parallel envs; with more than 1 the noise has shape ``(n_envs, *action_shape)``
    :param seed: seed of the noise's generator (``None``: seeded from the model's seed)
    :param dtype: type of the output noise
    """

    def __init__(
        self,
        mean: ArrayLike,
        sigma: ArrayLike,
        beta: float,
        horizon: int,
        n_envs: int = 1,
        seed: SeedLike = None,
        dtype: DTypeLike = np.float32,
    ):
        super().__init__(mean, n_envs=n_envs, seed=seed, dtype=dtype)
        self._sigma = self._broadcast("sigma", sigma, low=0.0)
        self._beta = check_beta("beta", beta)
        self._horizon = check_horizon("horizon", horizon)
        self._resize()

    @property
    def sigma(self) -> np.ndarray:
        """Std of each step at ``scale`` 1."""
        return self._sigma.copy()

    @property
    def beta(self) -> float:
        """Exponent of the power spectrum ``1 / f**beta``."""
        return self._beta

    @property
    def horizon(self) -> int:
        """Length of each sequence, in steps."""
        return self._horizon

    @property
    def stationary_std(self) -> np.ndarray:
        """``sigma``: every step of a sequence has this std."""
        return self._sigma.copy()

    def get_params(self) -> dict[str, Any]:
        return {**super().get_params(), "sigma": self._sigma.copy(), "beta": self._beta, "horizon": self._horizon}

    def get_state(self) -> dict[str, Any]:
        """
        :return: the base class's state, ``sequences`` (each env's sequence, shape ``(n_envs, horizon,
            *action_shape)``, at ``scale`` 1 and unit std) and ``steps`` (how many steps of it each env has played;
            ``horizon``: a new one is drawn at its next step)
        """
        return {**super().get_state(), "sequences": self._sequences.copy(), "steps": self._steps.copy()}

    def _checked_state(self, state: Any, owner: str) -> dict[str, Any]:
        shape = (self._n_envs, self._horizon, *self._mu.shape)
        sequences = state_array(state["sequences"], f"{owner} state's sequences", shape)
        steps = np.asarray(state["steps"])
        if steps.dtype.kind not in "iu" or steps.shape != (self._n_envs,):
            raise TypeError(f"{owner} state's steps must be {self._n_envs} integers, got {state['steps']!r:.200}")
        if np.any(steps < 0) or np.any(steps > self._horizon):
            raise ValueError(f"{owner} state's steps must be from 0 to the horizon {self._horizon}, got {steps}")
        return {"_sequences": sequences, "_steps": steps.astype(np.int64)}

    def _resize(self) -> None:
        self._sequences = np.zeros((self._n_envs, self._horizon, *self._mu.shape))
        self._steps = np.full(self._n_envs, self._horizon, dtype=np.int64)  # all used up: drawn at the next step

    def _reset(self, indices: list[int]) -> None:
        self._steps[indices] = self._horizon  # a fresh sequence at the env's next step

    def __call__(self) -> np.ndarray:
        for env in np.flatnonzero(self._steps >= self._horizon):  # in env order: one stream of draws
            self._sequences[env] = powerlaw_sequence(self._rng, self._beta, self._horizon, self._mu.shape)
            self._steps[env] = 0
        values = self._sequences[np.arange(self._n_envs), self._steps]
        self._steps += 1
        return self._output(self._mu + self._scale * self._sigma * values)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(mean={self._mu}, sigma={self._sigma}, beta={self._beta}, "
            f"horizon={self._horizon}, n_envs={self._n_envs}, scale={self._scale})"
        )


class PinkNoise(ColoredNoise):
    """
    Pink action noise: :class:`ColoredNoise` with ``beta = 1``, the default the paper recommends.

    :param mean: mean of the noise, an array of the action's shape
    :param sigma: std of each step (a number or an array of the action's shape), >= 0
    :param horizon: length of each sequence, in steps (>= 1): the episode length
    :param n_envs: number of parallel envs; with more than 1 the noise has shape ``(n_envs, *action_shape)``
    :param seed: seed of the noise's generator (``None``: seeded from the model's seed)
    :param dtype: type of the output noise
    """

    def __init__(
        self,
        mean: ArrayLike,
        sigma: ArrayLike,
        horizon: int,
        n_envs: int = 1,
        seed: SeedLike = None,
        dtype: DTypeLike = np.float32,
    ):
        super().__init__(mean, sigma, 1.0, horizon, n_envs=n_envs, seed=seed, dtype=dtype)

    def get_params(self) -> dict[str, Any]:
        params = super().get_params()
        del params["beta"]
        return params

    def __repr__(self) -> str:
        return (
            f"PinkNoise(mean={self._mu}, sigma={self._sigma}, horizon={self._horizon}, n_envs={self._n_envs}, "
            f"scale={self._scale})"
        )
