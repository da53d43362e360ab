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

**One process at a time.** A run holds an exclusive lock on its folder for as long as it runs
(:meth:`RunFolder.lock`: ``fcntl.flock`` on ``.lock``, which says the holder's pid and is removed when the run ends);
a second ``train --resume`` of the same folder (or a second run into a shared folder) is refused, one line, before it
reads or writes anything. A killed run's lock dies with its process. Where ``fcntl`` is missing (Windows), nothing
is locked.
"""

import contextlib
import datetime
import glob
import hashlib
import os
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import yaml

from sb3_ddpg_ext.common.errors import HyperparamsError
from sb3_ddpg_ext.common.files import atomic_write_text, to_yaml_safe, versions

try:
    import fcntl
except ImportError:  # Windows: no flock (run folders are not locked there)
    fcntl = None  # type: ignore[assignment]

__all__ = [
    "LOCK_FILE",
    "RUN_FILE",
    "RunFolder",
    "RunFolderError",
    "hyperparams_digest",
    "next_run_dir",
]

RUN_FILE = "run.yml"
HYPERPARAMS_FILE = "hyperparams.yml"
MODEL_FILE = "model.zip"
VECNORMALIZE_FILE = "vecnormalize.pkl"
CHECKPOINT_DIR = "checkpoints"
LOCK_FILE = ".lock"
#: the run folders this process holds locked (resolved path -> depth): ``flock`` locks of two opens of one file in one
#: process exclude each other, so a nested :meth:`RunFolder.lock` (the command's, then ``train_and_save``'s) counts
_HELD: dict[Path, int] = {}


class RunFolderError(HyperparamsError):
    """A run folder that cannot be used now: in use by another process, or not writable (one line, nothing changed)."""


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

    # ----- one process at a time
    def check_writable(self) -> None:
        """
        :raises RunFolderError: when the folder (or its ``checkpoints/``) cannot be written, before a run changes
            anything in it (a read-only mount or folder would fail the run half-way, ``run.yml`` left ``running``)
        """
        for path in (self.path, self.checkpoint_dir):
            # os.access says EROFS (a read-only mount) even to root, and the permission bits to everyone else
            if path.is_dir() and not os.access(path, os.W_OK | os.X_OK):
                raise RunFolderError(f"{path} is not writable: the run cannot record anything there", file=self.path)

    @contextlib.contextmanager
    def lock(self) -> Iterator[None]:
        """
        Hold the folder for this process (see the module's documentation), checking first that it can be written.

        :raises RunFolderError: when another process holds it (its pid named), or the folder cannot be written
        :raises HyperparamsError: when there is no such folder
        """
        if not self.path.is_dir():
            raise HyperparamsError("no such run folder", file=str(self.path))
        key = self.path.resolve()
        if key in _HELD:  # already held by this process (a nested call)
            _HELD[key] += 1
            try:
                yield
            finally:
                _HELD[key] -= 1
            return
        self.check_writable()
        if fcntl is None:
            yield
            return
        path = self.path / LOCK_FILE
        while True:
            try:  # no link followed: a .lock that is a symbolic link is refused (ELOOP)
                fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
            except OSError as error:
                raise RunFolderError(
                    f"cannot lock the run folder ({error.strerror or error})", file=self.path
                ) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                pid = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
                os.close(fd)
                raise RunFolderError(
                    f"the run folder is in use by another process (pid {pid if pid.isdigit() else 'unknown'}): wait "
                    "for it to end, or resume after it",
                    file=self.path,
                ) from None
            # The previous holder removes the file as it ends: the lock counts only on the file that is still there
            try:
                current = os.stat(path, follow_symlinks=False)
                opened = os.fstat(fd)
                if (current.st_dev, current.st_ino) == (opened.st_dev, opened.st_ino):
                    break
            except FileNotFoundError:
                pass
            os.close(fd)
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
            _HELD[key] = 1
            yield
        finally:
            _HELD.pop(key, None)
            with contextlib.suppress(OSError):
                os.unlink(path)  # while still held (see the check above)
            os.close(fd)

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
