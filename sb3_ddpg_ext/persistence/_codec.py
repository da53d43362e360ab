"""
The plain (JSON) forms that :mod:`sb3_ddpg_ext.persistence.manifest` writes, and their readers: arrays, spaces,
generator states, schedules, the safe literal form of ``policy_kwargs`` and the action noise.

Every reader builds its object through the object's own constructor (``spaces.Box``, ``OUNoise``...), so that what
a file says passes the same checks as the constructor's arguments; nothing here imports, looks up or runs anything a
file names, outside fixed tables.
"""

import keyword
import math
from typing import Any

import numpy as np
from gymnasium import spaces

from sb3_ddpg_ext.common.safe_eval import safe_eval
from sb3_ddpg_ext.common.safe_names import safe_tables
from sb3_ddpg_ext.common.validation import check_bool, check_int, is_integer, is_number
from sb3_ddpg_ext.schedules import Schedule, parse_schedule

__all__ = ["NotRepresentableError"]

#: The dtypes an array or a space of a manifest may have
DTYPES = ("bool", *(f"{k}{b}" for k in ("int", "uint") for b in (8, 16, 32, 64)), "float16", "float32", "float64")
#: Bit generators whose state is all integers (JSON-able as it is)
BIT_GENERATORS = {"PCG64": np.random.PCG64, "PCG64DXSM": np.random.PCG64DXSM, "SFC64": np.random.SFC64}
_NON_FINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}


class NotRepresentableError(ValueError):
    """A value the manifest has no plain JSON form for (the manifest records it; weights-only loading then refuses)."""


def expect(value: Any, kind: type | tuple[type, ...], what: str) -> Any:
    if not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool):
        raise TypeError(f"{what} must be {getattr(kind, '__name__', kind)}, got {value!r}")
    return value


# ----- arrays, numbers -----------------------------------------------------------------------------------------------
def encode_float(value: float) -> float | str:
    """A float, non-finite ones as ``"inf"``, ``"-inf"``, ``"nan"`` (strict JSON has none)."""
    value = float(value)
    return value if math.isfinite(value) else ("nan" if math.isnan(value) else ("inf" if value > 0 else "-inf"))


def decode_float(value: Any, what: str) -> float:
    if isinstance(value, str) and value in _NON_FINITE:
        return _NON_FINITE[value]
    if not is_number(value):
        raise TypeError(f"{what} must be a number, got {value!r}")
    return float(value)


def encode_array(array: Any) -> dict[str, Any]:
    array = np.asarray(array)
    if array.dtype.name not in DTYPES:
        raise NotRepresentableError(f"an array of dtype {array.dtype} (expected one of {DTYPES})")
    flat = array.ravel().tolist()
    if array.dtype.kind == "f":
        flat = [encode_float(x) for x in flat]
    return {"dtype": array.dtype.name, "shape": list(array.shape), "data": flat}


def decode_array(value: Any, what: str) -> np.ndarray:
    expect(value, dict, what)
    dtype = value.get("dtype")
    if dtype not in DTYPES:
        raise ValueError(f"{what}: dtype must be one of {DTYPES}, got {dtype!r}")
    shape = [check_int(f"{what}'s shape", n, minimum=0) for n in expect(value.get("shape"), list, f"{what}'s shape")]
    data = expect(value.get("data"), list, f"{what}'s data")
    if len(data) != math.prod(shape):
        raise ValueError(f"{what}: {len(data)} values for shape {shape}")
    if np.dtype(dtype).kind == "f" and not set(map(type, data)) <= {int, float}:  # numbers only: no per-item pass
        data = [decode_float(x, what) for x in data]
    elif np.dtype(dtype).kind == "b":
        data = [check_bool(what, x) for x in data]
    elif np.dtype(dtype).kind != "f" and not all(is_integer(x) for x in data):
        raise TypeError(f"{what}: an array of {dtype} must hold integers")
    try:
        return np.array(data, dtype=dtype).reshape(shape)
    except OverflowError:
        raise ValueError(f"{what}: a value out of the range of {dtype}") from None


def json_scalar(value: Any) -> Any:
    """A number, a string, a boolean or None as JSON has them (NumPy scalars converted)."""
    if value is None or isinstance(value, (bool, np.bool_, str)):
        return None if value is None else value if isinstance(value, str) else bool(value)
    if is_number(value):
        return int(value) if isinstance(value, (int, np.integer)) else encode_float(value)
    raise NotRepresentableError(f"{value!r} is not a number, a string or a boolean")


# ----- spaces --------------------------------------------------------------------------------------------------------
def encode_space(space: spaces.Space) -> dict[str, Any]:
    """Every observation space SB3 accepts for off-policy algorithms (Box, Discrete, MultiDiscrete, MultiBinary and
    Dict of them), in plain JSON form."""
    if type(space) is spaces.Box:
        return {
            "type": "Box",
            "low": encode_array(space.low),
            "high": encode_array(space.high),
            "shape": list(space.shape),
            "dtype": np.dtype(space.dtype).name,
        }
    if type(space) is spaces.Discrete:
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    if type(space) is spaces.MultiDiscrete:
        return {
            "type": "MultiDiscrete",
            "nvec": encode_array(space.nvec),
            "start": encode_array(space.start),
            "dtype": np.dtype(space.dtype).name,
        }
    if type(space) is spaces.MultiBinary:
        sizes = [int(size) for size in np.ravel(space.n)]  # MultiBinary(4) or MultiBinary([3, 2])
        return {"type": "MultiBinary", "n": sizes if np.ndim(space.n) else sizes[0]}
    if type(space) is spaces.Dict:
        return {"type": "Dict", "spaces": {str(key): encode_space(sub) for key, sub in space.spaces.items()}}
    raise NotRepresentableError(f"the space {space} (Box, Discrete, MultiDiscrete, MultiBinary and Dict of them only)")


def _integer_array(value: Any, what: str) -> np.ndarray:
    array = decode_array(value, what)
    if array.dtype.kind not in "iu":
        raise TypeError(f"{what} must be an array of integers, got dtype {array.dtype}")
    return array


def decode_space(value: Any, what: str) -> spaces.Space:
    kind = expect(value, dict, what).get("type")
    if kind == "Box":
        dtype = value.get("dtype")
        if dtype not in DTYPES:
            raise ValueError(f"{what}: dtype must be one of {DTYPES}, got {dtype!r}")
        shape = tuple(check_int(f"{what}'s shape", n, minimum=0) for n in expect(value.get("shape"), list, what))
        low, high = decode_array(value.get("low"), f"{what}'s low"), decode_array(value.get("high"), f"{what}'s high")
        if low.shape != shape or high.shape != shape:
            raise ValueError(f"{what}: low {low.shape} and high {high.shape} do not have the shape {shape}")
        return spaces.Box(low=low, high=high, shape=shape, dtype=np.dtype(dtype))
    if kind == "Discrete":
        return spaces.Discrete(
            check_int(f"{what}'s n", value.get("n"), minimum=1), start=check_int(what, value["start"])
        )
    if kind == "MultiDiscrete":
        dtype = value.get("dtype")
        if dtype not in DTYPES or np.dtype(dtype).kind not in "iu":
            raise ValueError(f"{what}: dtype must be an integer dtype of {DTYPES}, got {dtype!r}")
        nvec, start = _integer_array(value.get("nvec"), f"{what}'s nvec"), _integer_array(value.get("start"), what)
        if nvec.shape != start.shape or not np.all(nvec > 0):
            raise ValueError(f"{what}: nvec must be positive, of the shape of start ({nvec.shape}, {start.shape})")
        return spaces.MultiDiscrete(nvec, dtype=np.dtype(dtype), start=start)
    if kind == "MultiBinary":
        n = value.get("n")
        if not isinstance(n, list):
            return spaces.MultiBinary(check_int(f"{what}'s n", n, minimum=1))
        if not n:
            raise ValueError(f"{what}: n must be a positive integer or a non-empty list of them, got []")
        return spaces.MultiBinary([check_int(f"{what}'s n", size, minimum=1) for size in n])
    if kind == "Dict":
        members = expect(value.get("spaces"), dict, f"{what}'s spaces")
        return spaces.Dict({str(k): decode_space(v, f"{what}[{k!r}]") for k, v in members.items()})
    raise ValueError(f"{what}: unknown space type {kind!r} (Box, Discrete, MultiDiscrete, MultiBinary, Dict)")


# ----- generators ----------------------------------------------------------------------------------------------------
def encode_generator(state: Any) -> dict[str, Any]:
    """A generator's state (``Generator.bit_generator.state``, as a noise's ``get_state`` gives it), if it is plain
    JSON (the bit generators of :data:`BIT_GENERATORS`)."""
    state = dict(state)
    if state.get("bit_generator") not in BIT_GENERATORS:
        raise NotRepresentableError(f"a {state.get('bit_generator')} generator (one of {sorted(BIT_GENERATORS)})")
    return state


def decode_generator(state: Any, what: str) -> dict[str, Any]:
    """A generator's state read from a file, checked (NumPy sets it on a fresh bit generator of its kind), for a
    noise's ``set_state``."""
    name = expect(state, dict, what).get("bit_generator")
    if name not in BIT_GENERATORS:
        raise ValueError(f"{what}: bit generator must be one of {sorted(BIT_GENERATORS)}, got {name!r}")
    bit_generator = BIT_GENERATORS[name]()
    try:
        bit_generator.state = state  # numpy checks the keys and the integers
    except (TypeError, ValueError, KeyError, OverflowError) as error:
        raise ValueError(f"{what}: bad generator state: {error!r}") from None
    return dict(state)


# ----- schedules -----------------------------------------------------------------------------------------------------
def encode_schedule(value: Any, approximations: list[str], name: str) -> float | str | None:
    """
    A number, a schedule of :mod:`sb3_ddpg_ext.schedules` (its string form) or None. SB3's constant schedules are
    numbers; the Zoo's ``linear_schedule(x)`` is written ``"lin_x"`` (equal up to rounding, noted in
    ``approximations``); any other callable is not representable.
    """
    if value is None or isinstance(value, Schedule):
        return None if value is None else str(value)
    if is_number(value):
        return float(value)
    kind = f"{type(value).__module__}.{type(value).__qualname__}"
    if kind == "stable_baselines3.common.utils.FloatSchedule":
        return encode_schedule(value.value_schedule, approximations, name)
    if kind == "stable_baselines3.common.utils.ConstantSchedule" and is_number(value.val):
        return float(value.val)
    if kind == "rl_zoo3.utils.SimpleLinearSchedule" and is_number(value.initial_value):
        text = str(parse_schedule(f"lin_{float(value.initial_value)!r}"))
        approximations.append(f"{name}: the Zoo's linear_schedule({value.initial_value!r}) as {text!r}")
        return text
    raise NotRepresentableError(f"{name}={value!r} is a callable without a string form (use sb3_ddpg_ext.schedules)")


def decode_schedule(value: Any, what: str) -> Any:
    if value is None or isinstance(value, str):
        return None if value is None else parse_schedule(value)
    if not is_number(value):
        raise TypeError(f"{what} must be a number, a schedule string or null, got {value!r}")
    return value


# ----- safe literal form ---------------------------------------------------------------------------------------------
def _safe_name_of(value: Any) -> str:
    names, _ = safe_tables()
    for name, candidate in names.items():  # the first spelling: nn.ReLU before th.nn.ReLU
        if candidate is value:
            return name
    raise NotRepresentableError(f"{value!r} is not among the safe names (sb3_ddpg_ext.config.SAFE_NAMES)")


def _literal(value: Any) -> str:
    if value is None or isinstance(value, (bool, np.bool_)):
        return repr(None if value is None else bool(value))
    if is_integer(value):
        return repr(int(value))
    if is_number(value):
        if not math.isfinite(float(value)):
            raise NotRepresentableError(f"the non-finite number {value!r}")
        return repr(float(value))
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(_literal(item) for item in value) + "]"
    if isinstance(value, tuple):
        return "(" + "".join(f"{_literal(item)}, " for item in value).rstrip(" ") + ")"
    if isinstance(value, dict):
        if all(isinstance(key, str) and key.isidentifier() and not keyword.iskeyword(key) for key in value):
            return "dict(" + ", ".join(f"{key}={_literal(item)}" for key, item in value.items()) + ")"
        return "{" + ", ".join(f"{_literal(key)}: {_literal(item)}" for key, item in value.items()) + "}"
    if isinstance(value, type):
        return _safe_name_of(value)
    kind = f"{type(value).__module__}.{type(value).__qualname__}"
    if kind == "stable_baselines3.her.goal_selection_strategy.GoalSelectionStrategy":
        return repr(value.name.lower())  # HerReplayBuffer takes its name
    raise NotRepresentableError(f"{value!r} has no safe literal form")


def to_literal(value: dict[str, Any] | None, name: str) -> str | None:
    """
    ``value`` in the form the YAML reader's :func:`~sb3_ddpg_ext.config.safe_eval` parses back to an equal value,
    e.g. ``"dict(net_arch=[64, 64], activation_fn=nn.ReLU)"``.

    :raises NotRepresentableError: for anything outside literals and :data:`~sb3_ddpg_ext.config.SAFE_NAMES`
    """
    if value is None:
        return None
    text = _literal(value)
    if safe_eval(text) != value:
        raise NotRepresentableError(f"{name}: {value!r} does not read back as written ({text})")
    return text


def from_literal(text: Any, what: str) -> dict[str, Any] | None:
    if text is None:
        return None
    if not isinstance(text, str):
        raise TypeError(f"{what} must be a string in the safe literal form, got {text!r}")
    try:
        value = safe_eval(text)
    except ValueError as error:
        raise ValueError(f"{what}: {error}") from None
    if not isinstance(value, dict):
        raise TypeError(f"{what} must be a dict, got {value!r}")
    return value
