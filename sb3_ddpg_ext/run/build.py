"""
The one path from configuration to a runnable run: ``(algorithm or preset, env, entry, overrides, seed) -> envs,
model, callbacks``.

Every command of the package builds here: ``sb3-ddpg-ext train``, the presets (:func:`sb3_ddpg_ext.presets.get_preset`),
the Zoo hand-over (as far as the Zoo lets it: :class:`sb3_ddpg_ext.zoo.ZooDDPG` checks what the Zoo passes with the
same reader), tuning and comparison. The same entry and seed therefore give the same model everywhere.

Runs are seeded by the rule of :class:`sb3_ddpg_ext.common.seeding.Seeds`.
"""

import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecFrameStack, VecNormalize

from sb3_ddpg_ext.common.seeding import Seeds
from sb3_ddpg_ext.config import EntryConfig, HyperparamsError, ensure_env_registered, read_hyperparams
from sb3_ddpg_ext.presets import apply_preset

__all__ = [
    "BuiltRun",
    "build_run",
    "check_callback_paths",
    "episode_horizon",
    "make_callbacks",
    "make_diagnostics_callbacks",
    "make_env",
    "make_model",
    "probe_env",
    "resolve_config",
]


def resolve_config(
    env_id: str,
    hyperparams: "str | os.PathLike[str] | None" = None,
    preset: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    algo: str = "ddpg_ext",
) -> EntryConfig:
    """
    The checked entry a run is built from: the env's entry of a Zoo-format file (or its ``default``), a preset's
    algorithm settings in place of the entry's (the env's setup stays), then overrides.

    :param env_id: the Gymnasium id
    :param hyperparams: the YAML file (default: the package's ``hyperparams/ddpg_ext.yml``)
    :param preset: a preset's name (:data:`sb3_ddpg_ext.presets.PRESETS`), or None
    :param overrides: keys replacing the entry's, in the file's form (None removes a key); applied last, and
        checked by the same reader as the file
    :param algo: the algorithm the file is for (without a preset)
    :return: the config
    :raises HyperparamsError: for anything the reader refuses (the message names the source and the key)
    """
    config = read_hyperparams(env_id, hyperparams, algo=algo)
    if preset is not None:
        config = apply_preset(config, preset)
    if overrides:
        config = config.with_overrides(overrides)
    return config


def make_env(
    config: EntryConfig,
    n_envs: int | None = None,
    seed: int | None = None,
    monitor_dir: str | None = None,
    eval_env: bool = False,
    monitor_append: bool = False,
) -> VecEnv:
    """
    The vectorised env of an entry: ``env_kwargs``, Monitor, wrappers, ``VecNormalize`` and frame stacking.

    :param config: the entry
    :param n_envs: number of envs (default: the entry's ``n_envs``)
    :param seed: seed of the first env (the others get ``seed + i``)
    :param monitor_dir: where Monitor writes its csv files (None: not written)
    :param eval_env: an env for evaluation: ``VecNormalize`` neither updates its statistics nor normalises rewards
    :param monitor_append: Monitor appends to its files instead of truncating them (a resumed run: the rows up to
        the checkpoint are cut back atomically by :mod:`sb3_ddpg_ext.persistence.resume_logs`)
    :return: the env
    :raises HyperparamsError: when the env refuses the entry's ``env_kwargs`` (the message names the key)
    """
    from stable_baselines3.common.env_util import make_vec_env

    ensure_env_registered(config.env_id)
    wrappers = config.env_wrappers

    def wrap(env: gym.Env) -> gym.Env:
        for wrapper_class, kwargs in wrappers:
            env = wrapper_class(env, **kwargs)
        return env

    try:
        env = make_vec_env(
            config.env_id,
            n_envs=config.n_envs if n_envs is None else n_envs,
            seed=seed,
            env_kwargs=config.env_kwargs,
            monitor_dir=monitor_dir,
            wrapper_class=wrap if wrappers else None,
            monitor_kwargs={**config.monitor_kwargs, "override_existing": False}
            if monitor_append
            else config.monitor_kwargs or None,
        )
    except TypeError as error:  # an env_kwargs key the env's constructor does not take
        if not config.env_kwargs:
            raise
        raise HyperparamsError(
            f"{config.env_id} refuses these keyword arguments: {error}", config.file, config.entry, "env_kwargs"
        ) from None
    for wrapper_class, kwargs in config.vec_env_wrappers:
        env = wrapper_class(env, **kwargs)
    if config.normalize is not None:
        kwargs = dict(config.normalize)
        if eval_env:
            kwargs.update(training=False, norm_reward=False)
        env = VecNormalize(env, **kwargs)
    if config.frame_stack is not None:
        env = VecFrameStack(env, config.frame_stack)
    return env


def probe_env(config: EntryConfig) -> spaces.Space:
    """
    Make the entry's env once (one env, seed 0), reset it and take one step, then close it: ``env_kwargs`` or
    wrappers the env takes but cannot run with (``g: abc``, ``render_mode: 5``) are refused here, before a run folder
    exists, rather than by the run's first step. The run's own envs are made afresh (this one's steps change nothing
    of the run: the run's seeds are set after it).

    :param config: the entry
    :return: the env's action space
    :raises HyperparamsError: naming ``env_kwargs`` (when the entry has some) and the env's error
    """
    import numpy as np

    key = "env_kwargs" if config.env_kwargs else None
    try:
        env = make_env(config, n_envs=1, seed=0)
    except HyperparamsError:
        raise
    except Exception as error:  # whatever the env's constructor raises for a value it cannot use
        raise HyperparamsError(
            f"{config.env_id} cannot be made from the entry: {type(error).__name__}: {error}",
            config.file,
            config.entry,
            key,
        ) from None
    try:
        space = env.action_space
        env.reset()
        if isinstance(space, spaces.Box):
            action = np.clip(np.zeros(space.shape, dtype=space.dtype), space.low, space.high)
        else:
            space.seed(0)
            action = space.sample()
        env.step(np.array([action]))
    except Exception as error:
        raise HyperparamsError(
            f"{config.env_id} made from the entry fails on its first step: {type(error).__name__}: {error}",
            config.file,
            config.entry,
            key,
        ) from None
    finally:
        env.close()
    return space


def _check_fits_env(config: EntryConfig, env: VecEnv | gym.Env) -> None:
    """Policy and replay buffer choices that cannot work with the env's observation space, named by their key."""
    from stable_baselines3.common.buffers import DictReplayBuffer

    dict_obs = isinstance(env.observation_space, spaces.Dict)
    policy = config.model_kwargs.get("policy")
    if policy == "MultiInputPolicy" and not dict_obs:
        raise HyperparamsError(
            f"MultiInputPolicy is for Dict observations; {config.env_id} observes {env.observation_space}: use "
            "MlpPolicy (or CnnPolicy for images)",
            config.file,
            config.entry,
            "policy",
        )
    if policy in ("MlpPolicy", "CnnPolicy") and dict_obs:
        raise HyperparamsError(
            f"{policy} cannot read the Dict observations of {config.env_id}: use MultiInputPolicy",
            config.file,
            config.entry,
            "policy",
        )
    buffer = config.model_kwargs.get("replay_buffer_class")
    if isinstance(buffer, type) and issubclass(buffer, DictReplayBuffer) and not dict_obs:
        raise HyperparamsError(
            f"{buffer.__name__} needs Dict observations (observation, achieved_goal, desired_goal); {config.env_id} "
            f"observes {env.observation_space}",
            config.file,
            config.entry,
            "replay_buffer_class",
        )


def episode_horizon(env: VecEnv | gym.Env) -> int | None:
    """
    The episode length of an env: its ``spec.max_episode_steps`` (a ``TimeLimit`` wrapper of the entry's included),
    the first env's for a vectorised one; the length of colored noise's sequences.

    :param env: the env
    :return: the number of steps, or None when the env has no time limit (or no spec)
    """
    spec = env.get_attr("spec", [0])[0] if isinstance(env, VecEnv) else getattr(env, "spec", None)
    steps = getattr(spec, "max_episode_steps", None)
    return steps if isinstance(steps, int) and steps > 0 else None


def make_model(config: EntryConfig, env: VecEnv | gym.Env, seed: int | None = None, **kwargs: Any) -> BaseAlgorithm:
    """
    The algorithm, built from the entry for ``env``, seeded by the rule of :class:`~sb3_ddpg_ext.common.seeding.Seeds`.

    :param config: the entry
    :param env: the training env (see :func:`make_env`)
    :param seed: the run's seed
    :param kwargs: further constructor arguments (``verbose``, ``tensorboard_log``, ``device``), which override the
        entry's
    :return: the model
    """
    _check_fits_env(config, env)
    n_envs = env.num_envs if isinstance(env, VecEnv) else 1
    noise_seed = None if seed is None else Seeds(seed).action_noise(config.algo_class)
    horizon = episode_horizon(env) if config.noise_type in ("colored", "pink") else None
    action_noise = config.make_action_noise(env.action_space, n_envs=n_envs, seed=noise_seed, horizon=horizon)
    arguments = {**config.model_kwargs, **kwargs}
    if action_noise is not None:
        arguments["action_noise"] = action_noise
    return config.algo_class(env=env, seed=seed, **arguments)


#: Keyword arguments of a callback that name a place on disk (``save_path``, ``log_path``, ``best_model_save_path``,
#: ``log_dir``...): resolved inside the run folder by :func:`make_callbacks`.
_PATH_ARGUMENT = re.compile(r"(path|dir|folder|file|filename|log)$")


def make_callbacks(
    config: EntryConfig, run_dir: "str | os.PathLike[str] | None" = None, allow_paths_outside_run: bool = False
) -> list[BaseCallback]:
    """
    The entry's callbacks, built. With a run folder, the places a callback writes to (``save_path``, ``log_path``,
    ``best_model_save_path``...) resolve inside it: a relative path is taken from the run folder, and a path that
    leads outside it (absolute, or through ``..``) is refused unless ``allow_paths_outside_run``.

    :param config: the entry
    :param run_dir: the run's folder (None: paths as written)
    :param allow_paths_outside_run: let callbacks write where the file says
    :return: the callbacks
    :raises HyperparamsError: for a path outside the run folder (naming the callback and the argument)
    """
    callbacks = []
    for callback_class, kwargs in config.callbacks:
        kwargs = dict(kwargs)
        if run_dir is not None:
            root = Path(run_dir).resolve()
            for key, value in kwargs.items():
                if not (_PATH_ARGUMENT.search(key) and isinstance(value, (str, os.PathLike))):
                    continue
                target = (root / value).resolve()
                if not allow_paths_outside_run and root != target and root not in target.parents:
                    raise _outside_run(config, callback_class, key, value, "or pass --allow-paths-outside-run")
                kwargs[key] = str(target)
        callbacks.append(callback_class(**kwargs))
    return callbacks


def _outside_run(config: EntryConfig, callback_class: type, key: str, value: Any, hint: str) -> HyperparamsError:
    return HyperparamsError(
        f"{callback_class.__name__}'s {key}={str(value)!r} leads outside the run folder; write a path relative to "
        f"it, {hint}",
        config.file,
        config.entry,
        "callback",
    )


def check_callback_paths(config: EntryConfig, hint: str = "or pass --allow-paths-outside-run") -> None:
    """
    Refuse, before any run folder exists, a callback path that :func:`make_callbacks` would refuse in every fresh run
    folder: an absolute path, or a relative one that climbs out through ``..`` (a fresh folder holds no symbolic
    link, so the path's text decides). ``compare`` calls it when its grid is built, not in each worker.

    :param config: the entry
    :param hint: what the message offers besides a relative path
    :raises HyperparamsError: naming the callback and the argument
    """
    for callback_class, kwargs in config.callbacks:
        for key, value in kwargs.items():
            if not (_PATH_ARGUMENT.search(key) and isinstance(value, (str, os.PathLike))):
                continue
            text = os.fspath(value)
            if os.path.isabs(text) or os.path.normpath(text).split(os.sep)[0] == os.pardir:
                raise _outside_run(config, callback_class, key, value, hint)


def make_diagnostics_callbacks(
    config: EntryConfig, seed: int, eval_freq: int, n_eval_episodes: int, verbose: int = 0
) -> list[BaseCallback]:
    """
    The callbacks of ``train --diagnostics`` (:mod:`sb3_ddpg_ext.diagnostics`): Q statistics of replay batches every
    tenth of ``eval_freq`` calls, and the critic's overestimation along deterministic episodes every ``eval_freq`` env
    steps (else a tenth of the budget) on an evaluation env of its own, seeded as the run's (``seeds.eval_env``), so
    that the run's own evaluations are unchanged.

    :param config: the entry
    :param seed: the run's seed
    :param eval_freq: the run's ``eval_freq`` (<= 0: none)
    :param n_eval_episodes: episodes of each evaluation
    :param verbose: 1: print each evaluation
    :return: the callbacks
    """
    from sb3_ddpg_ext.diagnostics import OverestimationCallback, QStatsCallback

    freq = eval_freq if eval_freq > 0 else max(config.n_timesteps // 10, 1)
    return [
        QStatsCallback(log_freq=max(freq // 10, 1)),
        OverestimationCallback(
            lambda: make_env(config, n_envs=1, seed=Seeds(seed).eval_env, eval_env=True),
            eval_freq=freq,
            n_eval_episodes=n_eval_episodes,
            verbose=verbose,
        ),
    ]


@dataclass
class BuiltRun:
    """
    What :func:`build_run` made.

    :param config: the entry it was built from
    :param seeds: the run's seeds
    :param env: the training env
    :param model: the algorithm, with ``env``
    :param callbacks: the entry's callbacks (pass them to ``learn``)
    :param eval_env: the evaluation env (None if not asked for)
    """

    config: EntryConfig
    seeds: Seeds
    env: VecEnv
    model: BaseAlgorithm
    callbacks: list[BaseCallback] = field(default_factory=list)
    eval_env: VecEnv | None = None

    def close(self) -> None:
        """Close the envs."""
        self.env.close()
        if self.eval_env is not None:
            self.eval_env.close()


def build_run(
    config: EntryConfig,
    seed: int = 0,
    run_dir: "str | os.PathLike[str] | None" = None,
    with_eval_env: bool = True,
    extra_callbacks: Sequence[BaseCallback] = (),
    allow_paths_outside_run: bool = False,
    monitor_append: bool = False,
    **model_kwargs: Any,
) -> BuiltRun:
    """
    Build the envs, the model and the callbacks of one run.

    :param config: the entry (see :func:`resolve_config`)
    :param seed: the run's seed (see :class:`~sb3_ddpg_ext.common.seeding.Seeds`)
    :param run_dir: the run's folder: the training envs' Monitor files and the callbacks' paths go there (None: no
        Monitor files)
    :param with_eval_env: also build the evaluation env (seeded ``seed + EVAL_SEED_OFFSET``,
        :mod:`sb3_ddpg_ext.common.seeding`)
    :param extra_callbacks: callbacks to run after the entry's
    :param allow_paths_outside_run: let the entry's callbacks write outside the run folder (see
        :func:`make_callbacks`)
    :param monitor_append: the training envs' Monitors append to their files (a resumed run, see :func:`make_env`)
    :param model_kwargs: further constructor arguments (``verbose``, ``device``, ...)
    :return: the run
    """
    seeds = Seeds(seed)
    # The callbacks first: a path they may not write to is refused before anything is made
    callbacks = [*make_callbacks(config, run_dir, allow_paths_outside_run), *extra_callbacks]
    env = make_env(
        config,
        seed=seeds.train_env,
        monitor_dir=None if run_dir is None else str(run_dir),
        monitor_append=monitor_append,
    )
    try:
        try:
            model = make_model(config, env, seed=seeds.model, **model_kwargs)
        except HyperparamsError:
            raise
        except (ValueError, TypeError, AssertionError, KeyError, AttributeError) as error:
            # The algorithm, its policy, optimiser or replay buffer refused a value of the entry that the reader
            # cannot check on its own (HerReplayBuffer without a Dict observation space, clashing optimizer_kwargs)
            raise HyperparamsError(
                f"{config.algo_class.__name__} refused the entry for {config.env_id}: "
                f"{type(error).__name__}: {error}".rstrip(": "),
                config.file,
                config.entry,
            ) from None
        except MemoryError as error:  # a replay buffer larger than this machine's memory, allocated whole
            raise HyperparamsError(
                f"{config.algo_class.__name__} for {config.env_id} does not fit in memory (buffer_size "
                f"{config.model_kwargs.get('buffer_size', 'default')}): {error}",
                config.file,
                config.entry,
            ) from None
        eval_env = make_env(config, n_envs=1, seed=seeds.eval_env, eval_env=True) if with_eval_env else None
    except BaseException:
        env.close()
        raise
    return BuiltRun(config=config, seeds=seeds, env=env, model=model, callbacks=callbacks, eval_env=eval_env)
