"""
Reading an entry from a file: :func:`read_hyperparams` (the entry for an env, or ``default``, as the Zoo chooses) and
:func:`check_file` (every entry of a file).
"""

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_ddpg_ext.common.errors import HyperparamsError
from sb3_ddpg_ext.config.entry import EntryConfig, parse_entry
from sb3_ddpg_ext.config.envs import ensure_env_registered
from sb3_ddpg_ext.config.yaml_io import DEFAULT_HYPERPARAMS, load_hyperparams_file
from sb3_ddpg_ext.literals.safe_eval import suggest

__all__ = ["check_file", "read_hyperparams", "select_entry"]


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
        f"no entry for {env_id!r} and no 'default' entry{suggest(env_id, list(entries))}; entries: {listed}", file=file
    )


def read_hyperparams(
    env_id: str,
    path: "str | os.PathLike[str] | None" = None,
    algo: "str | type[BaseAlgorithm]" = "ddpg_ext",
    overrides: Mapping[str, Any] | None = None,
) -> EntryConfig:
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


def check_file(
    path: "str | os.PathLike[str]", algo: "str | type[BaseAlgorithm]" = "ddpg_ext"
) -> dict[str, EntryConfig]:
    """
    Check every entry of a file (env ids are not required to be registered: ``default`` has none).

    :param path: the YAML file
    :param algo: the algorithm the file is for
    :return: the config of each entry
    :raises HyperparamsError: for the first problem found
    """
    entries = load_hyperparams_file(path)
    return {entry: parse_entry(hyperparams, entry, algo=algo, file=path) for entry, hyperparams in entries.items()}
