"""
The state part of :mod:`sb3_ddpg_ext.persistence.manifest`: the action noise (parameters, per-env state, generator), the
parameter noise (adapted std and target, generator, the perturbed actor's weights as tensors beside the manifest)
and SB3's rollout state (last observation, episode starts, episode statistics), in JSON form and back.

The noises keep their own state: the writers take it from each noise's ``get_params()`` and ``get_state()``, the
readers build the noise through its constructor (so the parameters pass its checks) and give the state back to its
``set_state()``, which checks it. Nothing here reads or writes the package's noises' private attributes
(``tests/test_state_ownership.py`` holds this); SB3's own noise classes keep their parameters in private attributes
only, read in one place (``_sb3_noise_fields``).
"""

from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise, VectorizedActionNoise

from sb3_ddpg_ext.common.validation import check_float, check_int, is_number
from sb3_ddpg_ext.noise.action import GaussianNoise, OUNoise
from sb3_ddpg_ext.noise.base import BaseNoise
from sb3_ddpg_ext.noise.colored import ColoredNoise, PinkNoise, check_horizon
from sb3_ddpg_ext.noise.param import AdaptiveParamNoise
from sb3_ddpg_ext.persistence._codec import (
    NotRepresentableError,
    decode_array,
    decode_float,
    decode_generator,
    encode_array,
    encode_float,
    encode_generator,
    expect,
    json_scalar,
)

__all__ = ["decode_action_noise", "decode_param_noise", "decode_state", "encode_action_noise", "encode_param_noise"]

#: The model's counters, written and read as they are
COUNTERS = ("num_timesteps", "_n_updates", "_episode_num", "_total_timesteps", "_num_timesteps_at_start")
#: Where the perturbed actor's weights go in the tensors file
PERTURBED_ACTOR = "param_noise.perturbed_actor"


# ----- rollout state --------------------------------------------------------------------------------------------------
def _encode_obs(obs: Any) -> Any:
    if obs is None:
        return None
    if isinstance(obs, Mapping):
        return {"dict": {str(key): encode_array(value) for key, value in obs.items()}}
    return encode_array(obs)


def encode_rollout(model: Any, omitted: list[str]) -> dict[str, Any]:
    """SB3's rollout state; episode statistics that are not plain JSON scalars are left out (logs only) and listed in
    ``omitted``."""
    rollout: dict[str, Any] = {
        "_last_obs": _encode_obs(model._last_obs),
        "_last_original_obs": _encode_obs(model._last_original_obs),
        "_last_episode_starts": _encode_obs(model._last_episode_starts),
    }
    for name in ("ep_info_buffer", "ep_success_buffer"):
        buffer_items = getattr(model, name, None) or []
        try:
            rollout[name] = [
                {str(k): json_scalar(v) for k, v in item.items()} if isinstance(item, Mapping) else json_scalar(item)
                for item in buffer_items
            ]
        except NotRepresentableError as error:  # episode statistics for the logs only: never blocks loading
            rollout[name] = []
            omitted.append(f"{name} (logged episode statistics): {error}")
    return rollout


def _decode_obs(value: Any, what: str, shapes: Any, n_envs: int) -> Any:
    if value is None:
        return None
    if isinstance(value, dict) and set(value) == {"dict"}:
        if not isinstance(value["dict"], dict) or not isinstance(shapes, dict) or set(value["dict"]) != set(shapes):
            raise ValueError(f"{what}: its keys do not match the observation space's")
        return {key: _decode_obs(item, f"{what}[{key!r}]", shapes[key], n_envs) for key, item in value["dict"].items()}
    array = decode_array(value, what)
    if shapes is not None and array.shape != (n_envs, *shapes):
        raise ValueError(f"{what}: shape {array.shape}, expected {(n_envs, *shapes)}")
    return array


def decode_state(manifest: dict[str, Any], observation_space: Any, n_envs: int) -> dict[str, Any]:
    counters = manifest.get("counters")
    if not isinstance(counters, dict) or set(counters) != set(COUNTERS):
        raise ValueError(f"counters must hold {list(COUNTERS)}, got {counters!r}")
    state: dict[str, Any] = {name: check_int(name, counters[name], minimum=0) for name in COUNTERS}
    state["_current_progress_remaining"] = check_float("progress_remaining", manifest.get("progress_remaining"))
    rollout = manifest.get("rollout") or {}
    shapes = {k: s.shape for k, s in observation_space.spaces.items()} if hasattr(observation_space, "spaces") else None
    for name in ("_last_obs", "_last_original_obs"):
        state[name] = _decode_obs(rollout.get(name), name, shapes or observation_space.shape, n_envs)
    starts = _decode_obs(rollout.get("_last_episode_starts"), "_last_episode_starts", (), n_envs)
    if starts is not None and starts.dtype != np.bool_:
        raise TypeError("_last_episode_starts must be booleans")
    state["_last_episode_starts"] = starts
    window = manifest["arguments"].get("stats_window_size", 100)
    for name in ("ep_info_buffer", "ep_success_buffer"):
        items = rollout.get(name) or []
        if not isinstance(items, list):
            raise TypeError(f"{name} must be a list")
        for item in items:
            values = item.values() if isinstance(item, dict) else [item]
            if not all(v is None or isinstance(v, (str, bool)) or is_number(v) for v in values):
                raise TypeError(f"{name}: entries must be numbers, strings or booleans, got {item!r}")
        state[name] = deque(items, maxlen=window)
    return state


# ----- parameter noise ------------------------------------------------------------------------------------------------
def encode_param_noise(noise: AdaptiveParamNoise | None, tensors: dict[str, Any]) -> dict[str, Any] | None:
    """The parameter noise's parameters and state (its ``get_params``/``get_state``); the perturbed actor's weights
    go into ``tensors``."""
    if noise is None:
        return None
    if type(noise) is not AdaptiveParamNoise:
        raise NotRepresentableError(f"param_noise={noise!r} is not an AdaptiveParamNoise")
    state = noise.get_state()
    weights = state.pop("perturbed_weights")
    if weights is not None:
        tensors[PERTURBED_ACTOR] = {name: th.as_tensor(value).clone() for name, value in weights.items()}
    state["last_distance"] = encode_float(state["last_distance"])
    state["generator"] = encode_generator(state["generator"])
    return {**noise.get_params(), **state}


def decode_param_noise(value: Any, tensors: dict[str, Any]) -> AdaptiveParamNoise | None:
    if value is None:
        return None
    if not isinstance(value, dict):
        raise TypeError(f"param_noise must be an object, got {value!r}")
    keys = ("initial_std", "target_action_std", "adaptation_coefficient", "adaptation_interval", "batch_size")
    noise = AdaptiveParamNoise(**{key: value.get(key) for key in keys})  # type: ignore[arg-type]  # it checks them
    state = {key: value.get(key) for key in noise.get_state()}
    state["last_distance"] = decode_float(value.get("last_distance"), "param_noise's last_distance")
    state["generator"] = decode_generator(value.get("generator"), "param_noise's generator")
    weights = tensors.get(PERTURBED_ACTOR)
    if weights is not None:
        if not isinstance(weights, dict) or not all(isinstance(v, th.Tensor) for v in weights.values()):
            raise TypeError("the tensors file: the perturbed actor must be a dict of tensors")
        weights = {str(k): v.cpu().numpy() for k, v in weights.items()}
    state["perturbed_weights"] = weights
    noise.set_state(state)  # it checks the values
    return noise


# ----- action noise ---------------------------------------------------------------------------------------------------
#: The package's action noises a manifest records (the exact classes: a subclass may draw differently), with the
#: constructor arguments of each, as its ``get_params`` names them
OUR_NOISES: dict[str, tuple[type[BaseNoise], tuple[str, ...]]] = {
    "GaussianNoise": (GaussianNoise, ("mean", "sigma", "n_envs", "dtype")),
    "OUNoise": (OUNoise, ("mean", "sigma", "theta", "dt", "initial_noise", "n_envs", "dtype")),
    "ColoredNoise": (ColoredNoise, ("mean", "sigma", "beta", "horizon", "n_envs", "dtype")),
    "PinkNoise": (PinkNoise, ("mean", "sigma", "horizon", "n_envs", "dtype")),
}
#: The keys of our noises' parameters and states that are arrays (the others are numbers, booleans, None and the
#: generator's state)
ARRAY_KEYS = ("mean", "sigma", "initial_noise", "state", "sequences", "steps")


def _encode_noise_value(key: str, value: Any) -> Any:
    if value is None:
        return None
    if key == "generator":
        return encode_generator(value)
    if key in ARRAY_KEYS:
        return encode_array(value)
    return json_scalar(value)


def _decode_noise_value(key: str, value: Any, what: str) -> Any:
    if value is None:
        return None
    if key == "generator":
        return decode_generator(value, f"{what}'s generator")
    if key in ARRAY_KEYS:
        return decode_array(value, f"{what}'s {key}")
    if key == "dtype":
        return _float_dtype(value, what)
    return value  # numbers and booleans: the noise's constructor and set_state check them


def _sb3_noise_fields(noise: Any) -> dict[str, Any]:
    """
    The parameters of SB3's ``NormalActionNoise`` and ``OrnsteinUhlenbeckActionNoise``, which SB3 keeps in private
    attributes only (``_mu``, ``_sigma``, ``_theta``, ``_dt``): the one place the manifest reads another package's
    private attributes (tests/test_state_ownership.py allows them here only).
    """
    fields: dict[str, Any] = {"mean": encode_array(noise._mu), "sigma": encode_array(noise._sigma)}
    if type(noise) is OrnsteinUhlenbeckActionNoise:
        fields.update(theta=float(noise._theta), dt=float(noise._dt))
    return fields


def encode_action_noise(noise: Any) -> dict[str, Any] | None:
    """The noise's class, parameters and state (the package's noises, through their ``get_params`` and
    ``get_state``; SB3's Gaussian and OU noise, vectorised too)."""
    if noise is None:
        return None
    name = type(noise).__name__
    if name in OUR_NOISES and type(noise) is OUR_NOISES[name][0]:
        values = {**noise.get_params(), **noise.get_state()}
        return {"class": name, **{key: _encode_noise_value(key, value) for key, value in values.items()}}
    if type(noise) is VectorizedActionNoise:
        base = encode_action_noise(noise.base_noise)
        members = [getattr(member, "noise_prev", None) for member in noise.noises]
        states = [None if state is None else encode_array(state) for state in members]
        return {"class": "VectorizedActionNoise", "base_noise": base, "n_envs": noise.n_envs, "states": states}
    if type(noise) is NormalActionNoise:
        return {"class": "NormalActionNoise", **_sb3_noise_fields(noise)}
    if type(noise) is OrnsteinUhlenbeckActionNoise:
        return {
            "class": "OrnsteinUhlenbeckActionNoise",
            **_sb3_noise_fields(noise),
            "initial_noise": None if noise.initial_noise is None else encode_array(noise.initial_noise),
            "state": encode_array(noise.noise_prev),
        }
    raise NotRepresentableError(f"the action noise {noise!r} ({', '.join(OUR_NOISES)}, SB3's Normal and OU noise)")


def _float_dtype(value: Any, what: str) -> np.dtype:
    if value not in ("float16", "float32", "float64"):
        raise ValueError(f"{what}: dtype must be float16, float32 or float64, got {value!r}")
    return np.dtype(value)


def _state(value: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    array = decode_array(value, what).astype(np.float64)
    if array.shape != shape or not np.all(np.isfinite(array)):
        raise ValueError(f"{what} must be finite, of shape {shape}, got shape {array.shape}")
    return array


def decode_action_noise(value: Any, what: str = "action_noise") -> Any:
    if value is None:
        return None
    kind = expect(value, dict, what).get("class")
    optional = value.get("initial_noise")
    initial = None if optional is None else decode_array(optional, f"{what}'s initial_noise")
    if kind in OUR_NOISES:
        cls, names = OUR_NOISES[kind]
        params = {key: _decode_noise_value(key, value.get(key), what) for key in names}
        if "horizon" in params:  # colored noise: the file's sequences bound what the constructor allocates
            sequences = _decode_noise_value("sequences", value.get("sequences"), what)
            n_envs = check_int(f"{what}'s n_envs", params["n_envs"], minimum=1)
            shape = (n_envs, check_horizon(f"{what}'s horizon", params["horizon"]), *np.shape(params["mean"]))
            if sequences is None or sequences.shape != shape:
                raise ValueError(f"{what}: sequences of shape {shape} expected (n_envs, horizon, *mean.shape)")
        noise = cls(**params)
        state = {key: _decode_noise_value(key, value.get(key), what) for key in noise.get_state()}
        try:
            noise.set_state(state)  # it checks the values
        except (TypeError, ValueError) as error:
            raise type(error)(f"{what}: {error}") from None
        return noise
    if kind == "VectorizedActionNoise":
        base = decode_action_noise(value.get("base_noise"), f"{what}'s base_noise")
        if type(base) not in (NormalActionNoise, OrnsteinUhlenbeckActionNoise):
            raise ValueError(f"{what}: SB3's VectorizedActionNoise of its Normal or OU noise only")
        vectorized = VectorizedActionNoise(base, check_int(f"{what}'s n_envs", value.get("n_envs"), minimum=1))
        states = expect(value.get("states"), list, f"{what}'s states")
        if len(states) != vectorized.n_envs:
            raise ValueError(f"{what}: {len(states)} states for {vectorized.n_envs} envs")
        for i, (member, state) in enumerate(zip(vectorized.noises, states)):
            if state is not None and hasattr(member, "noise_prev"):
                member.noise_prev = _state(state, np.shape(member.noise_prev), f"{what}'s state {i}")
        return vectorized
    if kind in ("NormalActionNoise", "OrnsteinUhlenbeckActionNoise"):
        mean, sigma = decode_array(value.get("mean"), f"{what}'s mean"), decode_array(value.get("sigma"), what)
        if mean.dtype.kind != "f" or not (
            np.all(np.isfinite(mean)) and np.all(np.isfinite(sigma)) and np.all(sigma >= 0)
        ):
            raise ValueError(f"{what}: mean and sigma must be finite floats, sigma >= 0")
        if kind == "NormalActionNoise":
            return NormalActionNoise(mean, sigma)
        theta = check_float(f"{what}'s theta", value.get("theta"), low=0.0)
        dt = check_float(f"{what}'s dt", value.get("dt"), low=0.0, low_open=True)
        ou = OrnsteinUhlenbeckActionNoise(mean, sigma, theta=theta, dt=dt, initial_noise=initial)
        ou.noise_prev = _state(value.get("state"), np.shape(ou.noise_prev), f"{what}'s state")
        return ou
    raise ValueError(f"{what}: unknown noise class {kind!r}")
