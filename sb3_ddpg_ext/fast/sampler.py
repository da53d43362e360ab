"""
Minibatches for the fast update: gathered straight from a plain ``ReplayBuffer``'s arrays where possible, else from
the buffer's own ``sample()``, in both cases as features (flattened observations) rather than raw observations.
"""

from __future__ import annotations

from typing import NamedTuple, cast

import numpy as np
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.vec_env import VecNormalize


class Batch(NamedTuple):
    """A minibatch as the update consumes it: features, not raw observations."""

    features: th.Tensor  # (batch, features_dim), float
    actions: th.Tensor  # (batch, action_dim), scaled to [-1, 1]
    next_features: th.Tensor  # (batch, features_dim)
    rewards: th.Tensor  # (batch, 1)
    bootstrap: th.Tensor  # (batch, 1): (1 - done) * discount, the factor of Q'(s', mu'(s')) in the target


class DirectSampler:
    """
    Batches gathered straight from a plain ``ReplayBuffer``'s NumPy arrays into preallocated arrays viewed by tensors.

    It draws exactly what ``ReplayBuffer.sample`` draws (the same ``np.random`` calls in the same order) and returns
    the same values, without the five ``th.tensor`` copies. CPU only, no ``VecNormalize``.

    :param buffer: the replay buffer
    :param batch_size: minibatch size
    :param gamma: discount factor
    """

    def __init__(self, buffer: ReplayBuffer, batch_size: int, gamma: float) -> None:
        self.buffer = buffer
        self.batch_size = batch_size
        self.gamma = gamma
        rows = buffer.buffer_size * buffer.n_envs
        # (buffer_size, n_envs, ...) -> (buffer_size * n_envs, ...): views, since SB3 allocates them contiguous
        self.arrays = (
            buffer.observations,
            getattr(buffer, "next_observations", None),
            buffer.actions,
            buffer.rewards,
            buffer.dones,
        )
        self.obs = buffer.observations.reshape(rows, -1)
        self.next_obs = None if buffer.optimize_memory_usage else buffer.next_observations.reshape(rows, -1)
        self.actions = buffer.actions.reshape(rows, -1)
        self.rewards = buffer.rewards.reshape(rows)
        self.dones = buffer.dones.reshape(rows)
        self.timeouts = buffer.timeouts.reshape(rows)
        # Torch-allocated (aligned like the reference's batches), filled through NumPy views
        obs_dtype = th.from_numpy(self.obs[:0]).dtype
        self.batch = Batch(
            th.empty((batch_size, self.obs.shape[1]), dtype=obs_dtype),
            th.empty((batch_size, self.actions.shape[1]), dtype=th.from_numpy(self.actions[:0]).dtype),
            th.empty((batch_size, self.obs.shape[1]), dtype=obs_dtype),
            th.empty((batch_size, 1)),
            th.empty((batch_size, 1)),
        )
        self.out_obs, self.out_actions, self.out_next_obs, out_rewards, out_bootstrap = (t.numpy() for t in self.batch)
        self.out_rewards, self.out_bootstrap = out_rewards[:, 0], out_bootstrap[:, 0]
        self.tmp_dones = np.empty(batch_size, dtype=self.dones.dtype)
        self.tmp_timeouts = np.empty(batch_size, dtype=self.timeouts.dtype)
        self.tmp_bootstrap = np.empty(batch_size, dtype=bool)
        # SB3 casts float64 observations in preprocessing (obs.float()); keep that exact too
        self.needs_cast = obs_dtype != th.float32

    @staticmethod
    def usable(buffer: ReplayBuffer, vec_normalize_env: VecNormalize | None) -> bool:
        """Whether ``buffer`` is a plain CPU ``ReplayBuffer`` whose sampling this class reproduces."""
        cls = type(buffer)
        return (
            vec_normalize_env is None
            and isinstance(buffer, ReplayBuffer)
            and cls.sample is ReplayBuffer.sample
            and cls._get_samples is ReplayBuffer._get_samples
            and th.device(buffer.device).type == "cpu"
            and all(
                a is None or a.flags.c_contiguous
                for a in (
                    buffer.observations,
                    getattr(buffer, "next_observations", None),
                    buffer.actions,
                    buffer.rewards,
                )
            )
            and buffer.dones.flags.c_contiguous
            and buffer.timeouts.flags.c_contiguous
        )

    def still_valid(self, buffer: ReplayBuffer, batch_size: int, gamma: float) -> bool:
        """Whether this sampler still reads ``buffer``'s current arrays with these settings."""
        b = buffer
        if b is not self.buffer or batch_size != self.batch_size or gamma != self.gamma:
            return False
        arrays = (b.observations, getattr(b, "next_observations", None), b.actions, b.rewards, b.dones)
        return all(x is y for x, y in zip(arrays, self.arrays))

    def sample(self) -> Batch:
        buffer, n = self.buffer, self.batch_size
        # The index draws of ReplayBuffer.sample and ReplayBuffer._get_samples, in the same order
        if not buffer.optimize_memory_usage:
            batch_inds = np.random.randint(0, buffer.buffer_size if buffer.full else buffer.pos, size=n)
        elif buffer.full:
            batch_inds = (np.random.randint(1, buffer.buffer_size, size=n) + buffer.pos) % buffer.buffer_size
        else:
            batch_inds = np.random.randint(0, buffer.pos, size=n)
        env_inds: int | np.ndarray
        if buffer.n_envs == 1:  # randint(0, 1) returns zeros without drawing from the generator: skip it
            env_inds, rows = 0, batch_inds
        else:
            env_inds = np.random.randint(0, high=buffer.n_envs, size=(n,))
            rows = batch_inds * buffer.n_envs + env_inds
        np.take(self.obs, rows, axis=0, out=self.out_obs)
        if self.next_obs is None:
            next_rows = ((batch_inds + 1) % buffer.buffer_size) * buffer.n_envs + env_inds
            np.take(self.obs, next_rows, axis=0, out=self.out_next_obs)
        else:
            np.take(self.next_obs, rows, axis=0, out=self.out_next_obs)
        np.take(self.actions, rows, axis=0, out=self.out_actions)
        np.take(self.rewards, rows, out=self.out_rewards)
        # done = done and not a time-limit truncation (SB3's formula); the target bootstraps with (1 - done) * gamma
        # With 0/1 flags, "not (done and not timeout)" is "done <= timeout"
        np.take(self.dones, rows, out=self.tmp_dones)
        np.take(self.timeouts, rows, out=self.tmp_timeouts)
        np.less_equal(self.tmp_dones, self.tmp_timeouts, out=self.tmp_bootstrap)
        np.multiply(self.tmp_bootstrap, np.float32(self.gamma), out=self.out_bootstrap)
        if self.needs_cast:
            return self.batch._replace(
                features=self.batch.features.float(), next_features=self.batch.next_features.float()
            )
        return self.batch


def flat_features(obs: th.Tensor | dict[str, th.Tensor], keys: list[str] | None) -> th.Tensor:
    """What FlattenExtractor / a flat CombinedExtractor compute from a sampled batch of observations."""
    if keys is None:  # then obs is a tensor, else a dict of them
        flat_obs = cast(th.Tensor, obs)
        return flat_obs.reshape(flat_obs.shape[0], -1).float()
    dict_obs = cast("dict[str, th.Tensor]", obs)
    return th.cat([dict_obs[key].reshape(dict_obs[key].shape[0], -1).float() for key in keys], dim=1)


def sample_batch(
    buffer: ReplayBuffer,
    batch_size: int,
    gamma: float,
    vec_normalize_env: VecNormalize | None,
    dict_keys: list[str] | None,
    cached: DirectSampler | None,
) -> tuple[Batch, DirectSampler | None]:
    """
    One minibatch from ``buffer``: what the reference update samples, as features and bootstrap factors.

    :param buffer: the replay buffer
    :param batch_size: minibatch size
    :param gamma: discount factor (n-step buffers give their own discounts)
    :param vec_normalize_env: the ``VecNormalize`` wrapper whose statistics normalise the batch, or None
    :param dict_keys: the keys of a Dict observation space in the features extractor's order, None for a Box
    :param cached: the direct sampler of an earlier call, or None
    :return: the batch, and the direct sampler to pass to the next call (None where the buffer's own ``sample()``
        is used: HER, n-step, Dict observations, ``VecNormalize``, GPU...)
    """
    if vec_normalize_env is None and cached is not None and cached.still_valid(buffer, batch_size, gamma):
        return cached.sample(), cached
    if DirectSampler.usable(buffer, vec_normalize_env):
        sampler = DirectSampler(buffer, batch_size, gamma)
        return sampler.sample(), sampler
    data = buffer.sample(batch_size, env=vec_normalize_env)
    data_discounts: th.Tensor | None = getattr(data, "discounts", None)  # n-step buffers; older SB3 has none
    discounts = data_discounts if data_discounts is not None else gamma
    batch = Batch(
        flat_features(data.observations, dict_keys),
        data.actions,
        flat_features(data.next_observations, dict_keys),
        data.rewards,
        (1 - data.dones) * discounts,
    )
    return batch, None
