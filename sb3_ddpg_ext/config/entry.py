"""
The checked entry (:class:`EntryConfig`) and :func:`parse_entry`, which checks every key of an entry and parses its
strings safely.

Every key is checked: an unknown key, a value of the wrong type or out of range are errors naming where they are (the
ranges and messages are the constructor's, from :mod:`sb3_ddpg_ext.common.validation`). An :class:`EntryConfig`
builds the envs, the action noise and the model the same way for every entry point of the package (``train``,
``compare``, ``tune``, the Zoo hand-over). ``ZooConfig``, its name in 0.2.0, is an alias.
"""

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import yaml
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize

from sb3_ddpg_ext import noise
from sb3_ddpg_ext.common.constants import NOISE_TYPES
from sb3_ddpg_ext.common.errors import HyperparamsError
from sb3_ddpg_ext.common.files import to_yaml_safe
from sb3_ddpg_ext.common.validation import is_integer
from sb3_ddpg_ext.config.envs import ensure_env_registered
from sb3_ddpg_ext.config.fields import (
    ENV_KEYS,
    REJECTED_KEYS,
    Where,
    accepted_keywords,
    check_keywords,
    check_model_key,
    check_policy_kwargs,
    choice_value,
    class_list,
    class_value,
    constructor_value,
    float_value,
    int_value,
    literal_mapping,
    resolve_policy_class,
)
from sb3_ddpg_ext.ddpg import DDPG
from sb3_ddpg_ext.literals.safe_eval import suggest
from sb3_ddpg_ext.noise.colored import MAX_HORIZON, check_beta, check_horizon

__all__ = ["EntryConfig", "ZooConfig", "parse_entry"]


@dataclass
class EntryConfig:
    """
    A checked entry of a hyperparameter file (the RL Zoo's format), with what is needed to build envs and a model:
    what every command of the package runs.

    Build it with :func:`read_hyperparams` (from a file) or :func:`parse_entry` (from a mapping).

    :param env_id: the Gymnasium id
    :param algo_class: the algorithm class the entry is for
    :param hyperparams: the entry as written (strings unparsed), with overrides applied: what is saved next to
        models, and what :meth:`to_yaml` writes back
    :param file: where the entry comes from (a path, or e.g. ``"preset 'td3'"``)
    :param entry: the entry's name in the file (the env id, or ``default``)
    :param n_timesteps: the training budget
    :param n_envs: the number of training envs
    :param model_kwargs: the algorithm's constructor arguments (parsed; action noise excluded)
    :param noise_type: ``"normal"``, ``"ornstein-uhlenbeck"``, ``"colored"``, ``"pink"`` or None
    :param noise_std: the noise's standard deviation (``sigma``)
    :param noise_theta: the Ornstein-Uhlenbeck noise's rate of mean reversion (None: OUNoise's default, 0.15)
    :param noise_beta: the colored noise's spectral exponent (0 white, 1 pink, 2 red; ``noise_type: colored`` only)
    :param noise_horizon: the colored noise's sequence length (None: the env's ``max_episode_steps``)
    :param normalize: ``VecNormalize`` keyword arguments, or None for no normalisation
    :param env_kwargs: keyword arguments of the env's constructor
    :param monitor_kwargs: keyword arguments of SB3's ``Monitor``
    :param env_wrappers: ``(wrapper class, kwargs)`` applied to each env, in order
    :param vec_env_wrappers: ``(VecEnvWrapper class, kwargs)`` applied to the vectorised env, in order
    :param frame_stack: number of stacked frames, or None
    :param callbacks: ``(callback class, kwargs)`` passed to ``learn``
    """

    env_id: str
    algo_class: type[BaseAlgorithm]
    hyperparams: dict[str, Any]
    file: str | None
    entry: str | None
    n_timesteps: int
    n_envs: int = 1
    model_kwargs: dict[str, Any] = field(default_factory=dict)
    noise_type: str | None = None
    noise_std: float = 0.0
    noise_theta: float | None = None
    noise_beta: float | None = None
    noise_horizon: int | None = None
    normalize: dict[str, Any] | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    monitor_kwargs: dict[str, Any] = field(default_factory=dict)
    env_wrappers: list[tuple[type, dict[str, Any]]] = field(default_factory=list)
    vec_env_wrappers: list[tuple[type, dict[str, Any]]] = field(default_factory=list)
    frame_stack: int | None = None
    callbacks: list[tuple[type, dict[str, Any]]] = field(default_factory=list)

    def with_overrides(self, overrides: Mapping[str, Any]) -> "EntryConfig":
        """
        The same entry with some keys replaced (a value of None removes the key), checked again.

        :param overrides: keys and values in the file's form
        :return: a new config
        """
        hyperparams = dict(self.hyperparams)
        for key, value in overrides.items():
            if value is None:
                hyperparams.pop(key, None)
            else:
                hyperparams[key] = value
        return parse_entry(hyperparams, self.env_id, algo=self.algo_class, file=self.file, entry=self.entry)

    def make_action_noise(
        self, action_space: spaces.Space, n_envs: int = 1, seed: Any = None, horizon: int | None = None
    ) -> ActionNoise | None:
        """
        The entry's action noise (``noise_type``, ``noise_std``, ``noise_theta``, ``noise_beta``), sized to the
        action space: the package's seeded, per-env, schedulable noise, for every algorithm.

        Colored noise draws a sequence per episode: its length is the entry's ``noise_horizon``, else ``horizon``,
        else the ``max_episode_steps`` of the env's registration (``env_kwargs`` may change it).

        :param action_space: the env's (Box) action space
        :param n_envs: number of envs (each gets its own noise state)
        :param seed: seed of the noise's generator (:meth:`sb3_ddpg_ext.common.seeding.Seeds.action_noise`)
        :param horizon: the episode length of the env the noise is for (its ``spec.max_episode_steps``), if known
        :return: the noise, or None without ``noise_type``
        :raises HyperparamsError: for an action space that is not a Box, or colored noise without an episode length
        """
        if self.noise_type is None:
            return None
        if not isinstance(action_space, spaces.Box):
            raise HyperparamsError(
                f"action noise needs a Box action space, got {action_space}", self.file, self.entry, "noise_type"
            )
        extra: dict[str, Any] = {} if self.noise_theta is None else {"theta": self.noise_theta}
        if self.noise_type in ("colored", "pink"):
            extra["horizon"] = self._noise_horizon(horizon)
            if self.noise_type == "colored":
                extra["beta"] = self.noise_beta
        return noise.make_action_noise(self.noise_type, self.noise_std, action_space, n_envs=n_envs, seed=seed, **extra)

    def _noise_horizon(self, horizon: int | None) -> int:
        """The colored noise's sequence length: ``noise_horizon``, else the env's episode length."""
        if self.noise_horizon is not None:
            return self.noise_horizon
        if horizon is None:
            ensure_env_registered(self.env_id)
            horizon = self.env_kwargs.get("max_episode_steps", gym.spec(self.env_id).max_episode_steps)
        if horizon is None:
            raise HyperparamsError(
                f"noise_type {self.noise_type!r} draws one sequence per episode, but {self.env_id} has no "
                "max_episode_steps: give noise_horizon (the episode length, in steps)",
                self.file,
                self.entry,
                "noise_horizon",
            )
        if is_integer(horizon) and horizon > MAX_HORIZON:
            raise HyperparamsError(
                f"{self.env_id}'s episodes last {horizon} steps, more than a colored noise sequence may "
                f"({MAX_HORIZON}): give noise_horizon (the sequence length, in steps)",
                self.file,
                self.entry,
                "noise_horizon",
            )
        return _checked_horizon(Where(self.file, self.entry), horizon)

    def to_yaml(self) -> str:
        """:return: the entry in the Zoo's format, ``{env_id: hyperparams}``, readable by :func:`read_hyperparams`"""
        return yaml.safe_dump({self.env_id: to_yaml_safe(self.hyperparams)}, sort_keys=False, default_flow_style=False)


#: 0.2.0's name of :class:`EntryConfig` (the entry every command runs, not only the Zoo's), kept for user code
ZooConfig = EntryConfig


def algorithm_class(algo: "str | type[BaseAlgorithm]") -> type[BaseAlgorithm]:
    """
    :param algo: an algorithm key (``"ddpg_ext"``, ``"td3"``, ``"sac"``, ``"sb3-ddpg"``; sb3-contrib's ``"tqc"``,
        ``"crossq"``) or a class
    :return: the algorithm class
    :raises ValueError: for an unknown key
    """
    if isinstance(algo, type):
        return algo
    if algo in ("ddpg_ext", "ddpg"):
        return DDPG
    if algo in ("td3", "sac", "sb3-ddpg", "sb3_ddpg"):
        import stable_baselines3

        return getattr(stable_baselines3, algo.removeprefix("sb3-").removeprefix("sb3_").upper())
    if algo in ("tqc", "crossq"):
        try:
            import sb3_contrib
        except ImportError:
            raise HyperparamsError(f"the algorithm {algo!r} is sb3-contrib's: pip install sb3-contrib") from None
        return getattr(sb3_contrib, {"tqc": "TQC", "crossq": "CrossQ"}[algo])
    raise ValueError(
        f"unknown algorithm {algo!r}: expected 'ddpg_ext', 'td3', 'sac', 'sb3-ddpg' (stable_baselines3.DDPG), "
        "'tqc', 'crossq' (sb3-contrib) or an algorithm class"
    )


def _checked_horizon(where: Where, value: Any) -> int:
    return int(constructor_value(where, "noise_horizon", check_horizon, value))


def _colored_noise_keys(where: Where, raw: Mapping[str, Any], noise_type: Any) -> tuple[float | None, int | None]:
    """``noise_beta`` and ``noise_horizon``, checked by the colored noise's own checks (for its noise types only)."""
    beta, horizon = raw.get("noise_beta"), raw.get("noise_horizon")
    if beta is not None and noise_type != "colored":
        pink = " (pink noise is beta 1)" if noise_type == "pink" else ""
        raise where.error("noise_beta", f"is the colored noise's exponent: give noise_type 'colored'{pink}")
    if beta is None and noise_type == "colored":
        raise where.error("noise_beta", "missing: noise_type 'colored' needs noise_beta (0 white, 1 pink, 2 red)")
    if horizon is not None and noise_type not in ("colored", "pink"):
        raise where.error(
            "noise_horizon", "is the colored noise's sequence length: give noise_type 'colored' or 'pink'"
        )
    return (
        None if beta is None else float(constructor_value(where, "noise_beta", check_beta, beta)),
        None if horizon is None else _checked_horizon(where, horizon),
    )


def _check_constructor_arguments(where: Where, algo_class: type[DDPG], model_kwargs: Mapping[str, Any]) -> None:
    """
    The constructor's own checks of every argument DDPG bounds (``n_critics``, ``policy_delay``, the target noise...),
    run when the entry is read rather than when a model is built: a value a run would refuse is refused before a study,
    a grid or a run folder is made, by every command alike.
    """
    import inspect

    defaults = {
        name: parameter.default
        for name, parameter in inspect.signature(algo_class.__init__).parameters.items()
        if parameter.default is not inspect.Parameter.empty
    }
    try:
        algo_class._check_arguments({**defaults, **model_kwargs})
    except (TypeError, ValueError) as error:
        name = str(error).split(" ", 1)[0]
        key = "policy_kwargs" if name == "n_critics" else name if name in model_kwargs else None
        raise where.error(key, f"{algo_class.__name__} refuses it: {error}") from None


def parse_entry(
    hyperparams: Mapping[str, Any],
    env_id: str,
    algo: "str | type[BaseAlgorithm]" = "ddpg_ext",
    file: "str | os.PathLike[str] | None" = None,
    entry: str | None = None,
) -> EntryConfig:
    """
    Check an entry's keys and values and parse its strings safely.

    :param hyperparams: the entry, as read from YAML
    :param env_id: the env it is for
    :param algo: the algorithm (``"ddpg_ext"``, ``"td3"``, ``"sac"`` or a class): its constructor's arguments are
        the allowed keys, besides :data:`ENV_KEYS`
    :param file: named in errors
    :param entry: named in errors (default: ``env_id``)
    :return: the config
    :raises HyperparamsError: naming the file, the entry and the key, for unknown keys, wrong types or values and
        strings the safe parser rejects
    """
    algo_class = algorithm_class(algo)
    where = Where(None if file is None else str(file), env_id if entry is None else entry)
    raw = dict(hyperparams)
    allowed = [name for name in accepted_keywords(algo_class) or [] if name not in ("self", "env")]
    for key in raw:
        if not isinstance(key, str):
            raise where.error(None, f"keys must be strings, got {key!r}")
        if key in REJECTED_KEYS:
            raise where.error(key, f"not allowed in a hyperparameter file: {REJECTED_KEYS[key]}")
        if key not in allowed and key not in ENV_KEYS:
            known = [*ENV_KEYS, *(name for name in allowed if name not in REJECTED_KEYS)]
            raise where.error(key, f"unknown key for {algo_class.__name__}{suggest(key, known)}")

    if "n_timesteps" not in raw:
        raise where.error("n_timesteps", "missing: every entry gives its training budget")
    if "policy" not in raw:
        raise where.error("policy", f"missing: give one of {sorted(getattr(algo_class, 'policy_aliases', {}))}")
    n_timesteps = int_value(where, "n_timesteps", raw["n_timesteps"], minimum=1)
    n_envs = int_value(where, "n_envs", raw.get("n_envs", 1), minimum=1)
    frame_stack = (
        None if raw.get("frame_stack") is None else int_value(where, "frame_stack", raw["frame_stack"], minimum=1)
    )

    noise_type = raw.get("noise_type")
    noise_std = 0.0
    if noise_type is not None:
        choice_value(where, "noise_type", noise_type, NOISE_TYPES)
        if "noise_std" not in raw:
            raise where.error("noise_std", f"missing: noise_type {noise_type!r} needs noise_std")
        noise_std = float_value(where, "noise_std", raw["noise_std"], low=0.0)
    elif raw.get("noise_std") is not None:
        raise where.error("noise_std", "given without noise_type ('normal' or 'ornstein-uhlenbeck')")
    noise_theta = None
    if raw.get("noise_theta") is not None:
        if noise_type != "ornstein-uhlenbeck":
            raise where.error(
                "noise_theta", "is the Ornstein-Uhlenbeck noise's theta: give noise_type 'ornstein-uhlenbeck'"
            )
        # theta * dt < 2 with OUNoise's dt of 0.01: the process stays bounded
        noise_theta = float_value(where, "noise_theta", raw["noise_theta"], low=0.0, high=199.0, low_open=True)
    noise_beta, noise_horizon = _colored_noise_keys(where, raw, noise_type)

    normalize: dict[str, Any] | None = None
    if "normalize" in raw:
        value = raw["normalize"]
        if isinstance(value, bool):
            normalize = {} if value else None
        else:
            normalize = literal_mapping(where, "normalize", value)
            check_keywords(where, "normalize", normalize, VecNormalize, exclude=("venv",))
        if normalize is not None and "gamma" in raw:
            normalize["gamma"] = float_value(where, "gamma", raw["gamma"], low=0.0, high=1.0)  # as the Zoo does

    from stable_baselines3.common.monitor import Monitor

    env_kwargs: dict[str, Any] = {}
    if raw.get("env_kwargs") is not None:
        if not isinstance(raw["env_kwargs"], dict):  # the Zoo passes it on as written: no strings
            raise where.error(
                "env_kwargs", f"expected a mapping of the env's keyword arguments, got {raw['env_kwargs']!r}"
            )
        env_kwargs = literal_mapping(where, "env_kwargs", raw["env_kwargs"])
    monitor_kwargs = {}
    if raw.get("monitor_kwargs") is not None:
        monitor_kwargs = literal_mapping(where, "monitor_kwargs", raw["monitor_kwargs"])
        check_keywords(where, "monitor_kwargs", monitor_kwargs, Monitor, exclude=("env", "filename"))
    env_wrappers = class_list(where, "env_wrapper", raw.get("env_wrapper"), gym.Wrapper, "a gymnasium wrapper class")
    vec_env_wrappers = class_list(
        where, "vec_env_wrapper", raw.get("vec_env_wrapper"), VecEnvWrapper, "a VecEnvWrapper class"
    )
    callbacks = class_list(where, "callback", raw.get("callback"), BaseCallback, "an SB3 callback class")

    model_kwargs: dict[str, Any] = {}
    policy_class = resolve_policy_class(where, algo_class, raw["policy"])
    model_kwargs["policy"] = raw["policy"] if "." not in raw["policy"] else policy_class
    for key, value in raw.items():
        if key in ENV_KEYS or key == "policy":
            continue
        if key == "policy_kwargs":
            model_kwargs[key] = check_policy_kwargs(where, policy_class, value)
        elif key == "replay_buffer_class":
            from stable_baselines3.common.buffers import ReplayBuffer

            model_kwargs[key] = class_value(
                where, key, value, ReplayBuffer, "a replay buffer class such as HerReplayBuffer"
            )
        elif key == "replay_buffer_kwargs":
            model_kwargs[key] = literal_mapping(where, key, value)
        else:
            model_kwargs[key] = check_model_key(where, key, value)
    if "replay_buffer_kwargs" in model_kwargs:
        from stable_baselines3.common.buffers import ReplayBuffer

        buffer_class = model_kwargs.get("replay_buffer_class", ReplayBuffer)
        check_keywords(
            where,
            "replay_buffer_kwargs",
            model_kwargs["replay_buffer_kwargs"],
            buffer_class,
            exclude=("buffer_size", "observation_space", "action_space", "device", "n_envs", "env"),
        )

    if issubclass(algo_class, DDPG):
        _check_constructor_arguments(where, algo_class, model_kwargs)
    return EntryConfig(
        env_id=env_id,
        algo_class=algo_class,
        hyperparams=raw,
        file=where.file,
        entry=where.entry,
        n_timesteps=n_timesteps,
        n_envs=n_envs,
        model_kwargs=model_kwargs,
        noise_type=noise_type,
        noise_std=noise_std,
        noise_theta=noise_theta,
        noise_beta=noise_beta,
        noise_horizon=noise_horizon,
        normalize=normalize,
        env_kwargs=env_kwargs,
        monitor_kwargs=monitor_kwargs,
        env_wrappers=env_wrappers,
        vec_env_wrappers=vec_env_wrappers,
        frame_stack=frame_stack,
        callbacks=callbacks,
    )
