"""
Run folders: one layout, written by this module only, read by every command.

A run folder (``LOG_FOLDER/<algo or preset>/<env_id>_<n>``, the RL Zoo's naming so that its plotting scripts find our
runs) holds:

=====================  =================================================================================
``run.yml``            what the run is and where it stands: ``status`` (``running``, ``completed``, ``failed``),
                       algorithm, env, entry and its file, seed and seeds, budget, command, versions,
                       start and end times, ``results`` (the final evaluation) and ``error`` when it failed
``hyperparams.yml``    the resolved entry in the Zoo's format (``--hyperparams RUN/hyperparams.yml`` trains it
                       again; the Zoo reads it too)
``model.zip``          the trained model (written at the end)
``vecnormalize.pkl``   ``VecNormalize`` statistics, with normalisation
``checkpoints/``       periodic checkpoints, when asked for
``0.monitor.csv``      SB3's Monitor of each training env; ``progress.csv`` and TensorBoard event files: SB3's
                       logger; ``evaluations.npz`` and ``best_model.zip``: periodic evaluation
=====================  =================================================================================

Files are written atomically (to a temporary name in the same folder, then renamed), so a run killed at any point
leaves each file whole or absent, and ``run.yml`` says whether the run finished.
"""

import datetime
import glob
import hashlib
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from sb3_ddpg_ext.common.files import atomic_write_text, to_yaml_safe, versions

__all__ = [
    "RUN_FILE",
    "RunFolder",
    "hyperparams_digest",
    "next_run_dir",
]

RUN_FILE = "run.yml"
HYPERPARAMS_FILE = "hyperparams.yml"
MODEL_FILE = "model.zip"
VECNORMALIZE_FILE = "vecnormalize.pkl"
CHECKPOINT_DIR = "checkpoints"


def next_run_dir(folder: "str | os.PathLike[str]", env_id: str) -> Path:
    """
    ``folder/<env_id>_<n>`` with ``n`` one more than the largest there, the RL Zoo's naming.

    :param folder: the algorithm's log folder, e.g. ``logs/ddpg_ext``
    :param env_id: the env
    :return: the new run's folder (not created; :meth:`RunFolder.create` creates it without a race)
    """
    largest = 0
    for path in glob.glob(os.path.join(glob.escape(str(folder)), glob.escape(env_id) + "_[0-9]*")):
        suffix = path.rsplit("_", 1)[-1]
        if suffix.isdigit() and path[: -len(suffix) - 1].endswith(env_id):
            largest = max(largest, int(suffix))
    return Path(folder) / f"{env_id}_{largest + 1}"


def hyperparams_digest(text: str) -> str:
    """:return: the SHA-256 of a ``hyperparams.yml``'s text (recorded in ``run.yml`` as ``hyperparams_sha256``)"""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


class RunFolder:
    """
    One run's folder (see the module's documentation for the layout).

    :param path: the folder
    """

    def __init__(self, path: "str | os.PathLike[str]"):
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"RunFolder({str(self.path)!r})"

    @classmethod
    def create(cls, folder: "str | os.PathLike[str]", env_id: str) -> "RunFolder":
        """
        Create the next numbered run folder under ``folder`` (``<env_id>_<n>``), safe against another process
        creating one at the same time.

        :param folder: the algorithm's log folder
        :param env_id: the env
        :return: the new run folder
        :raises OSError: when ``folder`` cannot be created or written (the message names it)
        """
        folder = Path(folder)
        existing = folder
        while not existing.exists() and existing != existing.parent:  # the deepest part that exists
            existing = existing.parent
        if not existing.is_dir():
            raise NotADirectoryError(f"cannot make the log folder {str(folder)!r}: {str(existing)!r} is a file")
        if not os.access(existing, os.W_OK | os.X_OK):
            raise PermissionError(f"cannot make the log folder {str(folder)!r}: {str(existing)!r} is not writable")
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise OSError(f"cannot make the log folder {str(folder)!r}: {error.strerror or error}") from None
        for _ in range(100):
            path = next_run_dir(folder, env_id)
            try:
                path.mkdir()
            except FileExistsError:  # another process took this number: take the next
                continue
            return cls(path)
        raise FileExistsError(f"could not create a new run folder under {str(folder)!r}")

    # ----- paths
    @property
    def run_file(self) -> Path:
        """``run.yml``"""
        return self.path / RUN_FILE

    @property
    def hyperparams_file(self) -> Path:
        """``hyperparams.yml``"""
        return self.path / HYPERPARAMS_FILE

    @property
    def model_file(self) -> Path:
        """``model.zip``"""
        return self.path / MODEL_FILE

    @property
    def vecnormalize_file(self) -> Path:
        """``vecnormalize.pkl``"""
        return self.path / VECNORMALIZE_FILE

    @property
    def checkpoint_dir(self) -> Path:
        """``checkpoints/``"""
        return self.path / CHECKPOINT_DIR

    # ----- run.yml
    def read_info(self) -> dict[str, Any]:
        """
        :return: ``run.yml``, read safely
        :raises FileNotFoundError: when the folder has none (not a run folder)
        :raises ValueError: when it is not a mapping, not safe YAML (a Python tag), too large or nested too deeply
        """
        from sb3_ddpg_ext.config.yaml_io import MAX_FILE_BYTES, safe_load_yaml

        if not self.run_file.is_file():
            raise FileNotFoundError(f"{str(self.path)!r} is not a run folder: it has no {RUN_FILE}")
        if self.run_file.stat().st_size > MAX_FILE_BYTES:
            raise ValueError(f"{self.run_file} is larger than {MAX_FILE_BYTES} bytes")
        try:
            info = safe_load_yaml(self.run_file.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError) as error:
            raise ValueError(f"{self.run_file}: {error}") from None
        if not isinstance(info, dict):
            raise ValueError(f"{self.run_file} is not a mapping")
        return info

    def write_info(self, info: Mapping[str, Any]) -> None:
        """:param info: the whole of ``run.yml`` (written atomically)"""
        atomic_write_text(self.run_file, yaml.safe_dump(to_yaml_safe(dict(info)), sort_keys=False))

    def update_info(self, **changes: Any) -> dict[str, Any]:
        """
        Change some keys of ``run.yml``.

        :param changes: the keys and their new values
        :return: the new content
        """
        info = self.read_info() if self.run_file.is_file() else {}
        info.update(changes)
        self.write_info(info)
        return info

    def begin(self, config: Any, seed: int, **info: Any) -> None:
        """
        Begin a run of an entry: write ``hyperparams.yml`` (the resolved entry), then ``run.yml`` with
        ``status: running``, what the run is (env, algorithm, entry and its file, seed, budget), the command, the
        start time, the versions and ``info``.

        :param config: the checked entry (a :class:`~sb3_ddpg_ext.config.EntryConfig`)
        :param seed: the run's seed
        :param info: more to record, or values replacing the entry's (``n_timesteps``)
        """
        text = config.to_yaml()
        self.write_hyperparams(text)
        described = {
            "env_id": config.env_id,
            "algorithm": f"{config.algo_class.__module__}.{config.algo_class.__qualname__}",
            "hyperparams_file": config.file,
            "entry": config.entry,
            "hyperparams_sha256": hyperparams_digest(text),  # a resume refuses a changed hyperparams.yml
            "seed": seed,
            "n_timesteps": config.n_timesteps,
        }
        self.write_info(
            {
                "status": "running",
                **described,
                **info,
                "command": " ".join(sys.argv),
                "started": _now(),
                "versions": versions(),
            }
        )

    def complete(self, **results: Any) -> None:
        """:param results: the run's results (written under ``results``), with ``status: completed``"""
        self.update_info(status="completed", finished=_now(), results=results)

    def fail(self, error: BaseException | str) -> None:
        """:param error: why the run failed (written under ``error``), with ``status: failed``"""
        message = error if isinstance(error, str) else f"{type(error).__name__}: {error}"
        self.update_info(status="failed", finished=_now(), error=message)

    @property
    def status(self) -> str | None:
        """``running``, ``completed``, ``failed``, or None without ``run.yml``."""
        try:
            return self.read_info().get("status")
        except (FileNotFoundError, ValueError):
            return None

    # ----- hyperparams.yml
    def write_hyperparams(self, text: str) -> None:
        """:param text: the resolved entry in the Zoo's format (:meth:`EntryConfig.to_yaml`)"""
        atomic_write_text(self.hyperparams_file, text)
