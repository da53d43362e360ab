"""
Model files that cannot run code: the manifest that :meth:`sb3_ddpg_ext.DDPG.save` writes beside SB3's ``data``,
and the weights-only loading that rebuilds a model from it (``DDPG.load(path, weights_only=True)``).

SB3's ``data`` holds cloudpickle blobs, and loading it unpickles them: a zip whose ``data`` carries a payload (even
under a key nothing reads) runs it. The manifest, ``manifest.json`` in the same zip, is JSON only: format and
versions, the constructor's arguments in plain JSON form (numbers, strings, booleans, lists; schedules as their string
forms; ``policy_kwargs`` and ``replay_buffer_kwargs`` in the safe literal form of the YAML reader), the spaces (every
observation space SB3 accepts for off-policy algorithms: Box, Discrete, MultiDiscrete, MultiBinary, Dict of them),
the action noise with its parameters, state and generator state, the exploration controller (schedule, parameter
noise with its adapted std and generator), the counters and SB3's rollout state (last observation, episode starts,
episode statistics). The perturbed actor of parameter noise, a set of tensors, is ``manifest_tensors.pt``. It follows
``save``'s ``exclude`` and ``include`` as ``data`` does (it records the keys of ``data``, leaves out what is excluded,
and keeps the plain values of attributes it does not otherwise record), so that weights-only loading gives what
SB3's ``load`` gives, ``custom_objects`` included.

Weights-only loading reads the manifest, ``policy.pth``, ``actor.optimizer.pth``, ``critic.optimizer.pth`` and
``manifest_tensors.pt`` (tensors with ``torch.load(..., weights_only=True)``) and never ``data``; it builds the
model through the constructor, so every value of the file passes the constructor's checks. What the manifest could
not write in plain JSON form (a custom policy class, a learning rate that is an arbitrary function, a noise class of
one's own, a class outside :data:`sb3_ddpg_ext.config.SAFE_NAMES`) is listed in its ``not_representable``, and
weights-only loading refuses such a file, naming ``weights_only=False`` (which unpickles: for trusted files only).
"""

import io
import json
import math
import os
import pathlib
import zipfile
import zlib
from typing import Any

import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.save_util import open_path
from stable_baselines3.common.type_aliases import TrainFreq
from stable_baselines3.common.utils import check_for_correct_spaces, get_device
from stable_baselines3.her.her_replay_buffer import HerReplayBuffer

from sb3_ddpg_ext.common.files import atomic_write_bytes, versions
from sb3_ddpg_ext.common.validation import check_bool, check_float, check_int, check_seed
from sb3_ddpg_ext.noise.base import BaseNoise
from sb3_ddpg_ext.persistence._bounds import (
    MAX_MANIFEST_BYTES,
    MAX_N_ENVS,
    MAX_TENSOR_RATIO,
    MAX_TENSOR_SLACK,
    ModelFileError,
    check_bounds,
)
from sb3_ddpg_ext.persistence._codec import (
    NotRepresentableError,
    decode_schedule,
    decode_space,
    encode_schedule,
    encode_space,
    from_literal,
    json_scalar,
    to_literal,
)
from sb3_ddpg_ext.persistence._state import (
    COUNTERS,
    decode_action_noise,
    decode_param_noise,
    decode_state,
    encode_action_noise,
    encode_param_noise,
    encode_rollout,
)

__all__ = [
    "MANIFEST",
    "ModelFileError",
    "NoManifestError",
    "build_manifest",
    "has_manifest",
    "load_weights_only",
    "save_with_manifest",
    "saved_attributes",
]

MANIFEST = "manifest.json"
TENSORS = "manifest_tensors.pt"
# The manifest's format name: data, not a module path (it kept 0.1's module name when the module moved)
FORMAT = "sb3_ddpg_ext.manifest"
FORMAT_VERSION = 1
_SCHEDULES = ("learning_rate", "actor_learning_rate", "critic_learning_rate")
_PLAIN = (
    "buffer_size", "learning_starts", "batch_size", "tau", "gamma", "gradient_steps", "optimize_memory_usage",
    "n_steps", "tensorboard_log", "verbose", "seed", "critic_weight_decay", "max_grad_norm", "critic_loss",
    "train_impl", "policy_delay", "target_policy_noise", "target_noise_clip", "check_finite",
)  # fmt: skip
_BUFFERS = ("ReplayBuffer", "DictReplayBuffer", "NStepReplayBuffer", "HerReplayBuffer")
_TRUST = "load it with weights_only=False, which unpickles its data: only for files you trust"
#: The model's attribute (a key of SB3's ``data``) that each argument of the manifest records
_ARGUMENTS = {
    **{name: name for name in (*_PLAIN, *_SCHEDULES)},
    **{name: name for name in ("train_freq", "replay_buffer_class", "replay_buffer_kwargs", "policy_kwargs")},
    "stats_window_size": "_stats_window_size",
}
#: ... and each entry at the top of the manifest (the counters and the rollout state are named by their attributes)
_ENTRIES = {
    "policy": "policy_class",
    "observation_space": "observation_space",
    "action_space": "action_space",
    "n_envs": "n_envs",
    "action_noise": "action_noise",
    "exploration": "exploration",
    "progress_remaining": "_current_progress_remaining",
}
_ROLLOUT = ("_last_obs", "_last_original_obs", "_last_episode_starts", "ep_info_buffer", "ep_success_buffer")
_RECORDED = frozenset((*_ARGUMENTS.values(), *_ENTRIES.values(), *COUNTERS, *_ROLLOUT))
#: What SB3's load cannot rebuild without (it raises a KeyError): a file saved with one of them excluded is refused
_REQUIRED = ("policy_class", "observation_space", "action_space")
#: Attributes of ``data`` that the constructor and ``_setup_model`` set whatever the file holds (the learning rate
#: schedules, from the learning rates; gSDE's, which DDPG does not support; the wall clock of the last ``learn``)
_REBUILT = frozenset(
    ("lr_schedule", "actor_lr_schedule", "critic_lr_schedule", "use_sde", "sde_sample_freq", "use_sde_at_warmup",
     "start_time")
)  # fmt: skip


class NoManifestError(ModelFileError):
    """A model file without a manifest (SB3's own zips, or saved by sb3-ddpg-ext before 0.2)."""


# ----- writing -------------------------------------------------------------------------------------------------------
def saved_attributes(model: Any, exclude: Any = None, include: Any = None) -> set[str]:
    """
    The attributes SB3's ``BaseAlgorithm.save`` writes into ``data`` for these ``exclude``/``include``: its rule,
    step by step (the model's ``__dict__``, less the default exclusions and ``exclude``, plus ``include``, less the
    modules whose state dicts are saved as tensors).

    :param model: the model
    :param exclude: attributes to leave out beyond the default ones (as given to ``save``)
    :param include: attributes to save although excluded by default (as given to ``save``)
    """
    excluded = set([] if exclude is None else exclude).union(model._excluded_save_params())
    if include is not None:
        excluded = excluded.difference(include)
    state_dicts, torch_variables = model._get_torch_save_params()
    excluded.update(name.split(".")[0] for name in [*state_dicts, *torch_variables])
    return set(model.__dict__) - excluded


def _plain_attribute(value: Any) -> bool:
    """A value of an attribute the manifest keeps as it is: None, a boolean, an integer, a finite float, a string."""
    return value is None or type(value) in (bool, int, str) or (type(value) is float and math.isfinite(value))


def _attribute_refusal(model: Any, name: Any) -> str | None:
    """Why ``name`` cannot be one of the manifest's ``attributes`` (kept as they are, set on the loaded model), or
    None where it can."""
    if not isinstance(name, str) or not name.isidentifier() or name.startswith("__"):
        return f"{name!r} is not a plain attribute name"
    if name in _RECORDED or name in _REBUILT or hasattr(type(model), name):
        return f"{name!r} is an attribute the manifest records or rebuilds, or one of the class's"
    if name in BaseAlgorithm._excluded_save_params(model):
        return f"{name!r} holds an object (an env, a buffer, a logger, a device) that only unpickling restores"
    if name in model._excluded_save_params():
        return f"{name!r} is rebuilt by _setup_model"
    return None


def _undo_discrete_reshape(rollout: dict[str, Any], observation_space: Any) -> None:
    """
    SB3's ``DictReplayBuffer.add`` reshapes the Discrete members of the observation dict it is given to
    ``(n_envs, 1)`` in place, and that dict is the model's ``_last_original_obs`` (without VecNormalize): write those
    members in the space's shape, ``(n_envs,)``, which the reader checks (the buffer reshapes them again when adding).
    """
    from gymnasium import spaces

    if not isinstance(observation_space, spaces.Dict):
        return
    for name in ("_last_obs", "_last_original_obs"):
        members = (rollout.get(name) or {}).get("dict", {})
        for key, sub in observation_space.spaces.items():
            array = members.get(key)
            if isinstance(sub, spaces.Discrete) and array is not None and len(array["shape"]) == 2:
                array["shape"] = array["shape"][:1] if array["shape"][1] == 1 else array["shape"]


def build_manifest(model: Any, saved: set[str] | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
    """
    :param model: a :class:`sb3_ddpg_ext.DDPG`
    :param saved: the attributes SB3's ``save`` writes into ``data`` (:func:`saved_attributes`; None: its default):
        the manifest records those and only those, so that what ``save(exclude=...)`` leaves out comes back, as
        with SB3's ``load``, as the constructor's default; attributes it does not otherwise record (ones ``include``
        put there, attributes set on the model) are kept as they are where they are plain values, else not
        representable
    :return: the manifest (JSON values only) and the tensors that go beside it (parameter noise's perturbed actor)
    """
    saved = saved_attributes(model) if saved is None else set(saved)
    missing: list[str] = []
    approximations: list[str] = []
    tensors: dict[str, Any] = {}

    def attempt(name: str, attribute: str, encode: Any, *args: Any) -> Any:
        if attribute not in saved:  # excluded from data: not recorded either (nor checked)
            return None
        try:
            return encode(*args)
        except NotRepresentableError as error:
            missing.append(f"{name}: {error}")
            return None

    aliases = {policy: name for name, policy in model.policy_aliases.items()}
    args: dict[str, Any] = {name: attempt(name, name, json_scalar, getattr(model, name)) for name in _PLAIN}
    args["stats_window_size"] = int(model._stats_window_size)
    for name in _SCHEDULES:
        args[name] = attempt(name, name, encode_schedule, getattr(model, name), approximations, name)
    freq = model.train_freq
    args["train_freq"] = [int(freq.frequency), freq.unit.value] if isinstance(freq, TrainFreq) else freq
    buffer = model.replay_buffer_class
    args["replay_buffer_class"] = None if buffer is None else getattr(buffer, "__name__", None)
    if buffer is not None and not _is_safe_buffer(buffer) and "replay_buffer_class" in saved:
        missing.append(f"replay_buffer_class: {buffer!r} is not one of {_BUFFERS}")
    args["replay_buffer_kwargs"] = attempt(
        "replay_buffer_kwargs", "replay_buffer_kwargs", to_literal, model.replay_buffer_kwargs, "kwargs"
    )
    args["policy_kwargs"] = attempt("policy_kwargs", "policy_kwargs", to_literal, model.policy_kwargs, "policy_kwargs")
    args = {name: value for name, value in args.items() if _ARGUMENTS[name] in saved}
    exploration = model.exploration
    omitted: list[str] = []
    schedule = attempt(
        "noise_schedule", "exploration", encode_schedule, exploration.schedule, approximations, "noise_schedule"
    )
    rollout: dict[str, Any] = {}
    if saved & set(_ROLLOUT):
        try:
            rollout = {name: value for name, value in encode_rollout(model, omitted).items() if name in saved}
            _undo_discrete_reshape(rollout, model.observation_space)
        except NotRepresentableError as error:
            missing.append(f"rollout: {error}")
        omitted = [note for note in omitted if note.split(" ")[0] in saved]
    attributes: dict[str, Any] = {}
    # (the class's own exclusions, its aliases into the policy, come back from _setup_model whatever data holds)
    rebuilt_by_class = set(model._excluded_save_params()) - set(BaseAlgorithm._excluded_save_params(model))
    for name in sorted(saved - _RECORDED - _REBUILT - rebuilt_by_class):
        value, refusal = model.__dict__[name], _attribute_refusal(model, name)
        if refusal is None and _plain_attribute(value):
            attributes[name] = value
        else:
            missing.append(
                f"{name}: saved in data (save's include=, or set on the model) as a {type(value).__name__}, "
                f"{refusal or 'which has no plain JSON form'}"
            )
    excluded = sorted(attribute for attribute in _RECORDED if attribute in model.__dict__ and attribute not in saved)
    manifest = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "versions": versions(),  # the run folders' record of versions (sb3_ddpg_ext.run.folder)
        "algorithm": f"{type(model).__module__}.{type(model).__qualname__}",
        "policy": aliases.get(model.policy_class) if "policy_class" in saved else None,
        "arguments": args,
        "observation_space": attempt("observation_space", "observation_space", encode_space, model.observation_space),
        "action_space": attempt("action_space", "action_space", encode_space, model.action_space),
        "n_envs": int(model.n_envs) if "n_envs" in saved else None,
        "action_noise": attempt("action_noise", "action_noise", encode_action_noise, model.action_noise),
        "exploration": None
        if "exploration" not in saved
        else {
            "noise_schedule": schedule,
            "scale": float(exploration.scale),
            "param_noise": attempt("param_noise", "exploration", encode_param_noise, exploration.param_noise, tensors),
        },
        "counters": {name: int(getattr(model, name)) for name in COUNTERS if name in saved},
        "progress_remaining": float(model._current_progress_remaining)
        if "_current_progress_remaining" in saved
        else None,
        "rollout": rollout,
        # SB3's data: its keys (custom_objects of load replace only these), what save's exclude left out of it,
        # and the attributes of it the manifest keeps as they are
        "saved": sorted(saved),
        "excluded": excluded,
        "attributes": attributes,
        "not_representable": missing,
        "approximations": approximations,
        "omitted": omitted,
    }
    if manifest["policy"] is None and "policy_class" in saved:
        missing.append(f"policy: {model.policy_class!r} is not one of {sorted(model.policy_aliases)}")
    return manifest, tensors


def save_with_manifest(model: Any, path: Any, save: Any, exclude: Any = None, include: Any = None) -> None:
    """
    Write SB3's zip through ``save`` (SB3's ``BaseAlgorithm.save``), append the manifest to it, and put it at
    ``path`` (a file or a writable file object, resolved as SB3 resolves it).

    :param model: the model
    :param path: where SB3's ``save`` would write
    :param save: ``save(buffer)``, SB3's save bound to the model and to ``exclude``/``include``
    :param exclude: ``save``'s ``exclude``, which the manifest follows as SB3's ``data`` does
    :param include: ``save``'s ``include``, likewise
    """
    manifest, tensors = build_manifest(model, saved_attributes(model, exclude, include))
    buffer = io.BytesIO()
    save(buffer)
    with zipfile.ZipFile(buffer, mode="a") as archive:
        archive.writestr(MANIFEST, json.dumps(manifest, indent=1, allow_nan=False))
        if tensors:
            with archive.open(TENSORS, mode="w", force_zip64=True) as file:
                th.save(tensors, file)
    if isinstance(path, (str, os.PathLike)):
        # Whole or not at all (a full disk leaves the previous file or none), named and made as SB3's save does
        target = pathlib.Path(path)
        if target.suffix == "":
            target = pathlib.Path(f"{target}.zip")
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(target, buffer.getvalue())
        return
    file = open_path(path, "w", verbose=0, suffix="zip")
    file.write(buffer.getvalue())


# ----- reading -------------------------------------------------------------------------------------------------------
def _buffer(name: Any) -> Any:
    from sb3_ddpg_ext.common.safe_names import safe_tables

    if name not in _BUFFERS or name not in safe_tables()[0]:
        raise ValueError(f"replay_buffer_class must be one of {_BUFFERS} or null, got {name!r}")
    return safe_tables()[0][name]


def _is_safe_buffer(buffer: Any) -> bool:
    try:
        return _buffer(getattr(buffer, "__name__", None)) is buffer
    except ValueError:
        return False


def _decode_arguments(args: Any, tensors: dict[str, Any], exploration: Any, excluded: set[str]) -> dict[str, Any]:
    if not isinstance(args, dict):
        raise TypeError(f"arguments must be an object, got {args!r}")
    known = {*_PLAIN, *_SCHEDULES, "stats_window_size", "train_freq", "replay_buffer_class", "replay_buffer_kwargs"}
    unknown = sorted(set(args) - known - {"policy_kwargs"})
    if unknown:
        raise ValueError(f"unknown arguments {unknown}")
    out = {key: args[key] for key in _PLAIN if key in args}
    # The constructor checks the numbers and choices; these few it leaves to SB3, which does not check them
    if "seed" in out:
        out["seed"] = check_seed("seed", out["seed"])
    if "verbose" in out:
        out["verbose"] = check_int("verbose", out["verbose"], minimum=0, maximum=2)
    if "optimize_memory_usage" in out:
        out["optimize_memory_usage"] = check_bool("optimize_memory_usage", out["optimize_memory_usage"])
    if out.get("tensorboard_log") is not None and not isinstance(out["tensorboard_log"], str):
        raise TypeError(f"tensorboard_log must be a string or null, got {out['tensorboard_log']!r}")
    if "stats_window_size" in args:
        out["stats_window_size"] = check_int("stats_window_size", args["stats_window_size"], minimum=1)
    for key in _SCHEDULES:
        if key in args:
            out[key] = decode_schedule(args[key], key)
    freq = args.get("train_freq", 1)
    if isinstance(freq, list):
        if len(freq) != 2 or freq[1] not in ("step", "episode"):
            raise ValueError(f"train_freq must be [n, 'step' or 'episode'], got {freq!r}")
        freq = (check_int("train_freq", freq[0], minimum=1), freq[1])
    else:
        freq = check_int("train_freq", freq, minimum=1)
    out["train_freq"] = freq
    out["replay_buffer_class"] = (
        None if args.get("replay_buffer_class") is None else _buffer(args["replay_buffer_class"])
    )
    out["replay_buffer_kwargs"] = from_literal(args.get("replay_buffer_kwargs"), "replay_buffer_kwargs")
    out["policy_kwargs"] = from_literal(args.get("policy_kwargs"), "policy_kwargs")
    if "exploration" in excluded:  # saved without it: the constructor's (no schedule, no parameter noise)
        return out
    if not isinstance(exploration, dict):
        raise TypeError(f"exploration must be an object, got {exploration!r}")
    out["noise_schedule"] = decode_schedule(exploration.get("noise_schedule"), "noise_schedule")
    out["param_noise"] = decode_param_noise(exploration.get("param_noise"), tensors)
    return out


def _read(path: Any, device: Any, names: list[str]) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any], str]:
    file = open_path(path, "r", verbose=0, suffix="zip")
    try:
        with zipfile.ZipFile(file) as archive:
            members = set(archive.namelist())
            if MANIFEST not in members and "data" not in members:
                # SB3's zips all hold data; zipfile, given a file cut short, finds the directory of the last
                # tensor file inside it (each .pth is a zip of its own) and opens that instead
                raise ModelFileError(
                    f"{path} is corrupt or truncated, or not a model file: it holds neither SB3's data nor {MANIFEST}"
                )
            if MANIFEST not in members:
                raise NoManifestError(
                    f"{path} has no {MANIFEST} (an SB3 zip, or one saved before sb3-ddpg-ext 0.2), so it cannot be "
                    f"loaded weights-only; {_TRUST}"
                )
            if archive.getinfo(MANIFEST).file_size > MAX_MANIFEST_BYTES:
                raise ModelFileError(f"{path}: {MANIFEST} is larger than {MAX_MANIFEST_BYTES} bytes")
            try:
                manifest = json.loads(archive.read(MANIFEST), parse_constant=_refuse_constant)
            except (ValueError, RecursionError) as error:
                raise ModelFileError(f"{path}: {MANIFEST} is not valid JSON: {error}") from None
            params = {}
            for name in names + ([TENSORS[: -len(".pt")]] if TENSORS in members else []):
                member = TENSORS if name == TENSORS[: -len(".pt")] else f"{name}.pth"
                if member not in members:
                    raise ModelFileError(f"{path} has no {member}")
                member_info = archive.getinfo(member)
                if member_info.file_size > MAX_TENSOR_RATIO * member_info.compress_size + MAX_TENSOR_SLACK:
                    raise ModelFileError(
                        f"{path}: {member} inflates from {member_info.compress_size} to {member_info.file_size} "
                        "bytes, more than "
                        f"{MAX_TENSOR_RATIO} times; model weights do not compress so"
                    )
                with archive.open(member) as handle:
                    try:
                        params[name] = th.load(handle, map_location=device, weights_only=True)
                    except Exception as error:  # torch's weights-only unpickler refuses anything but tensors
                        raise ModelFileError(
                            f"{path}: {member} cannot be read weights-only: {_one_line(error)}"
                        ) from None
            info = archive.read("system_info.txt").decode(errors="replace") if "system_info.txt" in members else ""
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError) as error:
        # not a zip, a corrupt or truncated member, an unknown compression, an encrypted member
        raise ModelFileError(f"{path} is corrupt or truncated (not a readable zip file: {_one_line(error)})") from None
    finally:
        if isinstance(path, (str, os.PathLike)):
            file.close()
    tensors = params.pop(TENSORS[: -len(".pt")], {})
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise ModelFileError(f"{path}: {MANIFEST} is not an sb3-ddpg-ext manifest")
    return manifest, params, tensors if isinstance(tensors, dict) else {}, info


def has_manifest(path: "str | os.PathLike[str]") -> bool:
    """
    :param path: a model zip
    :return: whether it holds a manifest (so that ``DDPG.load(path, weights_only=True)`` can read it)
    """
    try:
        with zipfile.ZipFile(path) as archive:
            return MANIFEST in archive.namelist()
    except (OSError, zipfile.BadZipFile):
        return False


def _refuse_constant(name: str) -> Any:
    raise ValueError(f"{name} is not allowed")


def _names(value: Any, what: str) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(name, str) for name in value):
        raise TypeError(f"{what} must be a list of attribute names, got {value!r}")
    return value


def _zero_excluded(manifest: dict[str, Any], excluded: set[str]) -> dict[str, Any]:
    """The manifest with what ``save``'s exclude left out of it filled in, for the state's reader (the filled
    values are then dropped: the constructor's stand)."""
    counters = manifest.get("counters")
    if isinstance(counters, dict):
        counters = {**{name: 0 for name in COUNTERS if name in excluded}, **counters}
    progress = 1.0 if "_current_progress_remaining" in excluded else manifest.get("progress_remaining")
    return {**manifest, "counters": counters, "progress_remaining": progress}


def load_weights_only(
    cls: Any,
    path: Any,
    env: Any = None,
    device: Any = "auto",
    custom_objects: dict[str, Any] | None = None,
    print_system_info: bool = False,
    force_reset: bool = True,
    **kwargs: Any,
) -> Any:
    """
    Rebuild a model from its manifest and tensors, never unpickling ``data``. See ``DDPG.load``.

    As SB3's ``load``: what ``save(exclude=...)`` left out of the file takes the constructor's default (a file saved
    without its policy or its spaces cannot be rebuilt, by SB3 either), ``custom_objects`` replace the saved values of
    the attributes the file's ``data`` holds (and only those), then ``kwargs`` are set.

    :param cls: the algorithm class (``DDPG`` or a subclass)
    :param path: the zip (a path or a file object)
    :param env: the env to run on (None: only for ``predict``; the spaces come from the manifest)
    :param device: where the networks go
    :param custom_objects: values (yours, not the file's) that replace saved attributes, as SB3's ``load`` has them
    :param print_system_info: print the versions the file was saved with, and the current system's
    :param force_reset: with ``env``, drop the saved last observation so that training starts with a reset
    :param kwargs: arguments that replace the saved ones, set as ``DDPG.load`` sets them (then checked)
    :return: the model
    :raises NoManifestError: for a file without a manifest
    :raises ModelFileError: for a manifest that cannot be rebuilt (the message names the value and the check)
    """
    if th.__version__ < "2.6":  # torch's weights-only unpickler could be escaped before 2.6 (CVE-2025-32434)
        raise ModelFileError(f"weights-only loading needs torch >= 2.6, this is {th.__version__}; {_TRUST}")
    names = ["policy", "actor.optimizer", "critic.optimizer"]
    manifest, params, tensors, info = _read(path, get_device(device), names)
    if print_system_info:
        from stable_baselines3.common.utils import get_system_info

        print(f"== SAVED MODEL ==\n{json.dumps(manifest.get('versions'))}\n{info}\n== CURRENT SYSTEM INFO ==")
        get_system_info()
    version = manifest.get("format_version")
    if not isinstance(version, int) or isinstance(version, bool) or not 1 <= version <= FORMAT_VERSION:
        raise ModelFileError(f"{path}: manifest format {version!r}; this sb3-ddpg-ext reads 1 to {FORMAT_VERSION}")
    if manifest.get("not_representable"):
        raise ModelFileError(
            f"{path} cannot be loaded weights-only: its manifest could not record "
            f"{'; '.join(map(str, manifest['not_representable']))}; {_TRUST}"
        )
    try:
        # (manifests of 0.2.0 have none of the three: all of data recorded, nothing excluded, no attributes kept)
        saved = None if manifest.get("saved") is None else set(_names(manifest["saved"], "saved"))
        excluded = set(_names(manifest.get("excluded", []), "excluded"))
        kept = manifest.get("attributes", {})
        if not isinstance(kept, dict):
            raise TypeError(f"attributes must be an object, got {kept!r}")
    except _FILE_ERRORS as error:
        raise ModelFileError(f"{path}: cannot rebuild the model from its manifest: {_one_line(error)}") from None
    lacking = [name for name in _REQUIRED if name in excluded]
    if lacking:
        raise ModelFileError(
            f"{path} was saved with {', '.join(lacking)} excluded (save(exclude=...)): no load can rebuild a model "
            "without it (SB3's raises a KeyError)"
        )
    custom = dict(custom_objects or {})
    if saved is not None:  # as SB3's load: a custom object replaces a value of data, and only one it holds
        custom = {key: value for key, value in custom.items() if key in saved}
    try:
        arguments = _decode_arguments(manifest.get("arguments"), tensors, manifest.get("exploration"), excluded)
        if "verbose" in custom:
            arguments["verbose"] = custom["verbose"]
        policy = manifest.get("policy")
        if policy not in cls.policy_aliases:
            raise ValueError(f"policy must be one of {sorted(cls.policy_aliases)}, got {policy!r}")
        observation_space = decode_space(manifest.get("observation_space"), "observation_space")
        action_space = decode_space(manifest.get("action_space"), "action_space")
        cls._check_action_space(action_space)
        saved_n_envs = 1 if "n_envs" in excluded else manifest.get("n_envs")
        n_envs = check_int("n_envs", saved_n_envs, minimum=1, maximum=MAX_N_ENVS)
        action_noise = None if "action_noise" in excluded else decode_action_noise(manifest.get("action_noise"))
        scale = (
            None
            if "exploration" in excluded
            else check_float("exploration's scale", manifest["exploration"].get("scale"), low=0.0)
        )
        spaces = custom.get("observation_space", observation_space), custom.get("action_space", action_space)
        if env is not None:
            env = cls._wrap_env(env, arguments.get("verbose", 0))
            check_for_correct_spaces(env, *spaces)
            n_envs = env.num_envs
        rows = check_int("n_envs", saved_n_envs, minimum=1)  # of the saved last observations
        state = decode_state(_zero_excluded(manifest, excluded), observation_space, rows)
        state = {name: value for name, value in state.items() if name not in excluded}
        if isinstance(action_noise, BaseNoise) and action_noise.n_envs > MAX_N_ENVS:
            raise ValueError(f"action_noise's n_envs must be at most {MAX_N_ENVS}, got {action_noise.n_envs}")
        model = cls(
            policy=custom.get("policy_class", policy),
            env=env,
            device=device,
            _init_setup_model=False,
            action_noise=action_noise,
            **arguments,
        )
        for name, value in kept.items():
            refusal = _attribute_refusal(model, name) or (None if _plain_attribute(value) else "not a plain value")
            if refusal is not None:
                raise ValueError(f"attributes: {name!r}: {refusal}")
    except _FILE_ERRORS as error:
        raise ModelFileError(f"{path}: cannot rebuild the model from its manifest: {_one_line(error)}") from None
    if saved is None:  # a manifest of 0.2.0: data held what SB3's save writes by default
        default = set(model.__dict__) | set(state) | _RECORDED | _REBUILT
        custom = {key: value for key, value in custom.items() if key in default - set(model._excluded_save_params())}
    if env is None:
        model.observation_space, model.action_space, model.n_envs = *spaces, n_envs
    elif force_reset:
        state["_last_obs"] = None
    if scale is not None:
        model.exploration.scale = scale
    model.__dict__.update(state)
    model.__dict__.update(kept)
    model.__dict__.update(custom)  # as SB3's load does (data, then kwargs); _setup_model checks them
    if "policy_kwargs" in kwargs and kwargs["policy_kwargs"] != model.policy_kwargs:
        raise ValueError(
            "The specified policy kwargs do not equal the stored policy kwargs. "
            f"Stored kwargs: {model.policy_kwargs}, specified kwargs: {kwargs['policy_kwargs']}"
        )
    model.__dict__.update(kwargs)
    buffer_class = model.replay_buffer_class
    if model.env is None and isinstance(buffer_class, type) and issubclass(buffer_class, HerReplayBuffer):
        # SB3's load stops at the same point with an assertion; say what to do instead
        raise ValueError(
            f"{path}: this model replays with {buffer_class.__name__}, which samples its goals through the env: "
            "load it with its env, DDPG.load(path, env=env)"
        )
    try:
        check_bounds(model, params, str(custom.get("policy_class", policy)))
        model._setup_model()
        model.set_parameters(params, exact_match=True, device=device)
    except ModelFileError as error:
        raise ModelFileError(f"{path}: {error}") from None
    except (TypeError, ValueError) as error:
        if kwargs or custom:  # the checks of load's own arguments, raised as the constructor raises them
            raise
        raise ModelFileError(f"{path}: cannot rebuild the model from its manifest: {_one_line(error)}") from None
    except _FILE_ERRORS as error:  # a shape that does not match the weights (RuntimeError), memory...
        raise ModelFileError(f"{path}: its weights do not fit the model it describes: {_one_line(error)}") from None
    return model


#: What rebuilding from a hostile manifest can raise, turned into ModelFileError
_FILE_ERRORS = (
    TypeError, ValueError, KeyError, AttributeError, IndexError, AssertionError, RuntimeError, MemoryError,
    OverflowError, RecursionError,
)  # fmt: skip


def _one_line(error: BaseException) -> str:
    text = " ".join(str(error).split())
    text = text if len(text) <= 300 else text[:297] + "..."
    return (
        text
        if isinstance(error, (TypeError, ValueError)) and type(error).__module__ == "builtins"
        else (f"{type(error).__name__}: {text}")
    )
