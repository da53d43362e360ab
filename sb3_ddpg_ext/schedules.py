"""
Schedules: values as a function of SB3's ``progress_remaining`` (1 at the start of ``learn``, 0 at its end).

Each schedule is a callable ``schedule(progress_remaining) -> float`` (so it works wherever SB3 takes a
``Schedule``, learning rates included) with a string form that :func:`parse_schedule` reads back, in the style of
the RL Zoo's ``"lin_0.001"``:

=============================  ===================================  ==========================================
string                         object                               value
=============================  ===================================  ==========================================
``"0.3"``, ``"const_0.3"``     ``ConstantSchedule(0.3)``            0.3 throughout
``"lin_0.3"``                  ``LinearSchedule(0.3)``              0.3 to 0, linearly (the Zoo's meaning)
``"lin_0.3_0.05"``             ``LinearSchedule(0.3, floor=0.05)``  0.3 to 0.05
``"lin_0.3_0.05_0.5"``         ``LinearSchedule(0.3, 0.05, 0.5)``   0.3 to 0.05 over the first half, then 0.05
``"exp_0.3_0.01"``             ``ExponentialSchedule(0.3, 0.01)``   0.3 to 0.01 geometrically
``"cos_0.3"``                  ``CosineSchedule(0.3)``              0.3 to 0 along a half cosine
``"pw_1:0.3_0.5:0.1_0:0.05"``  ``PiecewiseLinearSchedule(...)``     through (1, 0.3), (0.5, 0.1), (0, 0.05)
=============================  ===================================  ==========================================

The *floor* of each schedule is the value it decays to and never goes below; ``end_fraction`` is the fraction of
training (counted from the start) over which the decay happens, after which the value stays at the floor (as in
SB3's ``get_linear_fn``). ``str(schedule)`` gives the string form and ``parse_schedule(str(schedule)) == schedule``.

As exploration-noise schedules (:class:`sb3_ddpg_ext.DDPG`'s ``noise_schedule``) the values multiply the noise's
``sigma``: ``"lin_1_0.1"`` shrinks the noise from its full size to a tenth.
"""

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import Any, cast

import numpy as np

from sb3_ddpg_ext.common.validation import check_float, is_number

__all__ = [
    "ConstantSchedule",
    "CosineSchedule",
    "ExponentialSchedule",
    "LinearSchedule",
    "PiecewiseLinearSchedule",
    "Schedule",
    "parse_schedule",
]


def _fmt(value: float) -> str:
    """Shortest string that reads back as the same float (``repr``); integral values as ``1``, not ``1.0``."""
    return str(int(value)) if float(value).is_integer() and abs(value) < 1e15 else repr(float(value))


def _as_number(name: str, value: Any) -> float:
    """A finite, non-negative number (NumPy scalars accepted, booleans refused) as a Python float."""
    return check_float(name, value, low=0.0)


def _clip_progress(progress_remaining: float) -> float:
    # SB3's progress can step slightly below 0 with several envs (num_timesteps overshoots the total)
    return min(1.0, max(0.0, float(progress_remaining)))


class Schedule(ABC):
    """
    Base class of the schedules: a callable of SB3's ``progress_remaining`` with a string form.

    Subclasses implement :meth:`value` and :meth:`__str__`; equality compares the string forms.
    """

    def __call__(self, progress_remaining: float) -> float:
        """
        :param progress_remaining: SB3's progress remaining, 1 at the start of training and 0 at its end (values
            outside [0, 1] are clipped)
        :return: the scheduled value
        """
        return self.value(_clip_progress(progress_remaining))

    @abstractmethod
    def value(self, progress_remaining: float) -> float:
        """
        :param progress_remaining: progress remaining in [0, 1]
        :return: the scheduled value
        """

    @abstractmethod
    def __str__(self) -> str: ...

    def __repr__(self) -> str:
        # Valid Python that rebuilds the schedule, and shows its string form
        return f"parse_schedule({str(self)!r})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Schedule) and type(self) is type(other) and str(self) == str(other)

    def __hash__(self) -> int:
        return hash((type(self).__name__, str(self)))


class ConstantSchedule(Schedule):
    """
    The same value throughout (string ``"const_<value>"``; a bare number also parses to it).

    :param value: the value
    :param floor: lower bound; for a constant it only has to be at most ``value`` (kept so every schedule has one)
    """

    def __init__(self, value: float, floor: float = 0.0):
        self.start = _as_number("value", value)
        self.floor = _as_number("floor", floor)
        if self.floor > self.start:
            raise ValueError(f"floor={self.floor} is above the schedule's value {self.start}")

    def value(self, progress_remaining: float) -> float:
        return self.start

    def __str__(self) -> str:
        return f"const_{_fmt(self.start)}" + (f"_{_fmt(self.floor)}" if self.floor else "")


class _DecaySchedule(Schedule):
    """
    From ``start`` at progress 1 down to ``floor``, reached after ``end_fraction`` of training and kept after.

    :param start: value at the start of training (progress_remaining = 1)
    :param floor: final value, reached after ``end_fraction`` of training; the value never goes below it
    :param end_fraction: fraction of training over which the value decays, in (0, 1]
    """

    prefix: str

    def __init__(self, start: float, floor: float = 0.0, end_fraction: float = 1.0):
        self.start = _as_number("start", start)
        self.floor = _as_number("floor", floor)
        if self.floor > self.start:
            raise ValueError(f"floor={self.floor} is above the start value {self.start}: a schedule decays")
        self.end_fraction = check_float("end_fraction", end_fraction, low=0.0, high=1.0, low_open=True)

    def _elapsed(self, progress_remaining: float) -> float:
        """Fraction of the decay done, in [0, 1]."""
        return min(1.0, (1.0 - progress_remaining) / self.end_fraction)

    def __str__(self) -> str:
        parts = [self.prefix, _fmt(self.start)]
        if self.floor or self.end_fraction != 1.0:
            parts.append(_fmt(self.floor))
        if self.end_fraction != 1.0:
            parts.append(_fmt(self.end_fraction))
        return "_".join(parts)


class LinearSchedule(_DecaySchedule):
    """
    Linear decay from ``start`` to ``floor`` (strings ``"lin_<start>[_<floor>[_<end_fraction>]]"``).

    ``"lin_0.3"`` is the RL Zoo's linear schedule, ``0.3 * progress_remaining``.

    :param start: value at the start of training (progress_remaining = 1)
    :param floor: final value, reached after ``end_fraction`` of training
    :param end_fraction: fraction of training over which the value decays, in (0, 1]
    """

    prefix = "lin"

    def value(self, progress_remaining: float) -> float:
        return self.start + (self.floor - self.start) * self._elapsed(progress_remaining)


class ExponentialSchedule(_DecaySchedule):
    """
    Geometric decay from ``start`` to ``floor`` (strings ``"exp_<start>_<floor>[_<end_fraction>]"``).

    The value is ``start * (floor / start) ** elapsed``: it falls by the same factor in each equal stretch of
    training. An exponential never reaches 0, so ``floor`` must be positive.

    :param start: value at the start of training (progress_remaining = 1)
    :param floor: final value (> 0), reached after ``end_fraction`` of training
    :param end_fraction: fraction of training over which the value decays, in (0, 1]
    """

    prefix = "exp"

    def __init__(self, start: float, floor: float, end_fraction: float = 1.0):
        super().__init__(start, floor, end_fraction)
        if self.floor <= 0:
            raise ValueError(
                f"an exponential schedule needs a positive floor (it never reaches 0), got floor={self.floor}; "
                f"write e.g. 'exp_{_fmt(self.start)}_{_fmt(self.start / 100)}' for a decay to 1% of the start"
            )

    def value(self, progress_remaining: float) -> float:
        return self.start * (self.floor / self.start) ** self._elapsed(progress_remaining)

    def __str__(self) -> str:  # the floor is always written
        parts = [self.prefix, _fmt(self.start), _fmt(self.floor)]
        if self.end_fraction != 1.0:
            parts.append(_fmt(self.end_fraction))
        return "_".join(parts)


class CosineSchedule(_DecaySchedule):
    """
    Half-cosine decay from ``start`` to ``floor`` (strings ``"cos_<start>[_<floor>[_<end_fraction>]]"``).

    The value is ``floor + (start - floor) * (1 + cos(pi * elapsed)) / 2``: flat at the start and at the end,
    steepest in the middle (Loshchilov and Hutter's SGDR without restarts).

    :param start: value at the start of training (progress_remaining = 1)
    :param floor: final value, reached after ``end_fraction`` of training
    :param end_fraction: fraction of training over which the value decays, in (0, 1]
    """

    prefix = "cos"

    def value(self, progress_remaining: float) -> float:
        elapsed = self._elapsed(progress_remaining)
        return self.floor + (self.start - self.floor) * 0.5 * (1.0 + math.cos(math.pi * elapsed))


class PiecewiseLinearSchedule(Schedule):
    """
    Linear interpolation between points ``(progress_remaining, value)``, constant beyond the first and last point.

    String form ``"pw_<p1>:<v1>_<p2>:<v2>_..."``, optionally ending in a bare number, the floor:
    ``"pw_1:0.3_0.5:0.1_0:0.05"`` goes from 0.3 to 0.1 over the first half of training, then to 0.05.

    :param points: pairs ``(progress_remaining, value)``, progress in [0, 1]; any order, no progress repeated
    :param floor: lower bound on the value (values below it are raised to it); must not be above the value at
        progress 1
    """

    def __init__(self, points: Sequence[tuple[float, float]], floor: float = 0.0):
        try:
            given = [(p, v) for p, v in points]
        except (TypeError, ValueError) as error:
            raise TypeError(f"points must be (progress_remaining, value) pairs, got {points!r}") from error
        if not given:
            raise ValueError("a piecewise-linear schedule needs at least one (progress_remaining, value) point")
        pairs = []
        for p, v in given:
            progress = check_float(f"progress_remaining of the point {(p, v)}", p, low=0.0, high=1.0)
            pairs.append((progress, _as_number(f"value at progress_remaining={progress:g}", v)))
        pairs.sort(key=lambda pv: pv[0])
        progresses = [p for p, _ in pairs]
        if len(set(progresses)) != len(progresses):
            raise ValueError(f"progress_remaining values must not repeat, got {progresses}")
        self.points = pairs
        self.floor = _as_number("floor", floor)
        start = self._interpolate(1.0)
        if self.floor > start:
            raise ValueError(f"floor={self.floor} is above the start value {start}")
        self.start = start

    def _interpolate(self, progress_remaining: float) -> float:
        progresses, values = zip(*self.points)
        return float(np.interp(progress_remaining, progresses, values))

    def value(self, progress_remaining: float) -> float:
        return max(self.floor, self._interpolate(progress_remaining))

    def __str__(self) -> str:
        # Written from progress 1 down to 0, the order in which training goes through them
        text = "pw_" + "_".join(f"{_fmt(p)}:{_fmt(v)}" for p, v in reversed(self.points))
        return text + (f"_{_fmt(self.floor)}" if self.floor else "")


_PREFIXES = {"const": ConstantSchedule, "lin": LinearSchedule, "exp": ExponentialSchedule, "cos": CosineSchedule}
_FORMS = (
    "a number, 'const_<v>', 'lin_<start>[_<floor>[_<end_fraction>]]', 'exp_<start>_<floor>[_<end_fraction>]', "
    "'cos_<start>[_<floor>[_<end_fraction>]]' or 'pw_<p>:<v>_<p>:<v>..[_<floor>]'"
)


def _parse_string(text: str) -> Schedule:
    stripped = text.strip()
    try:
        number = float(stripped)
    except ValueError:
        number = None
    if number is not None:
        try:
            return ConstantSchedule(number)
        except ValueError as error:
            raise ValueError(f"bad schedule {text!r}: {error}") from error
    head, _, rest = stripped.partition("_")
    tokens = rest.split("_") if rest else []
    try:
        if head == "pw":
            points, floor = [], 0.0
            for i, token in enumerate(tokens):
                if ":" in token:
                    p, v = token.split(":")
                    points.append((float(p), float(v)))
                elif i == len(tokens) - 1:
                    floor = float(token)
                else:
                    raise ValueError(f"expected '<progress>:<value>', got {token!r}")
            return PiecewiseLinearSchedule(points, floor=floor)
        if head in _PREFIXES and tokens:
            numbers = [float(token) for token in tokens]
            max_args = 2 if head == "const" else 3
            if len(numbers) > max_args:
                raise ValueError(f"'{head}_' takes at most {max_args} numbers, got {len(numbers)}")
            return _PREFIXES[head](*numbers)
    except (TypeError, ValueError) as error:
        raise ValueError(f"bad schedule {text!r}: {error}; expected {_FORMS}") from error
    raise ValueError(f"unknown schedule {text!r}: expected {_FORMS}")


def parse_schedule(value: "float | str | Schedule | Callable[[float], float]") -> "Schedule | Callable[[float], float]":
    """
    Turn a number, a Zoo-style string, a schedule object or a callable into a schedule.

    Used for ``DDPG(noise_schedule=...)`` and by the YAML reader for ``noise_schedule`` and learning rates.

    :param value: a non-negative number (a constant), a string such as ``"lin_0.3"``, ``"exp_0.3_0.01"``,
        ``"cos_0.3"`` or ``"pw_1:0.3_0.5:0.1_0:0.05"`` (see the module's documentation), a :class:`Schedule`, or any
        callable of ``progress_remaining``
    :return: a :class:`Schedule` (for numbers and strings; schedule objects are returned as given) or the callable
        as given
    :raises ValueError: for an unknown or malformed string (the message names it) or an out-of-range number
    :raises TypeError: for anything else
    """
    if isinstance(value, Schedule):
        return value
    if isinstance(value, str):
        return _parse_string(value)
    if is_number(value):
        return ConstantSchedule(cast(float, value))
    if callable(value):
        return value
    raise TypeError(f"a schedule must be a number, a string such as 'lin_0.3', or a callable; got {value!r}")
