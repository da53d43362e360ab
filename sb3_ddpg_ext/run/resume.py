"""
A resume, planned once: :func:`plan_resume` reads the run folder and returns a :class:`ResumePlan` (the run's entry,
its settings read back from ``run.yml``, the checkpoint and its model, read once, weights-only or unpickled as decided
here, and why the resumed run would not be exact), which :func:`sb3_ddpg_ext.run.training.train_and_save` consumes;
``train --resume`` prints it. Everything is checked before the run folder changes: ``run.yml``'s values by the
command line's own rules, the options given beside ``--resume`` (one that differs from the run's is refused), which
checkpoint it continues from, that every path it follows or file it reads (``run.yml``, ``hyperparams.yml``, the logs it
keeps, the checkpoint's files) stays inside the run folder and is no symbolic link, that the checkpoint is complete
(:func:`sb3_ddpg_ext.persistence.checkpoint.check_checkpoint`, the one rule), that the model would be read without
unpickling (else ``--unsafe-pickle``) and can be rebuilt, and that ``hyperparams.yml`` is the one the run started
with. Each refusal is one line (:class:`ResumeError` or :class:`HyperparamsError`, exit status 2 through the command)
and leaves the folder as it was.

**Which checkpoint.** ``checkpoints/latest`` names the newest complete one (``step_<n>``, written last, atomically).
A pointer naming anything else (a path, another run's folder, a checkpoint that is not there or is incomplete), a
checkpoint folder without a pointer, or a ``run.yml`` recording a checkpoint that is gone is refused, naming the
newest complete checkpoint found: resuming from it would retrain steps the run already made, so it is the user's
call (point ``latest`` at it). A run that never wrote a checkpoint starts again from step 0, and says so.
"""

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sb3_ddpg_ext.common.errors import HyperparamsError
from sb3_ddpg_ext.common.validation import check_bool, check_int, check_seed
from sb3_ddpg_ext.config import EntryConfig
from sb3_ddpg_ext.ddpg import DDPG
from sb3_ddpg_ext.persistence.checkpoint import (
    CHECKPOINT_FILES,
    LATEST,
    check_checkpoint,
    checkpoint_step,
    complete_checkpoints,
    load_checkpoint_model,
)
from sb3_ddpg_ext.persistence.manifest import has_manifest
from sb3_ddpg_ext.presets import PRESETS
from sb3_ddpg_ext.run.build import resolve_config
from sb3_ddpg_ext.run.folder import RunFolder, hyperparams_digest

__all__ = [
    "CHECKPOINT_FILES",
    "RUN_OPTIONS",
    "ResumeError",
    "ResumePlan",
    "ResumePoint",
    "check_hyperparams_unchanged",
    "find_resume_point",
    "hyperparams_digest",
    "plan_resume",
]

#: The options that define a run: (option, ``run.yml``'s key, the value recorded for a run started without it).
#: ``--hyperparams`` and ``--checkpoint-without-buffer`` are refused beside ``--resume`` too (see :func:`plan_resume`)
RUN_OPTIONS = (
    ("--env", "env_id", None),
    ("--seed", "seed", 0),
    ("--n-timesteps", "n_timesteps", None),
    ("--preset", "preset", None),
    ("--eval-freq", "eval_freq", -1),
    ("--n-eval-episodes", "n_eval_episodes", 10),
    ("--save-freq", "save_freq", 0),
)
#: ``run.yml``'s settings of a run, each checked by the command line's own rule
_SETTINGS = {
    "seed": lambda value: check_seed("seed", value, allow_none=False),
    "eval_freq": lambda value: check_int("eval_freq", value),
    "n_eval_episodes": lambda value: check_int("n_eval_episodes", value, minimum=1),
    "save_freq": lambda value: check_int("save_freq", value, minimum=0),
    "checkpoint_replay_buffer": lambda value: check_bool("checkpoint_replay_buffer", value),
}


class ResumeError(HyperparamsError):
    """A run folder that cannot be resumed as it is (one line; nothing was changed)."""


@dataclass
class ResumePoint:
    """
    Where a resume starts.

    :param checkpoint: the checkpoint's folder (None: the run wrote none and starts again from step 0)
    :param state: its ``state.json``
    :param not_exact: why the resumed run is not the same as an uninterrupted one (empty: exact)
    :param weights_only: its ``model.zip`` is read weights-only (our DDPG, with a manifest); False: it is unpickled
        (allowed by ``unsafe_pickle``)
    """

    checkpoint: Path | None
    state: dict[str, Any] = field(default_factory=dict)
    not_exact: list[str] = field(default_factory=list)
    weights_only: bool = True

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


def _check_run_files(folder: RunFolder) -> None:
    """Every file of the run folder that a resume reads (``run.yml``, ``hyperparams.yml``, the logs it keeps) is in
    it: no symbolic link, checked before any is read (a Monitor file that is a link would also be appended to)."""
    root = folder.path.resolve()
    logs = [folder.path / "progress.csv", folder.path / "evaluations.npz", *sorted(folder.path.glob("*.monitor.csv"))]
    for path in (folder.run_file, folder.hyperparams_file, *logs):
        if path.exists() or path.is_symlink():
            _inside(path, root, "the run's file")


def _hint(complete: list[Path]) -> str:
    if not complete:
        return "no complete checkpoint is left: train a new run"
    return (
        f"the newest complete checkpoint is {complete[0].name}: write '{complete[0].name}' into checkpoints/{LATEST} "
        "to resume from there (the steps after it are trained again)"
    )


def _check_files(checkpoint: Path, root: Path) -> dict[str, Any]:
    """The checkpoint's files inside the run (no links, checked before any is read), and complete (the one rule);
    :return: its ``state.json``"""
    for name in (*CHECKPOINT_FILES, "replay_buffer.pkl"):
        path = checkpoint / name
        if path.exists() or path.is_symlink():
            _inside(path, root, "the checkpoint's file")
    try:
        return check_checkpoint(checkpoint)
    except ValueError as error:
        raise ResumeError(f"the checkpoint cannot be read: {error}", file=checkpoint) from None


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
    complete = complete_checkpoints(directory)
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
    if checkpoint_step(name) is None:
        raise ResumeError(
            f"checkpoints/{LATEST} names {name[:200]!r}, not a checkpoint of this run (step_<n>): {_hint(complete)}",
            file=folder.path,
        )
    checkpoint = directory / name
    _inside(checkpoint, root, "the checkpoint")
    if not (checkpoint / "state.json").is_file() and not (checkpoint / "state.json").is_symlink():
        raise ResumeError(
            f"checkpoints/{LATEST} names {name}, which is missing or incomplete: {_hint(complete)}", file=folder.path
        )
    state = _check_files(checkpoint, root)
    # The one decision: weights-only (our DDPG with a manifest), else unpickled, which only unsafe_pickle allows
    reads_weights_only = weights_only and has_manifest(checkpoint / "model.zip")
    if not reads_weights_only and not unsafe_pickle:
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
    return ResumePoint(checkpoint, state, not_exact, reads_weights_only)


@dataclass(frozen=True)
class ResumePlan:
    """
    A resume, checked and decided once (:func:`plan_resume`); :func:`sb3_ddpg_ext.run.training.train_and_save`
    consumes it (one run: the run trains its ``model``).

    :param folder: the run folder
    :param info: its ``run.yml``, as read
    :param config: the run's own entry (its ``hyperparams.yml``, by the safe reader)
    :param settings: the run's settings read back from ``run.yml`` and checked (``seed``, ``eval_freq``,
        ``n_eval_episodes``, ``save_freq``, ``checkpoint_replay_buffer``: those it records)
    :param point: the checkpoint it continues from (its folder, ``state.json``, how its model is read, why not exact)
    :param model: the checkpoint's model, read once (no env yet), or None when the run wrote no checkpoint
    """

    folder: RunFolder
    info: dict[str, Any]
    config: EntryConfig
    settings: dict[str, Any]
    point: ResumePoint
    model: Any = None

    @property
    def checkpoint(self) -> Path | None:
        """The checkpoint's folder (None: the run starts again from step 0)."""
        return self.point.checkpoint

    @property
    def step(self) -> int:
        """The step it continues from."""
        return self.point.step

    @property
    def weights_only(self) -> bool:
        """The checkpoint's model was read weights-only (False: unpickled, allowed by ``unsafe_pickle``)."""
        return self.point.weights_only

    @property
    def not_exact(self) -> list[str]:
        """Why the resumed run would not be the same as an uninterrupted one (empty: exact)."""
        return self.point.not_exact

    def describe(self) -> list[str]:
        """:return: what the resume does, in lines to print (where from, the run, why it is not exact)"""
        where = (
            f"from {self.checkpoint.relative_to(self.folder.path)} (step {self.step})"
            if self.checkpoint is not None
            else "from step 0 (the run wrote no checkpoint)"
        )
        how = "" if self.checkpoint is None or self.weights_only else ", its model.zip unpickled (--unsafe-pickle)"
        lines = [
            f"Resuming {self.folder.path} {where}: {self.config.algo_class.__name__} on {self.config.env_id}, "
            f"{self.config.n_timesteps} steps{how}"
        ]
        if self.not_exact:
            lines.append(f"note: the resumed run is not exact ({'; '.join(self.not_exact)}); run.yml records it")
        return lines


def _read_settings(folder: RunFolder, info: dict[str, Any]) -> dict[str, Any]:
    settings: dict[str, Any] = {}
    for key, check in _SETTINGS.items():
        if key in info:
            try:
                settings[key] = check(info[key])
            except (TypeError, ValueError) as error:
                raise HyperparamsError(str(error), file=folder.run_file, key=key) from None
    return settings


def _refuse_changed_options(given: Mapping[str, Any], info: dict[str, Any], folder: RunFolder) -> None:
    """A resume continues a run as it started: an option that defines the run and differs from ``run.yml`` (or
    ``--hyperparams``, the run's entry being its own ``hyperparams.yml``) is refused, never silently ignored."""
    if given.get("--hyperparams") is not None:
        raise HyperparamsError(
            f"--hyperparams cannot be given with --resume: the run's entry is {folder.hyperparams_file}",
            file="command line",
        )
    for option, key, default in RUN_OPTIONS:
        value = given.get(option)
        if value is not None and value != info.get(key, default):
            raise HyperparamsError(
                f"{option} {value} differs from the run's {key} {info.get(key, default)!r} ({folder.run_file}): "
                f"--resume continues the run as it started; leave {option} out",
                file="command line",
            )
    if given.get("--checkpoint-without-buffer") and info.get("checkpoint_replay_buffer", True):
        raise HyperparamsError(
            f"--checkpoint-without-buffer differs from the run's checkpoint_replay_buffer true ({folder.run_file}): "
            "leave it out with --resume",
            file="command line",
        )


def plan_resume(
    run_dir: "str | os.PathLike[str] | RunFolder",
    given: Mapping[str, Any] | None = None,
    unsafe_pickle: bool = False,
    device: str = "auto",
) -> ResumePlan:
    """
    Plan the resume of a run folder: every check of the module's documentation, the checkpoint's model read once.
    Nothing in the folder changes.

    :param run_dir: the run folder
    :param given: the options given beside ``--resume``, by their names (``{"--seed": 5}``; None or False: not
        given): those of :data:`RUN_OPTIONS` must be the run's, ``--hyperparams`` and ``--checkpoint-without-buffer``
        must be absent
    :param unsafe_pickle: allow a checkpoint whose ``model.zip`` would be unpickled (no manifest, SB3's algorithms)
    :param device: where the checkpoint's model goes
    :return: the plan
    :raises HyperparamsError: (:class:`ResumeError` among them) for anything that cannot be resumed as it is
    """
    folder = run_dir if isinstance(run_dir, RunFolder) else RunFolder(run_dir)
    if not folder.path.is_dir():
        raise HyperparamsError("no such run folder", file=str(folder.path))
    _check_run_files(folder)
    try:
        info = folder.read_info()
    except (FileNotFoundError, ValueError) as error:
        raise HyperparamsError(str(error), file=str(folder.path)) from None
    if info.get("status") == "completed":
        raise HyperparamsError("this run is already completed: nothing to resume", file=str(folder.path))
    preset = info.get("preset")
    algo = PRESETS[preset].algo if isinstance(preset, str) and preset in PRESETS else "ddpg_ext"
    if not isinstance(info.get("env_id"), str):
        raise HyperparamsError(f"env_id must be an env id, got {info.get('env_id')!r}", file=folder.run_file)
    # The run's own resolved entry, read by the same safe reader as any file
    config = resolve_config(info["env_id"], folder.hyperparams_file, algo=algo)
    settings = _read_settings(folder, info)
    _refuse_changed_options(given or {}, info, folder)
    check_hyperparams_unchanged(folder, info)
    ours = issubclass(config.algo_class, DDPG)
    point = find_resume_point(folder, info, weights_only=ours, unsafe_pickle=unsafe_pickle)
    model = None
    if point.checkpoint is not None:
        # The one read of the model, here, before the folder changes: a model file that cannot be rebuilt (or asks
        # for more than it holds) is refused with nothing changed. Weights-only as decided above; unpickled only
        # where find_resume_point allowed it (SB3's algorithms have no other load)
        load_kwargs: dict[str, Any] = {"weights_only": False} if ours and not point.weights_only else {}
        try:
            model = load_checkpoint_model(point.checkpoint, config.algo_class, device=device, **load_kwargs)
        except (OSError, ValueError) as error:
            raise ResumeError(f"the latest checkpoint cannot be read: {error}", file=point.checkpoint) from None
    return ResumePlan(folder, info, config, settings, point, model)
