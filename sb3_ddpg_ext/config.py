"""
Safe reading of RL Zoo-format hyperparameter files, and the safe parser of Python-literal strings they contain.

A Zoo-format file maps environment ids (or ``default``) to entries of hyperparameters::

    Pendulum-v1:
      n_timesteps: 20000
      policy: 'MlpPolicy'
      noise_type: 'normal'
      noise_std: 0.1
      actor_learning_rate: !!float 1e-3
      policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.ReLU)"

The RL Zoo evaluates strings such as ``policy_kwargs`` with Python's ``eval``. This reader never does: strings are
parsed by :func:`safe_eval`, which accepts literals (numbers, strings, booleans, ``None``, lists, tuples, dicts),
``dict(key=value, ...)`` and a fixed list of names (:data:`SAFE_NAMES`: activation functions, optimisers, replay
buffers, features extractors, schedules). Anything else (calls, attribute access outside that list, lambdas,
operators, comprehensions, subscripts) is rejected with a :class:`HyperparamsError` that names the file, the env entry
and the key, and nothing is executed. YAML tags that build Python objects (``!!python/...``) are rejected too.

Every key is checked: an unknown key, a value of the wrong type or out of range, and an unknown env id are errors
naming where they are. :func:`read_hyperparams` returns a :class:`ZooConfig`, which builds the envs, the action noise
and the model the same way for every entry point of the package (``train``, ``compare``, ``tune``, the Zoo hand-over).
"""

import ast
import difflib
import importlib
import inspect
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecFrameStack, VecNormalize
from torch import nn

from sb3_ddpg_ext import noise, schedules
from sb3_ddpg_ext.ddpg import CRITIC_LOSSES, DDPG

__all__ = [
    "DEFAULT_HYPERPARAMS",
    "ENV_KEYS",
    "SAFE_NAMES",
    "HyperparamsError",
    "ZooConfig",
    "check_file",
    "default_hyperparams_path",
    "ensure_env_registered",
    "load_hyperparams_file",
    "missing_env_dependency",
    "parse_entry",
    "read_hyperparams",
    "safe_eval",
    "select_entry",
]

#: Directory of the hyperparameter files shipped with the package (``hyperparams/ddpg_ext.yml`` at the top of the
#: repository is a link to the file here).
HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"
#: The default file: DDPG (``ddpg_ext``) hyperparameters per environment.
DEFAULT_HYPERPARAMS = HYPERPARAMS_DIR / "ddpg_ext.yml"

MAX_FILE_BYTES = 1 << 20  # hyperparameter files are small; refuse anything larger before parsing it
MAX_EXPRESSION_CHARS = 10_000
MAX_EXPRESSION_DEPTH = 32
MAX_YAML_NODES = 100_000  # bounds the work on YAML alias expansion ("billion laughs")

NOISE_TYPES = ("normal", "ornstein-uhlenbeck")


class HyperparamsError(ValueError):
    """
    A hyperparameter file, entry or value that cannot be used; the message names the file, the entry and the key.

    :param message: what is wrong
    :param file: the file (or another source, such as ``"preset 'td3'"`` or ``"command line"``)
    :param entry: the entry of the file (an env id or ``default``)
    :param key: the key within the entry
    """

    def __init__(
        self,
        message: str,
        file: "str | os.PathLike[str] | None" = None,
        entry: str | None = None,
        key: str | None = None,
    ):
        self.message = message
        self.file = None if file is None else str(file)
        self.entry = entry
        self.key = key
        where = []
        if self.file is not None:
            where.append(self.file)
        if entry is not None:
            where.append(f"entry '{entry}'")
        if key is not None:
            where.append(f"key '{key}'")
        super().__init__(f"{', '.join(where)}: {message}" if where else message)


# ---------------------------------------------------------------------------------------------------------------------
# The safe parser
# ---------------------------------------------------------------------------------------------------------------------


def _linear_schedule(initial_value: float) -> Callable[[float], float]:
    """The RL Zoo's ``linear_schedule(x)``: from ``x`` at the start of training to 0 at its end."""
    return schedules.LinearSchedule(initial_value)


def _build_safe_names() -> tuple[dict[str, Any], dict[str, Callable[..., Any]]]:
    """The names (and the callables) :func:`safe_eval` knows; everything else is rejected."""
    import torch as th
    from stable_baselines3.common import buffers
    from stable_baselines3.common import torch_layers as layers
    from stable_baselines3.common.sb2_compat.rmsprop_tf_like import RMSpropTFLike
    from stable_baselines3.her.her_replay_buffer import HerReplayBuffer

    names: dict[str, Any] = {}
    activations = (
        "ReLU", "ReLU6", "LeakyReLU", "ELU", "SELU", "CELU", "GELU", "SiLU", "Mish", "Tanh", "Sigmoid", "Softplus",
        "Softsign", "Hardtanh", "Hardswish", "Tanhshrink", "Identity",
    )  # fmt: skip
    for name in activations:
        for prefix in ("nn", "th.nn", "torch.nn"):
            names[f"{prefix}.{name}"] = getattr(nn, name)
    for name in ("Adam", "AdamW", "SGD", "RMSprop", "RAdam", "NAdam", "Adamax", "Adagrad"):
        for prefix in ("th.optim", "torch.optim"):
            names[f"{prefix}.{name}"] = getattr(th.optim, name)
    names["RMSpropTFLike"] = RMSpropTFLike
    for name in ("ReplayBuffer", "DictReplayBuffer", "NStepReplayBuffer"):
        if hasattr(buffers, name):
            names[name] = getattr(buffers, name)
    names["HerReplayBuffer"] = HerReplayBuffer
    for name in ("FlattenExtractor", "NatureCNN", "CombinedExtractor"):
        names[name] = getattr(layers, name)
    callables: dict[str, Callable[..., Any]] = {"dict": dict, "linear_schedule": _linear_schedule}
    for name in ("ConstantSchedule", "LinearSchedule", "ExponentialSchedule", "CosineSchedule"):
        callables[name] = getattr(schedules, name)
    return names, callables


_SAFE: tuple[dict[str, Any], dict[str, Callable[..., Any]]] | None = None


def _safe_tables() -> tuple[dict[str, Any], dict[str, Callable[..., Any]]]:
    global _SAFE
    if _SAFE is None:
        _SAFE = _build_safe_names()
    return _SAFE


class _SafeNames(Mapping):
    """Read-only view of the names :func:`safe_eval` accepts (built on first use)."""

    def __getitem__(self, key: str) -> Any:
        names, callables = _safe_tables()
        return names[key] if key in names else callables[key]

    def __iter__(self):
        names, callables = _safe_tables()
        return iter([*names, *callables])

    def __len__(self) -> int:
        names, callables = _safe_tables()
        return len(names) + len(callables)


#: Names accepted by :func:`safe_eval`: activation functions (``nn.ReLU``, ``th.nn.Tanh``, ...), optimisers
#: (``th.optim.Adam``, ...), replay buffers (``HerReplayBuffer``, ...), features extractors and the callables
#: ``dict``, ``linear_schedule`` and the schedule classes of :mod:`sb3_ddpg_ext.schedules`.
SAFE_NAMES: Mapping[str, Any] = _SafeNames()

_NODE_NAMES = {
    ast.Lambda: "lambda expressions are not allowed",
    ast.BinOp: "operators are not allowed",
    ast.BoolOp: "boolean operators are not allowed",
    ast.Compare: "comparisons are not allowed",
    ast.Subscript: "subscripts are not allowed",
    ast.IfExp: "conditional expressions are not allowed",
    ast.ListComp: "comprehensions are not allowed",
    ast.SetComp: "comprehensions are not allowed",
    ast.DictComp: "comprehensions are not allowed",
    ast.GeneratorExp: "generator expressions are not allowed",
    ast.JoinedStr: "f-strings are not allowed",
    ast.NamedExpr: "assignment expressions are not allowed",
    ast.Starred: "star unpacking is not allowed",
    ast.Await: "await is not allowed",
    ast.Yield: "yield is not allowed",
    ast.YieldFrom: "yield is not allowed",
    ast.Set: "sets are not allowed",
}


def _dotted_name(node: ast.expr) -> str | None:
    """``a.b.c`` for a chain of attribute accesses on a name, else None."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    parts.append(node.id)
    return ".".join(reversed(parts))


def _suggest(name: str, choices: "list[str] | Mapping[str, Any]") -> str:
    choices = list(choices)
    by_lower = {choice.lower(): choice for choice in choices}
    for choice in choices:  # "Relu" -> "nn.ReLU"
        by_lower.setdefault(choice.rsplit(".", 1)[-1].lower(), choice)
    if name.lower() in by_lower:
        return f" (did you mean {by_lower[name.lower()]!r}?)"
    close = difflib.get_close_matches(name, choices, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _eval_node(node: ast.AST, depth: int) -> Any:
    if depth > MAX_EXPRESSION_DEPTH:
        raise ValueError(f"the expression is nested deeper than {MAX_EXPRESSION_DEPTH} levels")
    names, callables = _safe_tables()
    if isinstance(node, ast.Constant):
        if node.value is Ellipsis or isinstance(node.value, (bytes, complex)):
            raise ValueError(f"the literal {node.value!r} is not allowed")
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        operand = _eval_node(node.operand, depth + 1)
        if isinstance(operand, bool) or not isinstance(operand, (int, float)):
            raise ValueError("a sign is only allowed before a number")
        return -operand if isinstance(node.op, ast.USub) else operand
    if isinstance(node, ast.List):
        return [_eval_node(item, depth + 1) for item in node.elts]
    if isinstance(node, ast.Tuple):
        return tuple(_eval_node(item, depth + 1) for item in node.elts)
    if isinstance(node, ast.Dict):
        result = {}
        for key_node, value_node in zip(node.keys, node.values):
            if key_node is None:
                raise ValueError("'**' unpacking is not allowed")
            key = _eval_node(key_node, depth + 1)
            if not isinstance(key, (str, int, float, bool, type(None), tuple)):
                raise ValueError(f"a dict key must be a literal, got {key!r}")
            result[key] = _eval_node(value_node, depth + 1)
        return result
    if isinstance(node, ast.Name):
        if node.id in names:
            return names[node.id]
        if node.id in callables:
            raise ValueError(f"{node.id!r} can only be called, as in {node.id}(...)")
        raise ValueError(
            f"unknown name {node.id!r}{_suggest(node.id, names)}; allowed names are literals and {_names_help()}"
        )
    if isinstance(node, ast.Attribute):
        dotted = _dotted_name(node)
        if dotted is not None and dotted in names:
            return names[dotted]
        shown = dotted if dotted is not None else _shown(node)
        raise ValueError(f"attribute access {shown!r} is not allowed{_suggest(shown, names)}; allowed: {_names_help()}")
    if isinstance(node, ast.Call):
        func = node.func.id if isinstance(node.func, ast.Name) else None
        if func not in callables:
            raise ValueError(f"calling {_shown(node.func)!r} is not allowed; only {sorted(callables)} can be called")
        if any(isinstance(arg, ast.Starred) for arg in node.args) or any(kw.arg is None for kw in node.keywords):
            raise ValueError("'*' and '**' unpacking are not allowed")
        if func == "dict" and node.args:
            raise ValueError("dict(...) takes keyword arguments only, as in dict(net_arch=[64, 64])")
        args = [_eval_node(arg, depth + 1) for arg in node.args]
        kwargs = {str(kw.arg): _eval_node(kw.value, depth + 1) for kw in node.keywords}
        if func == "dict":
            return kwargs
        for value in [*args, *kwargs.values()]:
            if isinstance(value, bool) or not isinstance(value, (int, float, list, tuple)):
                raise ValueError(f"{func}(...) takes numbers only, got {value!r}")
        try:  # the schedule constructors check their own arguments
            return callables[func](*args, **kwargs)
        except (TypeError, ValueError) as error:
            raise ValueError(f"bad arguments to {func}(...): {error}") from error
    for node_type, description in _NODE_NAMES.items():
        if isinstance(node, node_type):
            raise ValueError(description)
    raise ValueError(f"{type(node).__name__} expressions are not allowed")


def _shown(node: ast.AST) -> str:
    """Source text of a node, for messages (``ast.unparse`` only formats the tree, it runs nothing)."""
    text = ast.unparse(node)
    return text if len(text) <= 60 else text[:57] + "..."


def _names_help() -> str:
    return (
        "activation functions such as nn.ReLU, optimisers such as th.optim.Adam, HerReplayBuffer, dict(...), schedules"
    )


def safe_eval(text: str) -> Any:
    """
    Parse a Python-literal string as the RL Zoo writes them in YAML files, without executing anything.

    ``"dict(net_arch=[400, 300], activation_fn=nn.ReLU)"`` gives ``{"net_arch": [400, 300], "activation_fn":
    torch.nn.ReLU}``. Allowed: numbers, strings, ``True``/``False``/``None``, lists, tuples, dicts,
    ``dict(key=value, ...)``, a sign before a number, the names of :data:`SAFE_NAMES` and calls of
    ``linear_schedule`` and the schedule classes with numbers. The string is parsed with :func:`ast.parse` and walked
    node by node: nothing is evaluated, imported or looked up outside that list.

    :param text: the expression
    :return: the value
    :raises ValueError: for anything else (names the offending part); :class:`HyperparamsError` callers add the file,
        entry and key
    """
    if not isinstance(text, str):
        raise TypeError(f"safe_eval parses strings, got {type(text).__name__}")
    if len(text) > MAX_EXPRESSION_CHARS:
        raise ValueError(f"the expression is longer than {MAX_EXPRESSION_CHARS} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError) as error:
        detail = error.msg if isinstance(error, SyntaxError) else str(error) or type(error).__name__
        raise ValueError(f"not a valid expression ({detail}): {text!r}") from None
    return _eval_node(tree.body, 0)


# ---------------------------------------------------------------------------------------------------------------------
# Reading files
# ---------------------------------------------------------------------------------------------------------------------


class _SafeLoader(yaml.SafeLoader):
    """PyYAML's safe loader (no Python objects), also rejecting duplicate keys within a mapping."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:  # type: ignore[override]
        seen: set = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            if isinstance(key_node, yaml.ScalarNode):
                key = self.construct_scalar(key_node)
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping",
                        node.start_mark,
                        f"found duplicate key {key!r}",
                        key_node.start_mark,
                    )
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _count_nodes(value: Any, limit: int = MAX_YAML_NODES) -> None:
    """Walk the loaded YAML (aliases counted each time they appear) and stop past ``limit`` nodes."""
    stack, count = [value], 0
    while stack:
        item = stack.pop()
        count += 1
        if count > limit:
            raise ValueError(f"the file expands to more than {limit} values (YAML aliases?)")
        if isinstance(item, dict):
            stack.extend(item.keys())
            stack.extend(item.values())
        elif isinstance(item, list):
            stack.extend(item)


def default_hyperparams_path(algo: str = "ddpg_ext") -> Path:
    """
    The hyperparameter file shipped with the package for an algorithm key.

    :param algo: the algorithm key (``ddpg_ext``)
    :return: the path (``sb3_ddpg_ext/hyperparams/<algo>.yml``)
    """
    return HYPERPARAMS_DIR / f"{algo}.yml"


def load_hyperparams_file(path: "str | os.PathLike[str]") -> dict[str, dict[str, Any]]:
    """
    Read a Zoo-format YAML file safely: a mapping of env ids (or ``default``) to mappings of hyperparameters.

    Only the file's shape is checked here; :func:`parse_entry` checks an entry's keys and values.

    :param path: the YAML file
    :return: the entries, in the file's order
    :raises HyperparamsError: for a missing, oversized or malformed file, Python tags, duplicate keys or entries that
        are not mappings (the message names the file)
    """
    path = Path(path)
    if not path.is_file():
        raise HyperparamsError("no such hyperparameter file", file=path)
    if path.suffix not in (".yml", ".yaml"):
        raise HyperparamsError(
            "hyperparameter files must be YAML (.yml or .yaml); Python files are not read", file=path
        )
    if path.stat().st_size > MAX_FILE_BYTES:
        raise HyperparamsError(f"the file is larger than {MAX_FILE_BYTES} bytes", file=path)
    text = path.read_text(encoding="utf-8")
    try:
        data = yaml.load(text, Loader=_SafeLoader)
    except yaml.constructor.ConstructorError as error:
        hint = " (YAML tags that build Python objects are not allowed)" if "python/" in str(error) else ""
        raise HyperparamsError(f"not a safe YAML file{hint}: {error}", file=path) from None
    except yaml.YAMLError as error:
        raise HyperparamsError(f"not a valid YAML file: {error}", file=path) from None
    try:
        _count_nodes(data)
    except ValueError as error:
        raise HyperparamsError(str(error), file=path) from None
    if data is None:
        raise HyperparamsError("the file is empty", file=path)
    if not isinstance(data, dict):
        raise HyperparamsError(
            f"expected a mapping of env ids to hyperparameters, got {type(data).__name__}", file=path
        )
    for entry, hyperparams in data.items():
        if not isinstance(entry, str):
            raise HyperparamsError(f"env ids must be strings, got {entry!r}", file=path)
        if not isinstance(hyperparams, dict):
            raise HyperparamsError(
                f"expected a mapping of hyperparameters, got {hyperparams!r}", file=path, entry=entry
            )
        for key in hyperparams:
            if not isinstance(key, str):
                raise HyperparamsError(f"keys must be strings, got {key!r}", file=path, entry=entry)
    return data


#: Packages whose import registers more environments (tried, in order, for an id that is not registered).
ENV_PACKAGES = ("gymnasium_robotics",)


def ensure_env_registered(env_id: str) -> None:
    """
    Make sure ``env_id`` is in Gymnasium's registry, importing :data:`ENV_PACKAGES` (Fetch and other robotics
    envs) when it is not.

    :param env_id: the environment id
    :raises HyperparamsError: for an id no installed package registers, suggesting the closest one
    """
    if env_id in gym.envs.registry:
        return
    for module in ENV_PACKAGES:
        try:
            package = importlib.import_module(module)
        except ImportError:
            continue
        gym.register_envs(package)
        if env_id in gym.envs.registry:
            return
    close = difflib.get_close_matches(env_id, list(gym.envs.registry), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise HyperparamsError(f"unknown env id {env_id!r}: it is not registered in Gymnasium{hint}")


def missing_env_dependency(env_id: str) -> str | None:
    """
    The package an env needs and that is not installed (``"mujoco"``, ``"box2d"``, ``"gymnasium_robotics"``).

    :param env_id: the environment id
    :return: the missing package, or None when the env can be created
    """
    try:
        ensure_env_registered(env_id)
    except HyperparamsError:
        return (
            "gymnasium_robotics" if env_id.startswith(("Fetch", "HandManipulate", "AntMaze", "PointMaze")) else env_id
        )
    entry_point = str(gym.envs.registry[env_id].entry_point)
    needs = []
    if "mujoco" in entry_point or "gymnasium_robotics" in entry_point:
        needs.append("mujoco")
    if "box2d" in entry_point:
        needs.append("Box2D")
    for module in needs:
        try:
            importlib.import_module(module)
        except ImportError:
            return module.lower()
    return None


# ---------------------------------------------------------------------------------------------------------------------
# Checking entries
# ---------------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Where:
    file: str | None
    entry: str | None

    def error(self, key: str | None, message: str) -> HyperparamsError:
        return HyperparamsError(message, file=self.file, entry=self.entry, key=key)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def _string_number_hint(value: Any) -> str:
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return ""
        return f" (YAML reads {value!r} as a string: write it with a dot, as in 1.0e-3, or as !!float {value})"
    return ""


def _int(where: _Where, key: str, value: Any, minimum: int | None = None) -> int:
    if isinstance(value, float) and value.is_integer():
        value = int(value)  # !!float 1e6 for n_timesteps, as the Zoo writes it
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise where.error(key, f"expected an integer, got {value!r}{_string_number_hint(value)}")
    if minimum is not None and value < minimum:
        raise where.error(key, f"must be at least {minimum}, got {value}")
    return int(value)


def _float(
    where: _Where, key: str, value: Any, low: float | None = None, high: float | None = None, low_open: bool = False
) -> float:
    if not _is_number(value):
        raise where.error(key, f"expected a number, got {value!r}{_string_number_hint(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise where.error(key, f"must be finite, got {value}")
    if low is not None and (value < low or (low_open and value == low)):
        raise where.error(key, f"must be {'>' if low_open else '>='} {low}, got {value}")
    if high is not None and value > high:
        raise where.error(key, f"must be <= {high}, got {value}")
    return value


def _bool(where: _Where, key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise where.error(key, f"expected true or false, got {value!r}")
    return value


def _schedule(where: _Where, key: str, value: Any, zoo_form_only: bool = False) -> Any:
    """A number, or a schedule string (``lin_0.001``...), turned into a schedule object."""
    if _is_number(value):
        return _float(where, key, value, low=0.0)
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


def _literal_mapping(where: _Where, key: str, value: Any) -> dict[str, Any]:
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


def _accepted_keywords(target: Callable[..., Any]) -> list[str] | None:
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


def _check_keywords(
    where: _Where, key: str, given: Mapping[str, Any], target: Callable[..., Any], exclude: tuple = ()
) -> None:
    accepted = _accepted_keywords(target)
    if accepted is None:
        return
    allowed = [name for name in accepted if name not in ("self", *exclude)]
    for name in given:
        if name not in allowed:
            shown = getattr(target, "__qualname__", str(target))
            raise where.error(key, f"unknown argument {name!r} for {shown}{_suggest(name, allowed)}")


def _class_value(where: _Where, key: str, value: Any, base: type, what: str, allow_string: bool = True) -> type:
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


def _import_class(where: _Where, key: str, name: Any, base: type, what: str) -> type:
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


def _class_list(where: _Where, key: str, value: Any, base: type, what: str) -> list[tuple[type, dict[str, Any]]]:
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
            kwargs = _literal_mapping(where, key, kwargs or {})
        cls = _import_class(where, key, item, base, what)
        _check_keywords(where, key, kwargs, cls, exclude=("env", "venv"))
        result.append((cls, kwargs))
    return result


# Keys the command line sets, and action_noise, which files give as noise_type and noise_std.
_REJECTED = {
    "env": "the environment is the entry's id (or --env)",
    "seed": "give it on the command line (--seed)",
    "verbose": "give it on the command line (--verbose)",
    "device": "give it on the command line (--device)",
    "tensorboard_log": "the command line sets the log folder",
    "_init_setup_model": "it is internal to SB3",
    "action_noise": "write noise_type ('normal' or 'ornstein-uhlenbeck') and noise_std instead",
}

#: Keys about the environment and the run, read by :class:`ZooConfig` and not passed to the algorithm (the Zoo's).
ENV_KEYS = (
    "n_timesteps", "n_envs", "normalize", "env_wrapper", "vec_env_wrapper", "frame_stack", "env_kwargs",
    "monitor_kwargs", "callback", "noise_type", "noise_std",
)  # fmt: skip


def _policy_class(where: _Where, algo_class: type[BaseAlgorithm], value: Any) -> type:
    from stable_baselines3.common.policies import BasePolicy

    aliases = getattr(algo_class, "policy_aliases", {})
    if isinstance(value, str) and value in aliases:
        return aliases[value]
    if isinstance(value, str) and "." in value:
        return _import_class(where, "policy", value, BasePolicy, "a policy class")
    raise where.error("policy", f"expected one of {sorted(aliases)}, got {value!r}{_suggest(str(value), aliases)}")


def _check_policy_kwargs(where: _Where, policy_class: type, value: Any) -> dict[str, Any]:
    import torch as th

    kwargs = _literal_mapping(where, "policy_kwargs", value)
    exclude = ("observation_space", "action_space", "lr_schedule")
    _check_keywords(where, "policy_kwargs", kwargs, policy_class, exclude=exclude)
    if "activation_fn" in kwargs:
        _class_value(
            where, "policy_kwargs", kwargs["activation_fn"], nn.Module, "an activation class such as nn.ReLU", False
        )
    if "optimizer_class" in kwargs:
        _class_value(where, "policy_kwargs", kwargs["optimizer_class"], th.optim.Optimizer, "an optimiser class", False)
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
    for name in ("optimizer_kwargs", "features_extractor_kwargs"):
        if name in kwargs and not isinstance(kwargs[name], dict):
            raise where.error("policy_kwargs", f"{name} must be a mapping, got {kwargs[name]!r}")
    return kwargs


def _check_model_key(where: _Where, key: str, value: Any) -> Any:
    """Type and range of the algorithms' arguments that have one; others pass through as written."""
    if key in ("buffer_size", "batch_size", "n_steps", "stats_window_size", "policy_delay", "target_update_interval"):
        return _int(where, key, value, minimum=1)
    if key in ("learning_starts",):
        return _int(where, key, value, minimum=0)
    if key == "gradient_steps":
        return _int(where, key, value, minimum=-1)
    if key == "sde_sample_freq":
        return _int(where, key, value, minimum=-1)
    if key == "tau":
        return _float(where, key, value, low=0.0, high=1.0, low_open=True)
    if key == "gamma":
        return _float(where, key, value, low=0.0, high=1.0)
    if key in ("critic_weight_decay", "target_policy_noise", "target_noise_clip"):
        return _float(where, key, value, low=0.0)
    if key == "max_grad_norm":
        return None if value is None else _float(where, key, value, low=0.0, low_open=True)
    if key in ("optimize_memory_usage", "use_sde", "use_sde_at_warmup"):
        return _bool(where, key, value)
    if key == "learning_rate":
        return _schedule(where, key, value, zoo_form_only=True)
    if key in ("actor_learning_rate", "critic_learning_rate", "noise_schedule"):
        return None if value is None else _schedule(where, key, value)
    if key == "critic_loss":
        if value not in CRITIC_LOSSES:
            raise where.error(key, f"expected {' or '.join(map(repr, CRITIC_LOSSES))}, got {value!r}")
        return value
    if key == "train_freq":
        if isinstance(value, (list, tuple)):
            if len(value) != 2 or value[1] not in ("step", "episode"):
                raise where.error(key, f"expected an integer or [n, 'step' | 'episode'], got {value!r}")
            return (_int(where, key, value[0], minimum=1), value[1])
        return _int(where, key, value, minimum=1)
    if key == "ent_coef":
        if _is_number(value):
            return _float(where, key, value, low=0.0)
        if value == "auto" or (isinstance(value, str) and value.startswith("auto_") and _is_float_string(value[5:])):
            return value
        raise where.error(key, f"expected a number, 'auto' or 'auto_<initial value>', got {value!r}")
    if key == "param_noise":
        return None if value is None else _float(where, key, value, low=0.0, low_open=True)
    if key == "target_entropy":
        return value if value == "auto" else _float(where, key, value)
    return value  # other arguments pass as written (strings are never evaluated)


def _is_float_string(text: str) -> bool:
    try:
        return float(text) > 0
    except ValueError:
        return False


@dataclass
class ZooConfig:
    """
    A checked entry of a Zoo-format hyperparameter file, with what is needed to build envs and a model.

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
    :param noise_type: ``"normal"``, ``"ornstein-uhlenbeck"`` or None
    :param noise_std: the noise's standard deviation (``sigma``)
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
    normalize: dict[str, Any] | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    monitor_kwargs: dict[str, Any] = field(default_factory=dict)
    env_wrappers: list[tuple[type, dict[str, Any]]] = field(default_factory=list)
    vec_env_wrappers: list[tuple[type, dict[str, Any]]] = field(default_factory=list)
    frame_stack: int | None = None
    callbacks: list[tuple[type, dict[str, Any]]] = field(default_factory=list)

    def with_overrides(self, overrides: Mapping[str, Any]) -> "ZooConfig":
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
        self, action_space: spaces.Space, n_envs: int = 1, seed: int | None = None
    ) -> ActionNoise | None:
        """
        The action noise of ``noise_type`` and ``noise_std``, sized to the action space.

        Uses :mod:`sb3_ddpg_ext.noise` (seeded, one state per env, scaled by ``noise_schedule``).

        :param action_space: the env's (Box) action space
        :param n_envs: number of envs (each gets its own noise state)
        :param seed: seed of the noise's generator (None: :class:`sb3_ddpg_ext.DDPG` seeds it from the model's seed)
        :return: the noise, or None without ``noise_type``
        """
        if self.noise_type is None:
            return None
        if not isinstance(action_space, spaces.Box):
            raise HyperparamsError(
                f"action noise needs a Box action space, got {action_space}", self.file, self.entry, "noise_type"
            )
        return noise.make_action_noise(self.noise_type, self.noise_std, action_space, n_envs=n_envs, seed=seed)

    def make_env(
        self, n_envs: int | None = None, seed: int | None = None, monitor_dir: str | None = None, eval_env: bool = False
    ) -> VecEnv:
        """
        The vectorised env of the entry: ``env_kwargs``, Monitor, wrappers, ``VecNormalize`` and frame stacking.

        :param n_envs: number of envs (default: the entry's ``n_envs``)
        :param seed: seed of the first env (the others get ``seed + i``)
        :param monitor_dir: where Monitor writes its csv files (None: not written)
        :param eval_env: an env for evaluation: ``VecNormalize`` neither updates its statistics nor normalises rewards
        :return: the env
        """
        from stable_baselines3.common.env_util import make_vec_env

        ensure_env_registered(self.env_id)
        wrappers = self.env_wrappers

        def wrap(env: gym.Env) -> gym.Env:
            for wrapper_class, kwargs in wrappers:
                env = wrapper_class(env, **kwargs)
            return env

        env = make_vec_env(
            self.env_id,
            n_envs=self.n_envs if n_envs is None else n_envs,
            seed=seed,
            env_kwargs=self.env_kwargs,
            monitor_dir=monitor_dir,
            wrapper_class=wrap if wrappers else None,
            monitor_kwargs=self.monitor_kwargs or None,
        )
        for wrapper_class, kwargs in self.vec_env_wrappers:
            env = wrapper_class(env, **kwargs)
        if self.normalize is not None:
            kwargs = dict(self.normalize)
            if eval_env:
                kwargs.update(training=False, norm_reward=False)
            env = VecNormalize(env, **kwargs)
        if self.frame_stack is not None:
            env = VecFrameStack(env, self.frame_stack)
        return env

    def make_model(self, env: VecEnv | gym.Env, seed: int | None = None, **kwargs: Any) -> BaseAlgorithm:
        """
        The algorithm, built from the entry for ``env``.

        :param env: the training env (see :meth:`make_env`)
        :param seed: seed of the algorithm and of its action noise
        :param kwargs: further constructor arguments (``verbose``, ``tensorboard_log``, ``device``), which override
            the entry's
        :return: the model
        """
        n_envs = env.num_envs if isinstance(env, VecEnv) else 1
        # DDPG seeds its noise from the model's seed (a stream of its own); other algorithms get a seed here.
        noise_seed = None if issubclass(self.algo_class, DDPG) or seed is None else seed + 1
        action_noise = self.make_action_noise(env.action_space, n_envs=n_envs, seed=noise_seed)
        arguments = {**self.model_kwargs, **kwargs}
        if action_noise is not None:
            arguments["action_noise"] = action_noise
        return self.algo_class(env=env, seed=seed, **arguments)

    def make_callbacks(self) -> list[BaseCallback]:
        """:return: the entry's callbacks, built"""
        return [callback_class(**kwargs) for callback_class, kwargs in self.callbacks]

    def to_yaml(self) -> str:
        """:return: the entry in the Zoo's format, ``{env_id: hyperparams}``, readable by :func:`read_hyperparams`"""
        return yaml.safe_dump({self.env_id: _plain(self.hyperparams)}, sort_keys=False, default_flow_style=False)


def _plain(value: Any) -> Any:
    """Values as YAML can write them safely (tuples as lists)."""
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(item) for item in value]
    if isinstance(value, (np.integer, np.floating)):
        return value.item()
    return value


def _algo_class(algo: "str | type[BaseAlgorithm]") -> type[BaseAlgorithm]:
    if isinstance(algo, type):
        return algo
    if algo in ("ddpg_ext", "ddpg"):
        return DDPG
    if algo in ("td3", "sac"):
        import stable_baselines3

        return getattr(stable_baselines3, algo.upper())
    raise ValueError(f"unknown algorithm {algo!r}: expected 'ddpg_ext', 'td3', 'sac' or an algorithm class")


def parse_entry(
    hyperparams: Mapping[str, Any],
    env_id: str,
    algo: "str | type[BaseAlgorithm]" = "ddpg_ext",
    file: "str | os.PathLike[str] | None" = None,
    entry: str | None = None,
) -> ZooConfig:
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
    algo_class = _algo_class(algo)
    where = _Where(None if file is None else str(file), env_id if entry is None else entry)
    raw = dict(hyperparams)
    allowed = [name for name in _accepted_keywords(algo_class) or [] if name not in ("self", "env")]
    for key in raw:
        if not isinstance(key, str):
            raise where.error(None, f"keys must be strings, got {key!r}")
        if key in _REJECTED:
            raise where.error(key, f"not allowed in a hyperparameter file: {_REJECTED[key]}")
        if key not in allowed and key not in ENV_KEYS:
            known = [*ENV_KEYS, *(name for name in allowed if name not in _REJECTED)]
            raise where.error(key, f"unknown key for {algo_class.__name__}{_suggest(key, known)}")

    if "n_timesteps" not in raw:
        raise where.error("n_timesteps", "missing: every entry gives its training budget")
    if "policy" not in raw:
        raise where.error("policy", f"missing: give one of {sorted(getattr(algo_class, 'policy_aliases', {}))}")
    n_timesteps = _int(where, "n_timesteps", raw["n_timesteps"], minimum=1)
    n_envs = _int(where, "n_envs", raw.get("n_envs", 1), minimum=1)
    frame_stack = None if raw.get("frame_stack") is None else _int(where, "frame_stack", raw["frame_stack"], minimum=1)

    noise_type = raw.get("noise_type")
    noise_std = 0.0
    if noise_type is not None:
        if noise_type not in NOISE_TYPES:
            raise where.error("noise_type", f"expected one of {list(NOISE_TYPES)} or null, got {noise_type!r}")
        if "noise_std" not in raw:
            raise where.error("noise_std", f"missing: noise_type {noise_type!r} needs noise_std")
        noise_std = _float(where, "noise_std", raw["noise_std"], low=0.0)
    elif raw.get("noise_std") is not None:
        raise where.error("noise_std", "given without noise_type ('normal' or 'ornstein-uhlenbeck')")

    normalize: dict[str, Any] | None = None
    if "normalize" in raw:
        value = raw["normalize"]
        if isinstance(value, bool):
            normalize = {} if value else None
        else:
            normalize = _literal_mapping(where, "normalize", value)
            _check_keywords(where, "normalize", normalize, VecNormalize, exclude=("venv",))
        if normalize is not None and "gamma" in raw:
            normalize["gamma"] = _float(where, "gamma", raw["gamma"], low=0.0, high=1.0)  # as the Zoo does

    from stable_baselines3.common.monitor import Monitor

    env_kwargs: dict[str, Any] = {}
    if raw.get("env_kwargs") is not None:
        if not isinstance(raw["env_kwargs"], dict):  # the Zoo passes it on as written: no strings
            raise where.error(
                "env_kwargs", f"expected a mapping of the env's keyword arguments, got {raw['env_kwargs']!r}"
            )
        env_kwargs = _literal_mapping(where, "env_kwargs", raw["env_kwargs"])
    monitor_kwargs = {}
    if raw.get("monitor_kwargs") is not None:
        monitor_kwargs = _literal_mapping(where, "monitor_kwargs", raw["monitor_kwargs"])
        _check_keywords(where, "monitor_kwargs", monitor_kwargs, Monitor, exclude=("env", "filename"))
    env_wrappers = _class_list(where, "env_wrapper", raw.get("env_wrapper"), gym.Wrapper, "a gymnasium wrapper class")
    vec_env_wrappers = _class_list(
        where, "vec_env_wrapper", raw.get("vec_env_wrapper"), VecEnvWrapper, "a VecEnvWrapper class"
    )
    callbacks = _class_list(where, "callback", raw.get("callback"), BaseCallback, "an SB3 callback class")

    model_kwargs: dict[str, Any] = {}
    policy_class = _policy_class(where, algo_class, raw["policy"])
    model_kwargs["policy"] = raw["policy"] if "." not in raw["policy"] else policy_class
    for key, value in raw.items():
        if key in ENV_KEYS or key == "policy":
            continue
        if key == "policy_kwargs":
            model_kwargs[key] = _check_policy_kwargs(where, policy_class, value)
        elif key == "replay_buffer_class":
            from stable_baselines3.common.buffers import ReplayBuffer

            model_kwargs[key] = _class_value(
                where, key, value, ReplayBuffer, "a replay buffer class such as HerReplayBuffer"
            )
        elif key == "replay_buffer_kwargs":
            model_kwargs[key] = _literal_mapping(where, key, value)
        else:
            model_kwargs[key] = _check_model_key(where, key, value)
    if "replay_buffer_kwargs" in model_kwargs:
        from stable_baselines3.common.buffers import ReplayBuffer

        buffer_class = model_kwargs.get("replay_buffer_class", ReplayBuffer)
        _check_keywords(
            where,
            "replay_buffer_kwargs",
            model_kwargs["replay_buffer_kwargs"],
            buffer_class,
            exclude=("buffer_size", "observation_space", "action_space", "device", "n_envs", "env"),
        )

    return ZooConfig(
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
        normalize=normalize,
        env_kwargs=env_kwargs,
        monitor_kwargs=monitor_kwargs,
        env_wrappers=env_wrappers,
        vec_env_wrappers=vec_env_wrappers,
        frame_stack=frame_stack,
        callbacks=callbacks,
    )


def select_entry(entries: Mapping[str, Any], env_id: str, file: "str | os.PathLike[str] | None" = None) -> str:
    """
    The entry of a file used for an env: the env's own, else ``default`` (as the Zoo chooses).

    :param entries: the file's entries
    :param env_id: the env
    :param file: named in the error
    :return: the entry's name
    :raises HyperparamsError: when the file has neither
    """
    if env_id in entries:
        return env_id
    if "default" in entries:
        return "default"
    listed = ", ".join(sorted(entries)) or "none"
    raise HyperparamsError(
        f"no entry for {env_id!r} and no 'default' entry{_suggest(env_id, list(entries))}; entries: {listed}", file=file
    )


def read_hyperparams(
    env_id: str,
    path: "str | os.PathLike[str] | None" = None,
    algo: "str | type[BaseAlgorithm]" = "ddpg_ext",
    overrides: Mapping[str, Any] | None = None,
) -> ZooConfig:
    """
    Read the entry for ``env_id`` from a Zoo-format file, safely, and check it.

    :param env_id: the Gymnasium id; it must be registered (robotics envs are registered on demand)
    :param path: the YAML file (default: the package's ``hyperparams/ddpg_ext.yml``)
    :param algo: the algorithm the file is for (``"ddpg_ext"``, ``"td3"``, ``"sac"`` or a class)
    :param overrides: keys replacing the entry's (file form; None removes a key)
    :return: the checked config
    :raises HyperparamsError: for an unknown env id, a file without an entry for it (nor ``default``), and any
        problem in the entry (the message names the file, the entry and the key)
    """
    path = DEFAULT_HYPERPARAMS if path is None else Path(path)
    try:
        ensure_env_registered(env_id)
    except HyperparamsError as error:
        raise HyperparamsError(error.message, file=path) from None
    entries = load_hyperparams_file(path)
    entry = select_entry(entries, env_id, file=path)
    hyperparams = dict(entries[entry])
    if overrides:
        for key, value in overrides.items():
            if value is None:
                hyperparams.pop(key, None)
            else:
                hyperparams[key] = value
    return parse_entry(hyperparams, env_id, algo=algo, file=path, entry=entry)


def check_file(path: "str | os.PathLike[str]", algo: "str | type[BaseAlgorithm]" = "ddpg_ext") -> dict[str, ZooConfig]:
    """
    Check every entry of a file (env ids are not required to be registered: ``default`` has none).

    :param path: the YAML file
    :param algo: the algorithm the file is for
    :return: the config of each entry
    :raises HyperparamsError: for the first problem found
    """
    entries = load_hyperparams_file(path)
    return {entry: parse_entry(hyperparams, entry, algo=algo, file=path) for entry, hyperparams in entries.items()}
