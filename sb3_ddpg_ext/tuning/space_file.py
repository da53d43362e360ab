"""
The space file: the default search space (:mod:`sb3_ddpg_ext.config.space`) narrowed, widened or fixed from a YAML
file read by the package's safe reader (:func:`sb3_ddpg_ext.config.load_hyperparams_file`: PyYAML's safe loader, no
Python tags, nothing evaluated), and checked against the entry trials start from. The format is documented in
:mod:`sb3_ddpg_ext.config.space`.
"""

import os
from collections.abc import Mapping
from typing import Any

from sb3_ddpg_ext.config import EntryConfig, HyperparamsError, load_hyperparams_file
from sb3_ddpg_ext.config.space import (
    COLORED_DIMENSIONS,
    COLORED_NOISE_TYPE,
    HER_DIMENSIONS,
    INT_KEYS,
    NOT_SEARCHABLE,
    SCHEDULE_KINDS,
    SPEC_KEYS,
    TD3_DIMENSIONS,
    Dimension,
    SearchSpace,
    arch_name,
    default_dimensions,
    uses_her,
    with_colored_noise,
)

__all__ = ["load_space"]


def _numeric(name: str, spec: Mapping[str, Any], old: Dimension | None, where: str) -> Dimension:
    low = spec.get("low", old.low if old is not None and old.kind in ("float", "int") else None)
    high = spec.get("high", old.high if old is not None and old.kind in ("float", "int") else None)
    log = spec.get("log", old.log if old is not None and old.kind in ("float", "int") else False)
    if low is None or high is None:
        raise HyperparamsError("a numeric dimension needs both low and high", file=where, key=name)
    for bound in (low, high):
        if type(bound) not in (int, float) or bound != bound or bound in (float("inf"), float("-inf")):
            raise HyperparamsError(f"bounds must be finite numbers, got {bound!r}", file=where, key=name)
    if type(log) is not bool:
        raise HyperparamsError(f"log must be true or false, got {log!r}", file=where, key=name)
    is_int = name in INT_KEYS or (old is None and type(low) is int and type(high) is int)
    if is_int and not (float(low).is_integer() and float(high).is_integer()):
        raise HyperparamsError(
            f"{name} is an integer: give integer bounds, got {low!r}, {high!r}", file=where, key=name
        )
    if not low < high:
        raise HyperparamsError(f"low must be below high, got {low!r} and {high!r}", file=where, key=name)
    if log and low <= 0:
        raise HyperparamsError(f"a log scale needs low > 0, got {low!r}", file=where, key=name)
    when = old.when if old is not None else None
    if is_int:
        return Dimension(name, "int", int(low), int(high), log=log, when=when)
    return Dimension(name, "float", float(low), float(high), log=log, when=when)


def _categorical(name: str, choices: Any, old: Dimension | None, where: str) -> Dimension:
    if not isinstance(choices, list) or not choices:
        raise HyperparamsError(f"choices must be a non-empty list, got {choices!r}", file=where, key=name)
    try:
        if name == "net_arch":
            stored = [arch_name(c) for c in choices]
        else:
            stored = list(choices)
            for choice in stored:
                if choice is not None and type(choice) not in (bool, int, float, str):
                    raise ValueError(f"choices are numbers, strings, booleans or null, got {choice!r}")
            if name == "noise_schedule":
                for choice in stored:
                    if choice not in SCHEDULE_KINDS:
                        raise ValueError(f"noise_schedule choices are {list(SCHEDULE_KINDS)}, got {choice!r}")
    except ValueError as error:
        raise HyperparamsError(str(error), file=where, key=name) from None
    if len(set(map(repr, stored))) != len(stored):
        raise HyperparamsError(f"choices repeat a value: {choices!r}", file=where, key=name)
    return Dimension(name, "categorical", choices=tuple(stored), when=old.when if old is not None else None)


def load_space(
    path: "str | os.PathLike[str] | None" = None, config: EntryConfig | None = None, her: bool | None = None
) -> SearchSpace:
    """
    The default space changed by a space file, and checked against the entry trials start from.

    :param path: the space file (YAML; see the module's documentation), or None for the default space
    :param config: the entry trials start from: every bound and choice is tried on it (None: not checked)
    :param her: include HER's dimensions (default: when the entry uses ``HerReplayBuffer``)
    :return: the space
    :raises HyperparamsError: for a malformed file or a value the entry's checks refuse (naming the file and key)
    """
    her = uses_her(config) if her is None else her
    dims = {d.name: d for d in default_dimensions()}
    if not her:
        for name in HER_DIMENSIONS:
            dims.pop(name)
    # TD3's options and colored noise are off unless the file names them ({}: their default range)
    optional = {name: dims.pop(name) for name in (*TD3_DIMENSIONS, *COLORED_DIMENSIONS)}
    fixed: list[str] = []
    where = None if path is None else str(path)
    changes = {} if path is None else load_hyperparams_file(path)
    for name, spec in changes.items():
        if name in NOT_SEARCHABLE:
            raise HyperparamsError(f"cannot be searched: {NOT_SEARCHABLE[name]}", file=where, key=name)
        if name in optional and name not in dims:
            dims[name] = optional[name]
            if not spec:
                continue
        unknown = sorted(set(spec) - set(SPEC_KEYS))
        if unknown:
            raise HyperparamsError(f"unknown settings {unknown}: expected {list(SPEC_KEYS)}", file=where, key=name)
        old = dims.get(name)
        if "fixed" in spec:
            if spec["fixed"] is not True or len(spec) > 1:
                raise HyperparamsError("write 'fixed: true' alone to keep the entry's value", file=where, key=name)
            if old is None:
                raise HyperparamsError("not a dimension of the default space: nothing to fix", file=where, key=name)
            dims.pop(name)
            fixed.append(name)
        elif "choices" in spec:
            if set(spec) - {"choices"}:
                raise HyperparamsError("choices cannot be combined with low, high or log", file=where, key=name)
            dims[name] = _categorical(name, spec["choices"], old, where or "")
        elif spec:
            if name in ("net_arch", "noise_schedule", "noise_type", "goal_selection_strategy"):
                raise HyperparamsError("give choices for this dimension", file=where, key=name)
            dims[name] = _numeric(name, spec, old, where or "")
    if "noise_beta" in dims:
        _colored_noise_type(dims, changes, config, where)
    # A dimension copying or conditioned on one that is not searched is not searched either
    for name, dim in list(dims.items()):
        if (dim.same_as is not None and dim.same_as not in dims) or (dim.when is not None and dim.when[0] not in dims):
            dims.pop(name)
    if "noise_floor" in dims and "exponential" in dims.get("noise_schedule", Dimension("", "")).choices:
        if (dims["noise_floor"].low or 0) <= 0:
            raise HyperparamsError(
                "an exponential noise schedule needs a floor above 0: raise noise_floor's low",
                file=where,
                key="noise_floor",
            )
    space = SearchSpace(tuple(dims.values()), tuple(fixed), where)
    if config is not None:
        _probe(space, config, where)
    return space


def _colored_noise_type(
    dims: dict[str, Dimension], changes: Mapping[str, Any], config: EntryConfig | None, where: str | None
) -> None:
    """``noise_beta`` is searched: ``noise_type`` must be able to be colored (its default choices gain it)."""
    beta = dims["noise_beta"]
    if "noise_type" in dims:
        if COLORED_NOISE_TYPE in dims["noise_type"].choices:
            return
        if "noise_type" in changes:
            raise HyperparamsError(
                f"noise_beta is sampled for noise_type {COLORED_NOISE_TYPE!r} only: add it to noise_type's choices",
                file=where,
                key="noise_beta",
            )
        dims["noise_type"] = with_colored_noise(dims["noise_type"])
    elif config is not None:  # noise_type fixed to the entry's
        if config.noise_type != COLORED_NOISE_TYPE:
            raise HyperparamsError(
                f"noise_beta is searched for noise_type {COLORED_NOISE_TYPE!r} only, and noise_type is fixed to the "
                f"entry's {config.noise_type!r}",
                file=where,
                key="noise_beta",
            )
        dims["noise_beta"] = Dimension(beta.name, beta.kind, beta.low, beta.high, log=beta.log)  # every trial


def _probe(space: SearchSpace, config: EntryConfig, where: str | None) -> None:
    """Try every bound and choice of each dimension on the entry (the others at their first value)."""
    first: dict[str, Any] = {}
    for dim in space.dimensions:
        if dim.kind == "same" or (dim.when is not None and first.get(dim.when[0]) not in dim.when[1]):
            continue
        first[dim.name] = dim.low if dim.kind in ("float", "int") else dim.choices[0]
    # Each value alone first (the error names its own key), then with the other dimensions at their first value
    for alone in (True, False):
        _probe_values(space, config, where, {} if alone else first)


def _condition_values(space: SearchSpace, when: tuple[str, tuple[Any, ...]]) -> list[Any]:
    """:return: the values of ``when[0]`` in ``space`` (not the default space's) under which ``when`` holds"""
    if when[0] not in space:
        return []
    parent = space[when[0]]
    if parent.kind == "categorical":
        return [choice for choice in parent.choices if choice in when[1]]
    if parent.kind in ("float", "int"):
        return [value for value in when[1] if parent.low is not None and parent.low <= value <= (parent.high or 0)]
    return []


def _probe_values(space: SearchSpace, config: EntryConfig, where: str | None, first: dict[str, Any]) -> None:
    for dim in space.dimensions:
        if dim.kind == "same":
            continue
        values = [dim.low, dim.high] if dim.kind in ("float", "int") else list(dim.choices)
        condition = None if dim.when is None else _condition_values(space, dim.when)
        if condition == []:  # the space never samples this dimension: nothing to try
            continue
        for value in values:
            params = {**first, dim.name: value}
            if dim.when is not None and condition and params.get(dim.when[0]) not in dim.when[1]:
                params[dim.when[0]] = condition[0]  # a value of this space's own that samples the dimension
            for other in space.dimensions:  # what a trial with this value samples too (noise_beta for colored)
                if other.when is not None and other.name not in params and params.get(other.when[0]) in other.when[1]:
                    params[other.name] = other.low if other.kind in ("float", "int") else other.choices[0]
            try:
                config.with_overrides(space.to_overrides(params, config.hyperparams))
            except HyperparamsError as error:
                raise HyperparamsError(
                    f"the search space's value {value!r} is refused by the entry's checks: {error}",
                    file=where or "the default search space",
                    key=dim.name,
                ) from None
