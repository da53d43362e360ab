"""
What a comparison compares: methods, each one way of getting a checked entry for an env.

=====================  ===========================================================================================
``ddpg-ext``           our DDPG with the env's entry of ``--hyperparams`` (default: ``hyperparams/ddpg_ext.yml``)
preset names           :data:`sb3_ddpg_ext.presets.PRESETS` (``ddpg``, ``ddpg-paper``, ``td3``, ``sac``, ``ladder-*``,
                       ``sb3-ddpg``) applied to the env's entry of ``--hyperparams``: the preset's algorithm settings,
                       the entry's env setup (:func:`sb3_ddpg_ext.presets.apply_preset`)
``zoo-ddpg``,          SB3's DDPG, TD3 or SAC with the env's entry of the RL Zoo's own tuned file
``zoo-td3``,           (``rl_zoo3/hyperparams/<algo>.yml`` of the installed ``rl_zoo3``); an env without an entry
``zoo-sac``            takes the entry of the same env's nearest other version (the Zoo tunes MuJoCo on v4:
                       ``HalfCheetah-v5`` takes ``HalfCheetah-v4``), else the file's ``default``
=====================  ===========================================================================================

**Variants**: ``METHOD@VARIANT`` (``ddpg-ext@ou-sched``) is the method with the keys of the entry ``VARIANT`` of a
variants file (``compare --variants FILE``: Zoo-format YAML read by the safe reader,
:func:`sb3_ddpg_ext.config.yaml_io.load_hyperparams_file`, ``{variant: {key: value}}``, a null value removing the
key), so that variants of one method run as methods of one study (the noise ablation,
``benchmarks/noise_ablation.yml``).

Every method then gets the comparison's budget (``n_timesteps``), its variant's keys and the overrides, in that order,
through the same reader (:meth:`sb3_ddpg_ext.config.ZooConfig.with_overrides`).
"""

import importlib.util
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from sb3_ddpg_ext.config import HyperparamsError, ZooConfig, ensure_env_registered, parse_entry
from sb3_ddpg_ext.config.yaml_io import load_hyperparams_file
from sb3_ddpg_ext.presets import list_presets
from sb3_ddpg_ext.run.build import resolve_config

__all__ = [
    "OWN_METHOD",
    "ZOO_METHODS",
    "is_method",
    "list_methods",
    "load_variants",
    "resolve_method",
    "split_method",
    "zoo_entry_name",
    "zoo_hyperparams_path",
]

_VARIANT = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")

#: Our DDPG with the env's entry of the hyperparameter file.
OWN_METHOD = "ddpg-ext"
#: Methods reading the RL Zoo's file: method -> (Zoo file, algorithm key of our reader).
ZOO_METHODS = {"zoo-ddpg": ("ddpg", "sb3-ddpg"), "zoo-td3": ("td3", "td3"), "zoo-sac": ("sac", "sac")}


def list_methods() -> list[str]:
    """:return: every method's name"""
    return [OWN_METHOD, *list_presets(), *ZOO_METHODS]


def split_method(name: str) -> tuple[str, str | None]:
    """:return: ``("ddpg-ext", "ou-sched")`` for ``"ddpg-ext@ou-sched"``, ``(name, None)`` without a variant"""
    base, sep, variant = name.partition("@")
    return (base, variant) if sep else (name, None)


def is_method(name: str) -> bool:
    """:return: whether ``name`` is a method, or ``METHOD@VARIANT`` with a well-formed variant name"""
    base, variant = split_method(name)
    return base in list_methods() and (variant is None or bool(_VARIANT.match(variant)))


def load_variants(path: "str | os.PathLike[str]") -> dict[str, dict[str, Any]]:
    """
    :param path: the variants file (``{variant: {key: value}}``)
    :return: its variants, each a mapping of entry keys (checked by the reader when a method uses it)
    :raises HyperparamsError: for a file the safe reader refuses or a badly named variant
    """
    variants = load_hyperparams_file(path)
    for name in variants:
        if not _VARIANT.match(str(name)):
            raise HyperparamsError(f"variant name {name!r}: letters, digits, '_', '.' and '-' only", file=path)
    return variants


def zoo_hyperparams_path(algo: str) -> Path:
    """
    :param algo: the Zoo's algorithm key (``ddpg``, ``td3``, ``sac``)
    :return: the installed ``rl_zoo3/hyperparams/<algo>.yml``
    :raises HyperparamsError: when rl_zoo3 is not installed
    """
    spec = importlib.util.find_spec("rl_zoo3")
    if spec is None or spec.origin is None:
        raise HyperparamsError(f"the zoo-{algo} method reads rl_zoo3's hyperparams/{algo}.yml: pip install rl_zoo3")
    return Path(spec.origin).parent / "hyperparams" / f"{algo}.yml"


def _version(env_id: str) -> tuple[str, int] | None:
    match = re.fullmatch(r"(.+)-v(\d+)", env_id)
    return None if match is None else (match.group(1), int(match.group(2)))


def zoo_entry_name(entries: Mapping[str, Any], env_id: str) -> str | None:
    """
    :param entries: a Zoo file's entries
    :param env_id: the env
    :return: the env's entry, else the entry of its nearest other version (the newer on a tie), else ``default``,
        else None
    """
    if env_id in entries:
        return env_id
    parsed = _version(env_id)
    if parsed is not None:
        name, version = parsed
        others = [
            (abs(v - version), -v, key) for key in entries if (p := _version(key)) and p[0] == name for v in [p[1]]
        ]
        if others:
            return min(others)[2]
    return "default" if "default" in entries else None


def resolve_method(
    method: str,
    env_id: str,
    hyperparams: "str | os.PathLike[str] | None" = None,
    n_timesteps: int | None = None,
    overrides: Mapping[str, Any] | None = None,
    variants: Mapping[str, Mapping[str, Any]] | None = None,
) -> ZooConfig:
    """
    The checked entry a method runs on an env.

    :param method: one of :func:`list_methods`
    :param env_id: the Gymnasium id
    :param hyperparams: our hyperparameter file (default: the package's ``hyperparams/ddpg_ext.yml``)
    :param n_timesteps: the budget (default: the entry's)
    :param overrides: keys replacing the entry's (file form), applied last
    :param variants: the variants a ``METHOD@VARIANT`` name takes its keys from (:func:`load_variants`)
    :return: the config
    :raises HyperparamsError: for an unknown method, variant or env, or an entry the reader refuses
    """
    method, variant = split_method(method)
    changes = dict(overrides or {})
    if variant is not None:
        if variants is None or variant not in variants:
            known = ", ".join(sorted(variants or {})) or "none: give --variants FILE"
            raise HyperparamsError(f"unknown variant {variant!r} of method {method!r} (variants: {known})")
        changes = {**variants[variant], **changes}
    if n_timesteps is not None:
        changes = {"n_timesteps": n_timesteps, **changes}
    if method == OWN_METHOD:
        return resolve_config(env_id, hyperparams, overrides=changes)
    if method in list_presets():
        return resolve_config(env_id, hyperparams, preset=method, overrides=changes)
    if method in ZOO_METHODS:
        zoo_algo, algo = ZOO_METHODS[method]
        path = zoo_hyperparams_path(zoo_algo)
        ensure_env_registered(env_id)
        entries = load_hyperparams_file(path)
        entry = zoo_entry_name(entries, env_id)
        if entry is None:
            raise HyperparamsError(f"no entry for {env_id!r} and no 'default' entry", file=path)
        config = parse_entry(entries[entry], env_id, algo=algo, file=path, entry=entry)
        return config.with_overrides(changes) if changes else config
    raise HyperparamsError(f"unknown method {method!r}: expected one of {', '.join(list_methods())}")
