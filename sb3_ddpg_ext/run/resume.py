"""
What ``train --resume`` checks before it touches the run folder: which checkpoint it continues from, that every path
it follows stays inside the run folder, that the checkpoint is whole, that the model would be read without unpickling
(else ``--unsafe-pickle``), and that ``hyperparams.yml`` is the one the run started with. Each refusal is one line
(:class:`ResumeError`, exit status 2 through the command) and leaves the folder as it was.

**Which checkpoint.** ``checkpoints/latest`` names the newest complete one (``step_<n>``, written last, atomically).
A pointer naming anything else (a path, another run's folder, a checkpoint that is not there or is incomplete), a
checkpoint folder without a pointer, or a ``run.yml`` recording a checkpoint that is gone is refused, naming the
newest complete checkpoint found: resuming from it would retrain steps the run already made, so it is the user's
call (point ``latest`` at it). A run that never wrote a checkpoint starts again from step 0, and says so.
"""

import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sb3_ddpg_ext.common.errors import HyperparamsError
from sb3_ddpg_ext.persistence.checkpoint import LATEST, read_state
from sb3_ddpg_ext.persistence.manifest import has_manifest
from sb3_ddpg_ext.run.folder import RunFolder, hyperparams_digest

__all__ = ["ResumeError", "ResumePoint", "check_hyperparams_unchanged", "find_resume_point", "hyperparams_digest"]

_STEP = re.compile(r"step_(\d{1,18})")
#: The files of a checkpoint (``replay_buffer.pkl`` only when ``state.json`` says it holds one).
CHECKPOINT_FILES = ("model.zip", "envs.pkl", "rng.pt", "state.json")


class ResumeError(HyperparamsError):
    """A run folder that cannot be resumed as it is (one line; nothing was changed)."""


@dataclass
class ResumePoint:
    """
    Where a resume starts.

    :param checkpoint: the checkpoint's folder (None: the run wrote none and starts again from step 0)
    :param state: its ``state.json``
    :param not_exact: why the resumed run is not the same as an uninterrupted one (empty: exact)
    """

    checkpoint: Path | None
    state: dict[str, Any] = field(default_factory=dict)
    not_exact: list[str] = field(default_factory=list)

    @property
    def step(self) -> int:
        """The step it starts from."""
        return int(self.state.get("num_timesteps", 0))


def check_hyperparams_unchanged(folder: RunFolder, info: dict[str, Any]) -> None:
    """
    :raises ResumeError: when ``hyperparams.yml`` differs from the one the run started with (``run.yml``'s
        ``hyperparams_sha256``; run folders made before it was recorded are not checked)
    """
    recorded = info.get("hyperparams_sha256")
    if recorded is None:
        return
    try:
        text = folder.hyperparams_file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ResumeError(f"cannot read the run's entry: {error}", file=folder.hyperparams_file) from None
    if hyperparams_digest(text) != recorded:
        raise ResumeError(
            "changed since the run started (its SHA-256 is not run.yml's hyperparams_sha256): the resumed run would "
            "not be the same run; restore the file, or train a new run with --hyperparams",
            file=folder.hyperparams_file,
        )


def _inside(path: Path, root: Path, what: str) -> Path:
    """:return: ``path`` resolved; :raises ResumeError: for a symbolic link, or a path resolving outside ``root``"""
    if path.is_symlink():
        raise ResumeError(f"{what} {path} is a symbolic link: refused (everything resumed must be in the run folder)")
    resolved = path.resolve()
    if not resolved.is_relative_to(root):
        raise ResumeError(f"{what} {path} resolves to {resolved}, outside the run folder {root}: refused")
    return resolved


def _complete(directory: Path) -> list[Path]:
    """The complete checkpoints of a folder (``step_<n>`` with ``state.json``, no links), newest first."""
    found = [
        path
        for path in directory.iterdir()
        if _STEP.fullmatch(path.name) and not path.is_symlink() and (path / "state.json").is_file()
    ]
    return sorted(found, key=lambda path: int(path.name.split("_")[1]), reverse=True)


def _hint(complete: list[Path]) -> str:
    if not complete:
        return "no complete checkpoint is left: train a new run"
    return (
        f"the newest complete checkpoint is {complete[0].name}: write '{complete[0].name}' into checkpoints/{LATEST} "
        "to resume from there (the steps after it are trained again)"
    )


def _read_state(checkpoint: Path) -> dict[str, Any]:
    """:func:`~sb3_ddpg_ext.persistence.checkpoint.read_state`, its refusal as a :class:`ResumeError`"""
    try:
        return read_state(checkpoint)
    except ValueError as error:
        raise ResumeError(f"the checkpoint cannot be read: {error}", file=checkpoint) from None


def _check_files(checkpoint: Path, root: Path, state: dict[str, Any]) -> None:
    names = [*CHECKPOINT_FILES, *(["replay_buffer.pkl"] if state["replay_buffer"] else [])]
    for name in names:
        path = checkpoint / name
        _inside(path, root, "the checkpoint's file")
        if not path.is_file() or path.stat().st_size == 0:
            raise ResumeError(f"the checkpoint cannot be read: {name} is missing or empty", file=checkpoint)
    try:
        with zipfile.ZipFile(checkpoint / "model.zip") as archive:
            broken = archive.testzip()
    except (OSError, zipfile.BadZipFile) as error:
        raise ResumeError(f"the checkpoint cannot be read: model.zip: {error}", file=checkpoint) from None
    if broken is not None:
        raise ResumeError(f"the checkpoint cannot be read: model.zip's {broken} is corrupt", file=checkpoint)


def find_resume_point(
    folder: RunFolder, info: dict[str, Any], weights_only: bool = True, unsafe_pickle: bool = False
) -> ResumePoint:
    """
    The checkpoint a resume continues from, checked (see the module's documentation).

    :param folder: the run folder
    :param info: its ``run.yml``
    :param weights_only: the run's algorithm loads weights-only from a manifest (our DDPG); False: its ``model.zip``
        can only be unpickled (SB3's TD3 or SAC)
    :param unsafe_pickle: allow a ``model.zip`` that would be unpickled
    :return: the resume point
    :raises ResumeError: for anything the module's documentation refuses
    """
    root = folder.path.resolve()
    directory = folder.checkpoint_dir
    recorded = info.get("last_checkpoint")
    if not directory.exists() and not directory.is_symlink():
        if recorded is not None:
            raise ResumeError(f"run.yml records the checkpoint {str(recorded)[:200]!r}, and checkpoints/ is gone")
        return ResumePoint(None)
    resolved = _inside(directory, root, "the checkpoint folder")
    if resolved != root / directory.name or not resolved.is_dir():
        raise ResumeError(f"the checkpoint folder {directory} is not a folder of the run: refused")
    complete = _complete(directory)
    pointer = directory / LATEST
    if not pointer.exists() and not pointer.is_symlink():
        if complete or recorded is not None:
            raise ResumeError(f"checkpoints/ has no {LATEST} pointer: {_hint(complete)}", file=folder.path)
        return ResumePoint(None)
    _inside(pointer, root, "the checkpoint pointer")
    try:
        name = pointer.read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError) as error:
        raise ResumeError(f"checkpoints/{LATEST} cannot be read: {error}", file=folder.path) from None
    if _STEP.fullmatch(name) is None:
        raise ResumeError(
            f"checkpoints/{LATEST} names {name[:200]!r}, not a checkpoint of this run (step_<n>): {_hint(complete)}",
            file=folder.path,
        )
    checkpoint = directory / name
    _inside(checkpoint, root, "the checkpoint")
    if checkpoint not in complete:
        raise ResumeError(
            f"checkpoints/{LATEST} names {name}, which is missing or incomplete: {_hint(complete)}", file=folder.path
        )
    state = _read_state(checkpoint)
    _check_files(checkpoint, root, state)
    if not (weights_only and has_manifest(checkpoint / "model.zip")) and not unsafe_pickle:
        why = "has no manifest" if weights_only else f"is {info.get('algorithm', 'an SB3 model')}'s, without a manifest"
        raise ResumeError(
            f"the checkpoint's model.zip {why}: resuming would unpickle it (which can run code); pass "
            "--unsafe-pickle to resume a run folder you trust",
            file=checkpoint,
        )
    not_exact = [str(reason) for reason in state.get("not_exact_because") or []]
    if not state["replay_buffer"] and not any("replay buffer" in reason for reason in not_exact):
        not_exact.append("the replay buffer was left out")
    if not state.get("exact", True) and not not_exact:
        not_exact.append("state.json says the checkpoint is not exact")
    return ResumePoint(checkpoint, state, not_exact)
