"""
Safe reading of Zoo-format YAML files: PyYAML's safe loader (YAML tags that build Python objects, ``!!python/...``,
are rejected), no duplicate keys, bounded size and alias expansion. Only a file's shape is checked here; the keys and
values of its entries are checked by :func:`sb3_ddpg_ext.config.parse_entry`.
"""

import os
from pathlib import Path
from typing import Any

import yaml

from sb3_ddpg_ext.common.errors import HyperparamsError

__all__ = [
    "DEFAULT_HYPERPARAMS",
    "HYPERPARAMS_DIR",
    "MAX_FILE_BYTES",
    "MAX_YAML_DEPTH",
    "MAX_YAML_NODES",
    "default_hyperparams_path",
    "load_hyperparams_file",
    "safe_load_yaml",
]

#: Directory of the hyperparameter files shipped with the package (``hyperparams/ddpg_ext.yml`` at the top of the
#: repository is a link to the file here).
HYPERPARAMS_DIR = Path(__file__).parent.parent / "hyperparams"
#: The default file: DDPG (``ddpg_ext``) hyperparameters per environment.
DEFAULT_HYPERPARAMS = HYPERPARAMS_DIR / "ddpg_ext.yml"

MAX_FILE_BYTES = 1 << 20  # hyperparameter files are small; refuse anything larger before parsing it
MAX_YAML_NODES = 100_000  # bounds the work on YAML alias expansion ("billion laughs")
MAX_YAML_DEPTH = 50  # hyperparameter files nest a few levels; PyYAML's parser recurses (RecursionError past ~1000)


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


def _count_nodes(value: Any, limit: int = MAX_YAML_NODES, max_depth: int = MAX_YAML_DEPTH) -> None:
    """Walk the loaded YAML (aliases counted each time they appear) and stop past ``limit`` nodes or ``max_depth``
    levels of nesting."""
    stack, count = [(value, 0)], 0
    while stack:
        item, depth = stack.pop()
        count += 1
        if count > limit:
            raise ValueError(f"the file expands to more than {limit} values (YAML aliases?)")
        if depth > max_depth:
            raise ValueError(f"the YAML is nested deeper than {max_depth} levels")
        if isinstance(item, dict):
            stack.extend((child, depth + 1) for child in (*item.keys(), *item.values()))
        elif isinstance(item, list):
            stack.extend((child, depth + 1) for child in item)


def _nesting(text: str) -> int:
    """The deepest nesting of flow collections (``[``, ``{``) or of indentation levels, counted without parsing (a
    bound checked before PyYAML's recursive parser sees the text)."""
    deepest = depth = 0
    for char in text:
        if char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth = max(0, depth - 1)
    indents = {len(line) - len(line.lstrip(" ")) for line in text.splitlines() if line.strip()}
    return max(deepest, len(indents))


def safe_load_yaml(text: str) -> Any:
    """
    Parse YAML text with the package's safe loader: PyYAML's safe loader (no Python tags), no duplicate keys, at most
    :data:`MAX_YAML_NODES` values once aliases are expanded and :data:`MAX_YAML_DEPTH` levels of nesting.

    :param text: the YAML text
    :return: the value
    :raises ValueError: naming what was refused (one line)
    """
    if _nesting(text) > 2 * MAX_YAML_DEPTH:  # brackets inside strings count too: a generous bound
        raise ValueError(f"the YAML is nested deeper than {MAX_YAML_DEPTH} levels")
    try:
        data = yaml.load(text, Loader=_SafeLoader)
    except yaml.constructor.ConstructorError as error:
        hint = " (YAML tags that build Python objects are not allowed)" if "python/" in str(error) else ""
        raise ValueError(f"not a safe YAML file{hint}: {_one_line(error)}") from None
    except yaml.YAMLError as error:
        raise ValueError(f"not a valid YAML file: {_one_line(error)}") from None
    except RecursionError:
        raise ValueError(f"the YAML is nested deeper than {MAX_YAML_DEPTH} levels") from None
    _count_nodes(data)
    return data


def _one_line(error: Exception) -> str:
    return " ".join(str(error).split())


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
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise HyperparamsError(
            "not a text file (not valid UTF-8): a hyperparameter file is YAML text", file=path
        ) from None
    except OSError as error:
        raise HyperparamsError(f"cannot read the file: {error.strerror or error}", file=path) from None
    if "\x00" in text:
        raise HyperparamsError("not a text file (it holds NUL bytes): a hyperparameter file is YAML text", file=path)
    try:
        data = safe_load_yaml(text)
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
