"""
What a comparison compares: methods, each one way of getting a checked entry for an env.

=====================  ===========================================================================================
``ddpg-ext``           our DDPG with the env's entry of ``--hyperparams`` (default: ``hyperparams/ddpg_ext.yml``)
preset names           :data:`sb3_ddpg_ext.presets.PRESETS` (``ddpg``, ``ddpg-paper``, ``td3``, ``sac``, ``ladder-*``,
                       ``sb3-ddpg``, ``tqc``, ``crossq``) applied to the env's entry of ``--hyperparams``: the
                       preset's algorithm settings, the entry's env setup (policy, HER, normalisation:
                       :func:`sb3_ddpg_ext.presets.apply_preset`)
``sb3-ddpg-entry``     SB3's own DDPG (``stable_baselines3.DDPG``) with the same entry as ``ddpg-ext``, so that the
                       difference is the implementation: equal ``actor_learning_rate`` and ``critic_learning_rate``
                       become SB3's one ``learning_rate``; a key SB3's DDPG has no option for (``noise_schedule``,
                       ``critic_weight_decay``, two different learning rates, TD3's options...) is refused, naming
                       the key; keys the entry leaves out take each class's defaults (the same for both)
``zoo-ddpg``,          SB3's DDPG, TD3 or SAC, or sb3-contrib's TQC or CrossQ, with the env's entry of the RL
``zoo-td3``,           Zoo's own tuned file (``rl_zoo3/hyperparams/<algo>.yml`` of the installed ``rl_zoo3``):
``zoo-sac``,           the entry of the env's Zoo id (:data:`ZOO_ENV_IDS`: the Fetch tasks); else the env's entry;
``zoo-tqc``,           else the entry of the same env's nearest other version (the Zoo tunes MuJoCo on v4:
``zoo-crossq``         ``HalfCheetah-v5`` takes ``HalfCheetah-v4``); else the file's ``default``, except for the
                       envs of :data:`ZOO_ENV_IDS`, which are refused where the Zoo has no entry for them
=====================  ===========================================================================================

**The Fetch tasks' Zoo ids.** The Zoo's files name the Fetch tasks by their ``-v1`` ids (mujoco-py), which
gymnasium-robotics still registers but cannot make without mujoco-py; it serves the same tasks (observations, sparse
reward, 50-step episodes, ``is_success``) as ``-v4`` on the MuJoCo bindings (v2), with reset fixes (v3, v4). A ``zoo-*``
method on a ``-v4`` id takes the Zoo's ``-v1`` entry, explicitly (:data:`ZOO_ENV_IDS`), and says so
(:func:`zoo_entry_note`, printed by ``compare`` and recorded in each cell's ``source``). Where the Zoo's file has no
entry for the task (``ddpg.yml``, ``td3.yml`` and ``crossq.yml`` have none; ``sac.yml`` only FetchReach), the method
is refused: the file's ``default`` entry is an ``MlpPolicy`` without HER, which cannot even read a goal env.

**Variants**: ``METHOD@VARIANT`` (``ddpg-ext@ou-sched``) is the method with the keys of the entry ``VARIANT`` of a
variants file (``compare --variants FILE``: Zoo-format YAML read by the safe reader,
:func:`sb3_ddpg_ext.config.yaml_io.load_hyperparams_file`, ``{variant: {key: value}}``, a null value removing the
key), so that variants of one method run as methods of one study (the noise ablation,
``benchmarks/experiments/noise_ablation.yml``).

Every method then gets the comparison's budget (``n_timesteps``), its variant's keys and the overrides, in that order,
through the same reader (:meth:`sb3_ddpg_ext.config.ZooConfig.with_overrides`). The budget is the command's alone (the
one each cell trains for): a variant or an override that sets ``n_timesteps`` is refused. A callback path that leads
outside the run folder is refused when the grid is built.
"""

import importlib.util
import os
import re
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

from sb3_ddpg_ext.config import HyperparamsError, ZooConfig, ensure_env_registered, parse_entry
from sb3_ddpg_ext.config.yaml_io import load_hyperparams_file
from sb3_ddpg_ext.presets import list_presets
from sb3_ddpg_ext.run.build import check_callback_paths, resolve_config

__all__ = [
    "OWN_METHOD",
    "SB3_ENTRY_METHOD",
    "ZOO_ENV_IDS",
    "ZOO_METHODS",
    "is_method",
    "list_methods",
    "load_variants",
    "resolve_method",
    "split_method",
    "zoo_entry",
    "zoo_entry_name",
    "zoo_entry_note",
    "zoo_hyperparams_path",
]

_VARIANT = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")

#: Our DDPG with the env's entry of the hyperparameter file.
OWN_METHOD = "ddpg-ext"
#: SB3's own DDPG with our DDPG's entry (the robotics row: the same settings on the other implementation).
SB3_ENTRY_METHOD = "sb3-ddpg-entry"
#: Methods reading the RL Zoo's file: method -> (Zoo file, algorithm key of our reader).
ZOO_METHODS = {
    "zoo-ddpg": ("ddpg", "sb3-ddpg"),
    "zoo-td3": ("td3", "td3"),
    "zoo-sac": ("sac", "sac"),
    "zoo-tqc": ("tqc", "tqc"),
    "zoo-crossq": ("crossq", "crossq"),
}
#: The Zoo's ids of envs it tuned under another version's id (see the module's documentation): env -> Zoo id. Every
#: ``zoo-*`` method reads the Zoo id's entry for these envs, and none other.
ZOO_ENV_IDS: Mapping[str, str] = MappingProxyType(
    {
        f"Fetch{task}{dense}-v4": f"Fetch{task}{dense}-v1"
        for task in ("Reach", "Push", "Slide", "PickAndPlace")
        for dense in ("", "Dense")
    }
)


def list_methods() -> list[str]:
    """:return: every method's name"""
    return [OWN_METHOD, *list_presets(), SB3_ENTRY_METHOD, *ZOO_METHODS]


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
    :param algo: the Zoo's algorithm key (``ddpg``, ``td3``, ``sac``, ``tqc``, ``crossq``)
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


def zoo_entry(entries: Mapping[str, Any], env_id: str) -> tuple[str | None, str]:
    """
    :param entries: a Zoo file's entries
    :param env_id: the env
    :return: the entry's name and why it was taken (``"zoo id"``: the env's Zoo id of :data:`ZOO_ENV_IDS`; ``"env"``;
        ``"nearest version"``: of the same env, the newer on a tie; ``"default"``), or ``(None, why not)``: an env of
        :data:`ZOO_ENV_IDS` whose Zoo id has no entry (never the ``default``), or a file without ``default``
    """
    if env_id in ZOO_ENV_IDS:
        zoo_id = ZOO_ENV_IDS[env_id]
        if zoo_id in entries:
            return zoo_id, "zoo id"
        return None, f"no entry for {zoo_id!r} (the Zoo's id of {env_id}), and its 'default' entry is not for it"
    if env_id in entries:
        return env_id, "env"
    parsed = _version(env_id)
    if parsed is not None:
        name, version = parsed
        others = [
            (abs(v - version), -v, key) for key in entries if (p := _version(key)) and p[0] == name for v in [p[1]]
        ]
        if others:
            return min(others)[2], "nearest version"
    if "default" in entries:
        return "default", "default"
    return None, f"no entry for {env_id!r} and no 'default' entry"


def zoo_entry_name(entries: Mapping[str, Any], env_id: str) -> str | None:
    """:return: the name of :func:`zoo_entry` (None: refused)"""
    return zoo_entry(entries, env_id)[0]


def zoo_entry_note(method: str, env_id: str) -> str | None:
    """
    :param method: a method (``METHOD@VARIANT`` too)
    :param env_id: the env
    :return: for a ``zoo-*`` method that does not take the env's own entry of the Zoo's file, the line that says
        which it takes and why (None otherwise, and where the method is refused: :func:`resolve_method` says why)
    """
    base, _ = split_method(method)
    if base not in ZOO_METHODS:
        return None
    zoo_algo = ZOO_METHODS[base][0]
    entry, why = zoo_entry(load_hyperparams_file(zoo_hyperparams_path(zoo_algo)), env_id)
    if entry is None or why == "env":
        return None
    reason = {
        "zoo id": f"the Zoo's id of {env_id}, mapped by sb3_ddpg_ext.compare.methods.ZOO_ENV_IDS",
        "nearest version": f"the Zoo has no {env_id} entry: the nearest version it tuned",
        "default": f"the Zoo has no entry for {env_id} nor another version of it",
    }[why]
    return f"{method} on {env_id}: rl_zoo3's {zoo_algo}.yml entry {entry!r} ({reason})"


def on_sb3_ddpg(config: ZooConfig) -> ZooConfig:
    """
    :param config: an entry of our DDPG
    :return: the same entry for SB3's own DDPG (see the module's documentation), checked by the same reader
    :raises HyperparamsError: naming a key SB3's DDPG has no option for
    """
    raw = dict(config.hyperparams)
    rates = {key: raw.pop(key) for key in ("actor_learning_rate", "critic_learning_rate") if key in raw}
    if rates:
        if len(rates) == 1 or len({str(value) for value in rates.values()}) > 1 or "learning_rate" in raw:
            raise HyperparamsError(
                f"{SB3_ENTRY_METHOD} runs the entry on SB3's DDPG, which has one learning_rate for the actor and the "
                f"critic: the entry gives {', '.join(f'{k} {v!r}' for k, v in rates.items())}"
                + (" beside learning_rate" if "learning_rate" in raw else ""),
                file=config.file,
                entry=config.entry,
                key=next(iter(rates)),
            )
        raw["learning_rate"] = next(iter(rates.values()))
    try:
        return parse_entry(raw, config.env_id, algo="sb3-ddpg", file=config.file, entry=config.entry)
    except HyperparamsError as error:
        raise HyperparamsError(
            f"{SB3_ENTRY_METHOD} runs the entry on SB3's DDPG, which refuses it: {error}", file=None
        ) from None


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
    :raises HyperparamsError: for an unknown method, variant or env, an entry the reader refuses, ``n_timesteps`` in
        a variant or the overrides beside ``n_timesteps`` (the comparison's budget is the one every method trains
        for), or a callback path outside the run folder (:func:`~sb3_ddpg_ext.run.build.check_callback_paths`)
    """
    config = _resolve(method, env_id, hyperparams, n_timesteps, overrides, variants)
    # Refused here, when the grid is built, not by each worker mid-grid (sb3_ddpg_ext.run.build.make_callbacks)
    check_callback_paths(config, hint="as every cell runs in its own run folder (OUTPUT/runs/<method>/<env>_seed<k>)")
    return config


def _resolve(
    method: str,
    env_id: str,
    hyperparams: "str | os.PathLike[str] | None",
    n_timesteps: int | None,
    overrides: Mapping[str, Any] | None,
    variants: Mapping[str, Mapping[str, Any]] | None,
) -> ZooConfig:
    if variants is not None and not isinstance(variants, Mapping):  # a path here would be read as its letters
        raise TypeError(f"variants: the loaded variants (load_variants(path)), got {type(variants).__name__}")
    method, variant = split_method(method)
    changes = dict(overrides or {})
    if n_timesteps is not None and "n_timesteps" in changes:
        raise HyperparamsError(
            "--override n_timesteps: a comparison trains every method for its --n-timesteps (one per env there)",
            file="command line",
        )
    if variant is not None:
        if variants is None or variant not in variants:
            known = ", ".join(sorted(variants or {})) or "none: give --variants FILE"
            raise HyperparamsError(f"unknown variant {variant!r} of method {method!r} (variants: {known})")
        if n_timesteps is not None and "n_timesteps" in variants[variant]:
            raise HyperparamsError(
                f"variant {variant!r} sets n_timesteps: a comparison trains every method for its --n-timesteps "
                "(one per env there), so a variant cannot change the budget"
            )
        changes = {**variants[variant], **changes}
    if n_timesteps is not None:
        changes = {"n_timesteps": n_timesteps, **changes}
    if method == OWN_METHOD:
        return resolve_config(env_id, hyperparams, overrides=changes)
    if method in list_presets():
        return resolve_config(env_id, hyperparams, preset=method, overrides=changes)
    if method == SB3_ENTRY_METHOD:
        return on_sb3_ddpg(resolve_config(env_id, hyperparams, overrides=changes))
    if method in ZOO_METHODS:
        zoo_algo, algo = ZOO_METHODS[method]
        path = zoo_hyperparams_path(zoo_algo)
        ensure_env_registered(env_id)
        entries = load_hyperparams_file(path)
        entry, why = zoo_entry(entries, env_id)
        if entry is None:
            raise HyperparamsError(f"{method} cannot run on {env_id}: {why}", file=path)
        config = parse_entry(entries[entry], env_id, algo=algo, file=path, entry=entry)
        return config.with_overrides(changes) if changes else config
    raise HyperparamsError(f"unknown method {method!r}: expected one of {', '.join(list_methods())}")
