"""
Files written whole or not at all, and the record of versions a run or a model file carries.

Every file a command writes goes through :func:`atomic_write_bytes`: a temporary file in the same folder, flushed and
fsynced, then renamed over the target, so that a kill or a full disk leaves the old file or none, never half of one.
"""

import os
import platform
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["atomic_write_bytes", "atomic_write_text", "to_yaml_safe", "versions"]


def atomic_write_bytes(path: "str | os.PathLike[str]", data: bytes) -> None:
    """
    Write a file so that it is either whole or absent: to a temporary file in the same folder, flushed to disk, then
    renamed over the target (``os.replace`` is atomic within a file system).

    :param path: the file
    :param data: its content
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as file:
            file.write(data)
            file.flush()
            os.fsync(file.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: "str | os.PathLike[str]", text: str) -> None:
    """:func:`atomic_write_bytes` for text (UTF-8)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def versions() -> dict[str, str]:
    """:return: the versions that matter to reproduce a run"""
    import gymnasium
    import numpy
    import stable_baselines3
    import torch

    from sb3_ddpg_ext.version import __version__

    return {
        "sb3_ddpg_ext": __version__,
        "stable_baselines3": stable_baselines3.__version__,
        "gymnasium": gymnasium.__version__,
        "torch": str(torch.__version__),
        "numpy": numpy.__version__,
        "python": platform.python_version(),
    }


def to_yaml_safe(value: Any) -> Any:
    """Values as YAML's safe dumper writes them (tuples as lists, NumPy scalars as Python numbers, paths as str)."""
    if isinstance(value, Mapping):
        return {str(key): to_yaml_safe(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_yaml_safe(item) for item in value]
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, "item") and callable(value.item) and getattr(value, "ndim", None) == 0:
        return value.item()
    if isinstance(value, bool) or value is None:
        return value
    if isinstance(value, str):  # str subclasses (torch's version) as plain str
        return str(value)
    if isinstance(value, (int, float)):
        return value
    return str(value)
