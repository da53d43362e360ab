"""
Checkpoints that resume exactly: a run killed at any point (SIGKILL included) and resumed from its last checkpoint
ends with bit-identical weights, on CPU, to the same run uninterrupted.

A checkpoint is a folder ``checkpoints/step_<n>/``, written under a temporary name and renamed when complete (a
rename is atomic), then named in ``checkpoints/latest`` (also written atomically). This module alone knows that
layout, and its one rule for a **complete** checkpoint (:func:`check_checkpoint`): a ``step_<n>`` folder (not a
link) whose ``state.json`` reads, whose files below (``replay_buffer.pkl`` when ``state.json`` says it holds one) are
all there and not empty, and whose ``model.zip`` is an intact zip. ``latest_checkpoint``, ``complete_checkpoints``,
``load_checkpoint`` and ``train --resume`` (:mod:`sb3_ddpg_ext.run.resume`) all go by it. It holds:

=======================  ==============================================================================
``model.zip``            the model as ``save`` writes it: weights, optimisers (Adam moments and step
                         counts), the action noise with its generator and its state, the exploration
                         controller (schedule, parameter noise), the step and episode counters, SB3's
                         last observation and episode buffers, the schedule's progress (from the counters)
``replay_buffer.pkl``    the replay buffer (SB3's ``save_replay_buffer``); left out with
                         ``include_replay_buffer=False``, which gives up exactness, and ``state.json`` says so
``envs.pkl``             the state of the training and evaluation envs: every wrapper's and the base env's
                         attributes (time-limit counters, Monitor's episode sums, the physics, each env's
                         generator), ``VecNormalize`` statistics, ``DummyVecEnv``'s buffers
``rng.pt``               the global generators: NumPy's, torch's, Python's, and the action space's
``state.json``           step count, what is exact, how many logger rows and Monitor episodes to keep
=======================  ==============================================================================

What cannot be resumed exactly is said, never silent: an env whose state cannot be captured (Box2D's
``LunarLander`` holds C++ objects; a ``SubprocVecEnv``) is reset on resume, and ``state.json`` and the resume's
messages say that the run is no longer exact. Resuming unpickles ``envs.pkl`` and ``replay_buffer.pkl``: resume
only your own runs. The model itself is read weights-only when it is a :class:`sb3_ddpg_ext.DDPG`
(:mod:`sb3_ddpg_ext.persistence.manifest`: nothing of ``model.zip`` is unpickled; one without a manifest is refused),
else (SB3's algorithms) with the algorithm's own ``load``.

The Python API::

    model.learn(total, callback=RunCheckpointCallback(save_freq=10_000, directory="ckpt"))   # killed somewhere
    model, restore, state = load_checkpoint("ckpt", DDPG, env)    # env built as before
    model.learn(total - model.num_timesteps, callback=[restore], reset_num_timesteps=False)  # the same run, to the end

(``continue_from_checkpoint``, 0.2.0's one call for those two lines, is deprecated.) A run folder resumes with
``sb3-ddpg-ext train --resume``, which plans the resume first (:mod:`sb3_ddpg_ext.run.resume`).
"""

import copy
import json
import os
import pickle
import random
import re
import shutil
import tempfile
import warnings
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper

from sb3_ddpg_ext.common import guard
from sb3_ddpg_ext.common.files import atomic_write_text
from sb3_ddpg_ext.common.validation import check_bool, check_int

__all__ = [
    "CHECKPOINT_FILES",
    "LATEST",
    "RestoreCallback",
    "RunCheckpointCallback",
    "attach_checkpoint",
    "capture_env_state",
    "check_checkpoint",
    "checkpoint_files",
    "checkpoint_step",
    "complete_checkpoints",
    "continue_from_checkpoint",
    "latest_checkpoint",
    "load_checkpoint",
    "load_checkpoint_model",
    "read_state",
    "restore_env_state",
    "save_checkpoint",
]

FORMAT = 1
#: The pointer file naming the newest complete checkpoint
LATEST = "latest"
#: The files of every checkpoint (``replay_buffer.pkl`` besides, when ``state.json`` says it holds one)
CHECKPOINT_FILES = ("model.zip", "envs.pkl", "rng.pt", "state.json")
_STEP = re.compile(r"step_(\d{1,18})")
# Attributes that are the next layer down, or hold open files: never part of an env's state
_SKIP = {"env", "venv", "envs", "results_writer", "mujoco_renderer", "viewer", "screen", "clock"}


class EnvStateError(RuntimeError):
    """An env's state cannot be captured or restored exactly."""


def _layer_state(obj: Any) -> dict[str, Any]:
    state = {key: value for key, value in vars(obj).items() if key not in _SKIP}
    try:
        pickle.dumps(state)
    except Exception as error:  # C++ objects (Box2D), locks...
        raise EnvStateError(f"{type(obj).__name__}'s state cannot be saved: {error}") from None
    return state


def _env_layers(env: Any) -> list[Any]:
    layers = [env]
    while hasattr(layers[-1], "env"):
        layers.append(layers[-1].env)
    return layers


def _vec_layers(venv: VecEnv) -> tuple[list[Any], DummyVecEnv]:
    layers: list[Any] = []
    while isinstance(venv, VecEnvWrapper):
        layers.append(venv)
        venv = venv.venv
    if not isinstance(venv, DummyVecEnv):
        raise EnvStateError(f"the state of a {type(venv).__name__} cannot be saved (DummyVecEnv only)")
    return layers, venv


def capture_env_state(venv: VecEnv) -> bytes:
    """
    :param venv: a vectorised env (``DummyVecEnv``, possibly wrapped in ``VecNormalize`` and friends)
    :return: its whole state, pickled
    :raises EnvStateError: for an env whose state cannot be captured
    """
    wrappers, dummy = _vec_layers(venv)
    state = {
        "wrappers": [_layer_state(layer) for layer in wrappers],
        "dummy": _layer_state(dummy),
        "envs": [[_layer_state(layer) for layer in _env_layers(env)] for env in dummy.envs],
    }
    return pickle.dumps(state)


def restore_env_state(venv: VecEnv, data: bytes) -> None:
    """
    Put a state from :func:`capture_env_state` back into an env built the same way.

    :param venv: the env
    :param data: the state
    :raises EnvStateError: when the env's layers do not match the saved ones
    """
    state = pickle.loads(data)
    wrappers, dummy = _vec_layers(venv)
    if len(wrappers) != len(state["wrappers"]) or len(dummy.envs) != len(state["envs"]):
        raise EnvStateError("the env is not built as the checkpoint's was (wrappers or number of envs differ)")
    for layer, saved in zip(wrappers, state["wrappers"]):
        vars(layer).update(saved)
    vars(dummy).update(state["dummy"])
    for env, saved_layers in zip(dummy.envs, state["envs"]):
        layers = _env_layers(env)
        if len(layers) != len(saved_layers):
            raise EnvStateError("the env's wrappers differ from the checkpoint's")
        for layer, saved in zip(layers, saved_layers):
            vars(layer).update(saved)


def _rng_state(model: BaseAlgorithm) -> dict[str, Any]:
    return {
        "numpy": np.random.get_state(),
        "torch": th.get_rng_state(),
        "python": random.getstate(),
        "action_space": model.action_space.np_random.bit_generator.state,
    }


def _set_rng_state(model: BaseAlgorithm, state: dict[str, Any]) -> None:
    np.random.set_state(state["numpy"])
    th.set_rng_state(state["torch"])
    random.setstate(state["python"])
    model.action_space.np_random.bit_generator.state = state["action_space"]


def checkpoint_step(name: str) -> int | None:
    """:return: the step of a checkpoint's folder name (``step_<n>``), None for any other name"""
    match = _STEP.fullmatch(name)
    return None if match is None else int(match.group(1))


def checkpoint_files(state: dict[str, Any]) -> list[str]:
    """:return: the files a checkpoint with this ``state.json`` holds"""
    return [*CHECKPOINT_FILES, *(["replay_buffer.pkl"] if state["replay_buffer"] else [])]


def check_checkpoint(path: "str | os.PathLike[str]") -> dict[str, Any]:
    """
    The one rule of a complete checkpoint (see the module's documentation).

    :param path: a checkpoint's folder
    :return: its ``state.json``, read strictly (:func:`read_state`)
    :raises ValueError: naming what is missing, empty or unreadable
    """
    path = Path(path)
    if checkpoint_step(path.name) is None or path.is_symlink() or not path.is_dir():
        raise ValueError(f"{path.name} is not a checkpoint folder (step_<n>)")
    state = read_state(path)
    for name in checkpoint_files(state):
        file = path / name
        if not file.is_file() or file.stat().st_size == 0:
            raise ValueError(f"{name} is missing or empty")
    try:
        with zipfile.ZipFile(path / "model.zip") as archive:
            broken = archive.testzip()
    except (OSError, zipfile.BadZipFile) as error:
        raise ValueError(f"model.zip: {error}") from None
    if broken is not None:
        raise ValueError(f"model.zip's {broken} is corrupt")
    return state


def _is_complete(path: Path) -> bool:
    try:
        check_checkpoint(path)
    except ValueError:
        return False
    return True


def complete_checkpoints(directory: "str | os.PathLike[str]") -> list[Path]:
    """
    :param directory: a checkpoint folder (``RUN/checkpoints``)
    :return: its complete checkpoints (:func:`check_checkpoint`), newest first
    """
    found = [path for path in Path(directory).iterdir() if checkpoint_step(path.name) is not None]
    return sorted(
        (path for path in found if _is_complete(path)), key=lambda path: checkpoint_step(path.name) or 0, reverse=True
    )


def latest_checkpoint(directory: "str | os.PathLike[str]") -> Path | None:
    """
    :param directory: a checkpoint folder (``RUN/checkpoints``)
    :return: the checkpoint its ``latest`` pointer names, when that is a complete one (:func:`check_checkpoint`),
        else None
    """
    pointer = Path(directory) / LATEST
    try:
        name = pointer.read_text(encoding="utf-8").strip() if pointer.is_file() else ""
    except (OSError, UnicodeDecodeError):
        return None
    if checkpoint_step(name) is None:
        return None
    path = Path(directory) / name
    return path if _is_complete(path) else None


def read_state(path: "str | os.PathLike[str]") -> dict[str, Any]:
    """
    Read a checkpoint's ``state.json`` strictly: the one reader of it (resume's checks and the run's logs use it).

    :param path: a checkpoint's folder
    :return: its ``state.json`` (step, what is exact)
    :raises ValueError: for a file that cannot be read, of another format, or whose ``num_timesteps``,
        ``replay_buffer`` or ``exact`` is not what :func:`save_checkpoint` writes (the message names which)
    """
    try:
        state = json.loads((Path(path) / "state.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise ValueError(f"state.json: {error}") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        found = state.get("format") if isinstance(state, dict) else state
        raise ValueError(f"unknown format {str(found)[:40]!r}")
    try:
        check_int("num_timesteps", state.get("num_timesteps"), minimum=0)
        check_bool("replay_buffer", state.get("replay_buffer"))
        check_bool("exact", state.get("exact", True))
    except (TypeError, ValueError) as error:
        raise ValueError(f"state.json: {error}") from None
    return state


def save_checkpoint(
    model: BaseAlgorithm,
    directory: "str | os.PathLike[str]",
    include_replay_buffer: bool = True,
    eval_env: VecEnv | None = None,
    extra: dict[str, Any] | None = None,
    keep: int = 2,
) -> Path:
    """
    Write a checkpoint of ``model`` (and of its envs) under ``directory``, atomically.

    :param model: the model, in training
    :param directory: where checkpoints go (``RUN/checkpoints``)
    :param include_replay_buffer: save the replay buffer (False: smaller, but the resumed run is not exact)
    :param eval_env: the evaluation env, whose state is saved too
    :param extra: more to record in ``state.json`` (JSON values)
    :param keep: how many checkpoints to keep (the oldest are deleted)
    :return: the checkpoint's folder
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    name = f"step_{model.num_timesteps}"
    final = directory / name
    tmp = Path(tempfile.mkdtemp(prefix=f".{name}.", dir=directory))
    try:
        model.save(tmp / "model.zip")
        exact, reasons = include_replay_buffer, [] if include_replay_buffer else ["the replay buffer was left out"]
        if include_replay_buffer:
            model.save_replay_buffer(tmp / "replay_buffer.pkl")  # type: ignore[attr-defined]
        envs: dict[str, bytes | None] = {"train": None, "eval": None}
        for key, env in (("train", model.get_env()), ("eval", eval_env)):
            if env is None:
                continue
            try:
                envs[key] = capture_env_state(env)
            except EnvStateError as error:
                exact = False
                reasons.append(f"the {key} env is reset on resume: {error}")
        with open(tmp / "envs.pkl", "wb") as file:
            pickle.dump(envs, file)
        th.save(_rng_state(model), tmp / "rng.pt")
        state = {
            "format": FORMAT,
            "num_timesteps": int(model.num_timesteps),
            "n_updates": int(getattr(model, "_n_updates", 0)),
            "replay_buffer": include_replay_buffer,
            "exact": exact,
            "not_exact_because": reasons,
            **(extra or {}),
        }
        (tmp / "state.json").write_text(json.dumps(state, indent=2))
        for file_path in tmp.iterdir():  # on disk before the rename makes the checkpoint visible
            with open(file_path, "rb") as handle:
                os.fsync(handle.fileno())
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    atomic_write_text(directory / LATEST, name + "\n")
    older = sorted(
        (
            path
            for path in directory.iterdir()
            if checkpoint_step(path.name) is not None and path.is_dir() and path != final
        ),
        key=lambda path: checkpoint_step(path.name) or 0,
    )
    for path in older[: max(0, len(older) - (keep - 1))]:
        shutil.rmtree(path, ignore_errors=True)
    return final


class RestoreCallback(BaseCallback):
    """
    Puts back, when ``learn`` starts, what SB3's ``learn`` resets and ``load`` re-seeds: the global and action-space
    generators and the action noise's state (``learn`` resets the noise; ``load`` seeds every generator again).

    :param rng: the generators' states (``rng.pt``)
    :param noise_state: the action noise's ``__dict__`` as saved
    """

    def __init__(self, rng: dict[str, Any], noise_state: dict[str, Any] | None):
        super().__init__()
        self.rng = rng
        self.noise_state = noise_state

    def _on_training_start(self) -> None:
        _set_rng_state(self.model, self.rng)
        if self.noise_state is not None and self.model.action_noise is not None:
            vars(self.model.action_noise).update(self.noise_state)

    def _on_step(self) -> bool:
        return True


def load_checkpoint_model(
    path: "str | os.PathLike[str]", algo_class: type[BaseAlgorithm], **load_kwargs: Any
) -> BaseAlgorithm:
    """
    Read a checkpoint's model alone, without its envs (:func:`attach_checkpoint` gives it them): a resume reads it
    once, before anything in the run folder changes.

    The model is read weights-only for our DDPG (``DDPG.load``'s default; a zip without a manifest is refused with
    ``NoManifestError``, and ``weights_only=False`` in ``load_kwargs`` unpickles it): its manifest carries all that
    exact resume needs from it (counters, progress, last observation, episode starts, noise and its generator).
    SB3's algorithms (TD3...) have only SB3's load, which unpickles.

    :param path: a checkpoint's folder
    :param algo_class: the algorithm (``sb3_ddpg_ext.DDPG``, SB3's ``TD3``...)
    :param load_kwargs: more arguments of ``algo_class.load`` (``device``, ``weights_only``)
    :return: the model, with no env
    """
    return algo_class.load(Path(path) / "model.zip", **load_kwargs)


def attach_checkpoint(
    model: BaseAlgorithm,
    path: "str | os.PathLike[str]",
    env: VecEnv,
    eval_env: VecEnv | None = None,
    state: dict[str, Any] | None = None,
) -> RestoreCallback:
    """
    Put the rest of a checkpoint in place around its model (from :func:`load_checkpoint_model`): the envs' state, the
    env itself (``set_env``, keeping the saved last observation), the replay buffer.

    :param model: the checkpoint's model
    :param path: the checkpoint's folder
    :param env: the training env, built as the run's (its state is replaced by the checkpoint's)
    :param eval_env: the evaluation env, likewise
    :param state: the checkpoint's ``state.json`` as :func:`check_checkpoint` returned it (None: checked here)
    :return: the callback to pass to ``learn`` (first) so that it restores the generators
    """
    path = Path(path)
    if state is None:
        state = check_checkpoint(path)
    # The pickles beside the model (envs.pkl, replay_buffer.pkl) are unpickled: resuming trusts the run folder
    with open(path / "envs.pkl", "rb") as file:
        envs = pickle.load(file)
    if envs["train"] is not None:
        restore_env_state(env, envs["train"])
    if eval_env is not None and envs.get("eval") is not None:
        restore_env_state(eval_env, envs["eval"])
    # force_reset=False: keep the saved last observation, the envs are where the checkpoint left them. set_env (not
    # load(env=...)) leaves the restored envs' pending seeds alone
    model.set_env(env, force_reset=envs["train"] is None)
    if state["replay_buffer"]:
        model.load_replay_buffer(path / "replay_buffer.pkl")  # type: ignore[attr-defined]
    rng = th.load(path / "rng.pt", weights_only=False)  # NumPy's state is a tuple with an array: our own file
    noise_state = None
    if model.action_noise is not None:
        # A copy: learn's reset of the noise writes into the noise's own state arrays
        noise_state = copy.deepcopy(vars(model.action_noise))
    return RestoreCallback(rng, noise_state)


def load_checkpoint(
    path: "str | os.PathLike[str]",
    algo_class: type[BaseAlgorithm],
    env: VecEnv,
    eval_env: VecEnv | None = None,
    **load_kwargs: Any,
) -> tuple[BaseAlgorithm, RestoreCallback, dict[str, Any]]:
    """
    Load a checkpoint into envs built as the checkpointed run's were: :func:`load_checkpoint_model`, then
    :func:`attach_checkpoint`.

    :param path: the checkpoint folder, or a checkpoint directory (its latest checkpoint is taken)
    :param algo_class: the algorithm (``sb3_ddpg_ext.DDPG``, SB3's ``TD3``...)
    :param env: the training env, built as the run's (its state is replaced by the checkpoint's)
    :param eval_env: the evaluation env, likewise
    :param load_kwargs: more arguments of ``algo_class.load`` (``device``)
    :return: the model, the callback to pass to ``learn`` (first) so that it restores the generators, and the
        checkpoint's ``state.json``
    :raises FileNotFoundError: when ``path`` is neither a checkpoint nor a folder whose ``latest`` is a complete one
    :raises ValueError: for an incomplete checkpoint (:func:`check_checkpoint`)
    """
    path = Path(path)
    if checkpoint_step(path.name) is None:
        found = latest_checkpoint(path)
        if found is None:
            raise FileNotFoundError(f"no complete checkpoint in {str(path)!r}")
        path = found
    state = check_checkpoint(path)
    model = load_checkpoint_model(path, algo_class, **load_kwargs)
    return model, attach_checkpoint(model, path, env, eval_env=eval_env, state=state), state


class RunCheckpointCallback(BaseCallback):
    """
    Writes a checkpoint (:func:`save_checkpoint`) every ``save_freq`` env steps, at the start of a rollout: between
    two updates, where the run can be resumed exactly. Unlike SB3's ``CheckpointCallback`` (a model zip every N
    calls), a checkpoint holds everything an exact resume needs (model, replay buffer, generators, envs' state).

    :param save_freq: env steps between checkpoints (counted over all envs)
    :param directory: where checkpoints go
    :param include_replay_buffer: see :func:`save_checkpoint`
    :param eval_env: the evaluation env, whose state is saved too
    :param on_save: called with the checkpoint's folder after each save
    """

    def __init__(
        self,
        save_freq: int,
        directory: "str | os.PathLike[str]",
        include_replay_buffer: bool = True,
        eval_env: VecEnv | None = None,
        on_save: Callable[[Path], None] | None = None,
    ):
        super().__init__()
        if save_freq < 1:
            raise ValueError(f"save_freq must be at least 1, got {save_freq}")
        self.save_freq = save_freq
        self.directory = Path(directory)
        self.include_replay_buffer = include_replay_buffer
        self.eval_env = eval_env
        self.on_save = on_save
        self._last_saved: int | None = None

    def _on_training_start(self) -> None:
        self._last_saved = self.model.num_timesteps

    def _on_rollout_start(self) -> None:
        assert self._last_saved is not None
        if self.model.num_timesteps - self._last_saved >= self.save_freq:
            # Never a checkpoint with a NaN in it: the last checkpoint of a diverged run is a finite one
            guard.check_weights(self.model.policy, int(getattr(self.model, "_n_updates", 0)), self.model.num_timesteps)
            path = save_checkpoint(self.model, self.directory, self.include_replay_buffer, self.eval_env)
            self._last_saved = self.model.num_timesteps
            if self.on_save is not None:
                self.on_save(path)

    def _on_step(self) -> bool:
        return True


def continue_from_checkpoint(
    path: "str | os.PathLike[str]",
    algo_class: type[BaseAlgorithm],
    env: VecEnv,
    total_timesteps: int,
    callback: list[BaseCallback] | None = None,
    eval_env: VecEnv | None = None,
    load_kwargs: dict[str, Any] | None = None,
    **learn_kwargs: Any,
) -> BaseAlgorithm:
    """
    Resume a checkpointed run and train it to ``total_timesteps``: the same model, bit for bit on CPU, as the run
    would have trained without the interruption (see the module's documentation for what can break exactness).

    :param path: the checkpoint (or the checkpoint directory: its latest)
    :param algo_class: the algorithm
    :param env: the training env, built as the run's was (same entry, same seed)
    :param total_timesteps: the run's whole budget (not what is left)
    :param callback: more callbacks (a :class:`RunCheckpointCallback` to go on checkpointing, an eval callback...)
    :param eval_env: the evaluation env, built as the run's was
    :param load_kwargs: more arguments of ``load`` (``device``)
    :param learn_kwargs: more arguments of ``learn`` (``log_interval``, ``progress_bar``...)
    :return: the trained model

    Deprecated since 0.2.0 (it warns): use :func:`load_checkpoint`, then ``learn`` (the module's documentation).
    This call hid that step, and it is not how a run folder resumes (``train --resume`` plans the resume first and
    checks what this does not, :mod:`sb3_ddpg_ext.run.resume`).
    """
    warnings.warn(
        "continue_from_checkpoint is deprecated: load_checkpoint(path, algo_class, env), then "
        "model.learn(total - model.num_timesteps, callback=[restore, ...], reset_num_timesteps=False)",
        DeprecationWarning,
        stacklevel=2,
    )
    model, restore, _ = load_checkpoint(path, algo_class, env, eval_env=eval_env, **(load_kwargs or {}))
    remaining = max(0, total_timesteps - model.num_timesteps)
    return model.learn(remaining, callback=[restore, *(callback or [])], reset_num_timesteps=False, **learn_kwargs)
