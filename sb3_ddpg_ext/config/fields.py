"""
Checks of single keys of an entry: numbers, booleans, choices and schedules (on top of
:mod:`sb3_ddpg_ext.common.validation`, the constructor's own checks, so that a file and a constructor call share the
range rules and the messages), literal mappings, keyword arguments, class names and ``policy_kwargs``. Each raises a
:class:`HyperparamsError` naming the file, the entry and the key.
"""

import importlib
import inspect
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from torch import nn

from sb3_ddpg_ext import schedules
from sb3_ddpg_ext.common.constants import CRITIC_LOSSES, MAX_BUFFER_SIZE, TRAIN_IMPLS
from sb3_ddpg_ext.common.errors import HyperparamsError
from sb3_ddpg_ext.common.validation import (
    check_bool,
    check_choice,
    check_float,
    check_int,
    check_learning_rate,
    is_number,
)
from sb3_ddpg_ext.literals.safe_eval import safe_eval, suggest

__all__ = ["ALLOWED_MODULES", "ENV_KEYS"]


@dataclass(frozen=True)
class Where:
    """Where a value comes from: the file (or another source) and the entry, named in errors with the key."""

    file: str | None
    entry: str | None

    def error(self, key: str | None, message: str) -> HyperparamsError:
        return HyperparamsError(message, file=self.file, entry=self.entry, key=key)


def _string_number_hint(value: Any) -> str:
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return ""
        return f" (YAML reads {value!r} as a string: write it with a dot, as in 1.0e-3, or as !!float {value})"
    return ""


def _checked(where: Where, key: str, check: Callable[..., Any], value: Any, *args: Any, **kwargs: Any) -> Any:
    """``check(key, value, ...)`` of :mod:`sb3_ddpg_ext.common.validation`, its errors re-raised naming the file and
    entry."""
    try:
        return check(key, value, *args, **kwargs)
    except TypeError as error:
        raise where.error(key, f"{error}{_string_number_hint(value)}") from None
    except ValueError as error:
        raise where.error(key, str(error)) from None


def constructor_value(where: Where, key: str, check: Callable[[str, Any], Any], value: Any) -> Any:
    """``check(key, value)``, a constructor's own check (``ColoredNoise``'s ``check_beta``...), its errors re-raised
    naming the file, the entry and the key."""
    return _checked(where, key, check, value)


def int_value(where: Where, key: str, value: Any, minimum: int | None = None, maximum: int | None = None) -> int:
    if isinstance(value, (float, np.floating)) and float(value).is_integer():
        value = int(value)  # !!float 1e6 for n_timesteps, as the Zoo writes it
    return _checked(where, key, check_int, value, minimum=minimum, maximum=maximum)


def float_value(
    where: Where, key: str, value: Any, low: float | None = None, high: float | None = None, low_open: bool = False
) -> float:
    return _checked(where, key, check_float, value, low=low, high=high, low_open=low_open)


def _bool(where: Where, key: str, value: Any) -> bool:
    return _checked(where, key, check_bool, value)


def choice_value(where: Where, key: str, value: Any, choices: Iterable[Any]) -> Any:
    return _checked(where, key, check_choice, value, choices)


def _schedule(where: Where, key: str, value: Any, zoo_form_only: bool = False) -> Any:
    """A number, or a schedule string (``lin_0.001``...), turned into a schedule object."""
    if is_number(value):
        return float_value(where, key, value, low=0.0)
    if not isinstance(value, str):
        raise where.error(key, f"expected a number or a schedule string such as 'lin_0.001', got {value!r}")
    if zoo_form_only:
        # The Zoo itself parses this key and only knows "lin_<value>": keep files readable by both.
        head, _, rest = value.partition("_")
        try:
            ok = head == "lin" and float(rest) >= 0
        except ValueError:
            ok = False
        if not ok:
            raise where.error(
                key,
                f"expected a number or 'lin_<value>', got {value!r}{_string_number_hint(value)}; the RL Zoo reads "
                "this key itself and knows no other schedule (other forms work for actor_learning_rate and "
                "critic_learning_rate)",
            )
    try:
        return schedules.parse_schedule(value)
    except (TypeError, ValueError) as error:
        raise where.error(key, str(error)) from None


def _learning_rate(where: Where, key: str, value: Any, zoo_form_only: bool = False) -> Any:
    """A learning rate as :func:`_schedule` reads it, checked as the constructor checks learning rates."""
    return _checked(where, key, check_learning_rate, _schedule(where, key, value, zoo_form_only))


def literal_mapping(where: Where, key: str, value: Any) -> dict[str, Any]:
    """A YAML mapping, or a string such as ``"dict(a=1)"`` parsed by :func:`safe_eval`."""
    if isinstance(value, str):
        try:
            value = safe_eval(value)
        except ValueError as error:
            raise where.error(key, f"{error}") from None
    if not isinstance(value, dict):
        raise where.error(key, f'expected a mapping or a string such as "dict(key=value)", got {value!r}')
    for name in value:
        if not isinstance(name, str):
            raise where.error(key, f"keys must be strings, got {name!r}")
    return dict(value)


def _parameters(func: Callable[..., Any]) -> dict[str, inspect.Parameter]:
    return dict(inspect.signature(func).parameters)


def accepted_keywords(target: Callable[..., Any]) -> list[str] | None:
    """
    The keyword arguments a function or class accepts; for a class whose ``__init__`` passes ``**kwargs`` on, those
    of its bases too (as ``MultiInputPolicy`` does to ``DDPGPolicy``). None when anything is accepted.
    """
    functions = (
        [vars(cls)["__init__"] for cls in target.__mro__ if "__init__" in vars(cls)]
        if isinstance(target, type)
        else [target]
    )
    names: list[str] = []
    for function in functions:
        params = _parameters(function)
        names += [n for n, p in params.items() if p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL) and n not in names]
        if not any(p.kind == inspect.Parameter.VAR_KEYWORD for p in params.values()):
            return names
    return None


def check_keywords(
    where: Where, key: str, given: Mapping[str, Any], target: Callable[..., Any], exclude: tuple = ()
) -> None:
    accepted = accepted_keywords(target)
    if accepted is None:
        return
    allowed = [name for name in accepted if name not in ("self", *exclude)]
    for name in given:
        if name not in allowed:
            shown = getattr(target, "__qualname__", str(target))
            raise where.error(key, f"unknown argument {name!r} for {shown}{suggest(name, allowed)}")


def class_value(where: Where, key: str, value: Any, base: type, what: str, allow_string: bool = True) -> type:
    if isinstance(value, str) and allow_string:
        try:
            value = safe_eval(value)
        except ValueError as error:
            raise where.error(key, str(error)) from None
    if not (isinstance(value, type) and issubclass(value, base)):
        hint = ""
        if isinstance(value, str):
            hint = (
                " (strings inside a YAML mapping are not evaluated, by this reader nor by the Zoo: write the whole "
                'value as a string, such as "dict(activation_fn=nn.ReLU)")'
            )
        raise where.error(key, f"expected {what}, got {value!r}{hint}")
    return value


#: Packages from which ``env_wrapper``, ``vec_env_wrapper``, ``callback`` and custom ``policy`` classes may be named
#: (the module is imported only when it is under one of these).
ALLOWED_MODULES = (
    "gymnasium.wrappers",
    "stable_baselines3",
    "sb3_contrib",
    "rl_zoo3.wrappers",
    "rl_zoo3.callbacks",
    "sb3_ddpg_ext",
)


def _import_class(where: Where, key: str, name: Any, base: type, what: str) -> type:
    if not isinstance(name, str) or "." not in name or not all(part.isidentifier() for part in name.split(".")):
        raise where.error(
            key, f"expected the dotted name of {what}, such as 'gymnasium.wrappers.TimeLimit', got {name!r}"
        )
    module_name, _, attr = name.rpartition(".")
    if not any(module_name == prefix or module_name.startswith(prefix + ".") for prefix in ALLOWED_MODULES):
        raise where.error(
            key, f"{name!r} is not under an allowed package {list(ALLOWED_MODULES)}; nothing was imported"
        )
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise where.error(key, f"cannot import {module_name!r}: {error}") from None
    value = getattr(module, attr, None)
    if not (isinstance(value, type) and issubclass(value, base)):
        raise where.error(key, f"{name!r} is not {what}")
    return value


def class_list(where: Where, key: str, value: Any, base: type, what: str) -> list[tuple[type, dict[str, Any]]]:
    """``name``, ``[name, ...]`` or ``[{name: {kwarg: value}}, ...]`` as the Zoo writes wrappers and callbacks."""
    if value is None:
        return []
    items = value if isinstance(value, list) else [value]
    result = []
    for item in items:
        kwargs: dict[str, Any] = {}
        if isinstance(item, dict):
            if len(item) != 1:
                raise where.error(key, f"each item is a name or a one-key mapping {{name: {{kwargs}}}}, got {item!r}")
            item, kwargs = next(iter(item.items()))
            kwargs = literal_mapping(where, key, kwargs or {})
        cls = _import_class(where, key, item, base, what)
        check_keywords(where, key, kwargs, cls, exclude=("env", "venv"))
        result.append((cls, kwargs))
    return result


# Keys the command line sets, and action_noise, which files give as noise_type and noise_std.
REJECTED_KEYS = {
    "env": "the environment is the entry's id (or --env)",
    "seed": "give it on the command line (--seed)",
    "verbose": "give it on the command line (--verbose)",
    "device": "give it on the command line (--device)",
    "tensorboard_log": "the command line sets the log folder",
    "_init_setup_model": "it is internal to SB3",
    "action_noise": "write noise_type ('normal', 'ornstein-uhlenbeck', 'colored' or 'pink') and noise_std instead",
}

#: Keys about the environment and the run, read by :class:`EntryConfig` and not passed to the algorithm (the Zoo's).
ENV_KEYS = (
    "n_timesteps", "n_envs", "normalize", "env_wrapper", "vec_env_wrapper", "frame_stack", "env_kwargs",
    "monitor_kwargs", "callback", "noise_type", "noise_std", "noise_theta", "noise_beta", "noise_horizon",
)  # fmt: skip


def resolve_policy_class(where: Where, algo_class: type[BaseAlgorithm], value: Any) -> type:
    from stable_baselines3.common.policies import BasePolicy

    aliases = getattr(algo_class, "policy_aliases", {})
    if isinstance(value, str) and value in aliases:
        return aliases[value]
    if isinstance(value, str) and "." in value:
        return _import_class(where, "policy", value, BasePolicy, "a policy class")
    if value == "MultiInputPolicy":  # Dict observations (a goal env) ask for it; sb3-contrib's CrossQ lacks it
        raise where.error(
            "policy",
            f"{algo_class.__name__} has no 'MultiInputPolicy': it cannot take Dict observations (a goal env's); "
            f"its policies are {sorted(aliases)}",
        )
    raise where.error("policy", f"expected one of {sorted(aliases)}, got {value!r}{suggest(str(value), aliases)}")


def check_policy_kwargs(where: Where, policy_class: type, value: Any) -> dict[str, Any]:
    import torch as th

    kwargs = literal_mapping(where, "policy_kwargs", value)
    exclude = ("observation_space", "action_space", "lr_schedule")
    check_keywords(where, "policy_kwargs", kwargs, policy_class, exclude=exclude)
    if "activation_fn" in kwargs:
        class_value(
            where, "policy_kwargs", kwargs["activation_fn"], nn.Module, "an activation class such as nn.ReLU", False
        )
    if "optimizer_class" in kwargs:
        class_value(where, "policy_kwargs", kwargs["optimizer_class"], th.optim.Optimizer, "an optimiser class", False)
    if "net_arch" in kwargs:
        arch = kwargs["net_arch"]
        layers = list(arch.values()) if isinstance(arch, dict) else [arch]
        for layer_sizes in layers:
            if not isinstance(layer_sizes, (list, tuple)) or not all(
                isinstance(n, int) and not isinstance(n, bool) and n > 0 for n in layer_sizes
            ):
                raise where.error(
                    "policy_kwargs",
                    f"net_arch must be a list of positive layer sizes (or a dict of them), got {arch!r}",
                )
    if "n_critics" in kwargs:  # TD3's clipped double-Q: the policy's own check and message
        try:
            kwargs["n_critics"] = check_int("n_critics", kwargs["n_critics"], minimum=1)
        except (TypeError, ValueError) as error:
            raise where.error("policy_kwargs", str(error)) from None
    for name in ("optimizer_kwargs", "features_extractor_kwargs"):
        if name in kwargs and not isinstance(kwargs[name], dict):
            raise where.error("policy_kwargs", f"{name} must be a mapping, got {kwargs[name]!r}")
    return kwargs


def check_model_key(where: Where, key: str, value: Any) -> Any:
    """Type and range of the algorithms' arguments that have one; others pass through as written."""
    if key == "buffer_size":
        return int_value(where, key, value, minimum=1, maximum=MAX_BUFFER_SIZE)
    if key in ("batch_size", "n_steps", "stats_window_size", "policy_delay", "target_update_interval"):
        return int_value(where, key, value, minimum=1)
    if key in ("learning_starts",):
        return int_value(where, key, value, minimum=0)
    if key == "gradient_steps":
        return int_value(where, key, value, minimum=-1)
    if key == "sde_sample_freq":
        return int_value(where, key, value, minimum=-1)
    if key == "tau":
        return float_value(where, key, value, low=0.0, high=1.0, low_open=True)
    if key == "gamma":
        return float_value(where, key, value, low=0.0, high=1.0)
    if key in ("critic_weight_decay", "target_policy_noise", "target_noise_clip"):
        return float_value(where, key, value, low=0.0)
    if key == "max_grad_norm":
        return None if value is None else float_value(where, key, value, low=0.0, low_open=True)
    if key in ("optimize_memory_usage", "use_sde", "use_sde_at_warmup"):
        return _bool(where, key, value)
    if key == "learning_rate":
        return _learning_rate(where, key, value, zoo_form_only=True)
    if key in ("actor_learning_rate", "critic_learning_rate"):
        return None if value is None else _learning_rate(where, key, value)
    if key == "noise_schedule":
        return None if value is None else _schedule(where, key, value)
    if key == "critic_loss":
        return choice_value(where, key, value, CRITIC_LOSSES)
    if key == "train_impl":
        return choice_value(where, key, value, TRAIN_IMPLS)
    if key == "train_freq":
        if isinstance(value, (list, tuple)):
            if len(value) != 2 or value[1] not in ("step", "episode"):
                raise where.error(key, f"expected an integer or [n, 'step' | 'episode'], got {value!r}")
            return (int_value(where, key, value[0], minimum=1), value[1])
        return int_value(where, key, value, minimum=1)
    if key == "ent_coef":
        if is_number(value):
            return float_value(where, key, value, low=0.0)
        if value == "auto" or (isinstance(value, str) and value.startswith("auto_") and _is_float_string(value[5:])):
            return value
        raise where.error(key, f"expected a number, 'auto' or 'auto_<initial value>', got {value!r}")
    if key == "param_noise":
        return None if value is None else float_value(where, key, value, low=0.0, low_open=True)
    if key == "target_entropy":
        return value if value == "auto" else float_value(where, key, value)
    return value  # other arguments pass as written (strings are never evaluated)


def _is_float_string(text: str) -> bool:
    try:
        return float(text) > 0
    except ValueError:
        return False
