"""
The one copy of the package's argument checks: the constructor, ``DDPG.load``, the YAML reader and the noise classes
all call these.

Rules, the same everywhere:

* NumPy scalars (``np.float32(0.005)``, ``np.int64(256)``) are accepted wherever Python numbers are, and returned as
  Python ``int``/``float`` (SB3 itself does not always accept NumPy scalars);
* booleans are refused where a number is meant (``tau=True`` is an error, although ``True == 1``);
* a value of the wrong type raises ``TypeError``, a value out of range ``ValueError``, both with one message style:
  ``"<name> must be <what>, got <value>"``.

The YAML reader (:mod:`sb3_ddpg_ext.config`) catches these errors and adds the file, the entry and the key.
"""

import math
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

import numpy as np

__all__ = [
    "check_bool",
    "check_choice",
    "check_float",
    "check_int",
    "check_learning_rate",
    "check_seed",
    "is_integer",
    "is_number",
]

T = TypeVar("T")


def is_number(value: Any) -> bool:
    """:return: whether ``value`` is a real number (Python or NumPy), booleans excluded"""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def is_integer(value: Any) -> bool:
    """:return: whether ``value`` is an integer (Python or NumPy), booleans excluded"""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _range_text(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    if low is not None and high is not None:
        return f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    if low is not None:
        if low == 0:
            return "positive" if low_open else "non-negative"
        return f"{'>' if low_open else '>='} {low:g}"
    if high is not None:
        return f"{'<' if high_open else '<='} {high:g}"
    return "finite"


def check_float(
    name: str,
    value: Any,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """
    A finite real number within bounds.

    :param name: the argument's name, for the message
    :param value: the value
    :param low: lower bound (None: none)
    :param high: upper bound (None: none)
    :param low_open: exclude ``low`` itself
    :param high_open: exclude ``high`` itself
    :return: the value as a Python float
    :raises TypeError: for a non-number (booleans included)
    :raises ValueError: for a non-finite value or one out of bounds
    """
    what = _range_text(low, high, low_open, high_open)
    if not is_number(value):
        raise TypeError(f"{name} must be a number ({what}), got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be a finite number ({what}), got {number}")
    if low is not None and (number < low or (low_open and number == low)):
        raise ValueError(f"{name} must be {what}, got {number:g}")
    if high is not None and (number > high or (high_open and number == high)):
        raise ValueError(f"{name} must be {what}, got {number:g}")
    return number


def check_int(name: str, value: Any, minimum: int | None = None, maximum: int | None = None) -> int:
    """
    An integer within bounds.

    :param name: the argument's name, for the message
    :param value: the value
    :param minimum: smallest allowed value (None: none)
    :param maximum: largest allowed value (None: none)
    :return: the value as a Python int
    :raises TypeError: for a non-integer (booleans and floats included)
    :raises ValueError: for a value out of bounds
    """
    if not is_integer(value):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    number = int(value)
    if minimum is not None and number < minimum:
        raise ValueError(f"{name} must be at least {minimum}, got {number}")
    if maximum is not None and number > maximum:
        raise ValueError(f"{name} must be at most {maximum}, got {number}")
    return number


def check_bool(name: str, value: Any) -> bool:
    """
    :param name: the argument's name, for the message
    :param value: the value (``True``/``False``, NumPy booleans too)
    :return: the value as a Python bool
    :raises TypeError: for anything else (0 and 1 included)
    """
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def check_choice(name: str, value: T, choices: Iterable[Any]) -> T:
    """
    :param name: the argument's name, for the message
    :param value: the value
    :param choices: the allowed values
    :return: the value
    :raises ValueError: for a value not among the choices
    """
    options = tuple(choices)
    if isinstance(value, (bool, np.bool_)) or value not in options:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, options))}, got {value!r}")
    return value


def check_learning_rate(name: str, value: Any, allow_none: bool = False) -> Any:
    """
    A learning rate: a finite, non-negative number, or a schedule (a callable of ``progress_remaining``) whose values
    at the start and the end of training are.

    :param name: the argument's name, for the message
    :param value: the value
    :param allow_none: accept None (meaning "use ``learning_rate``")
    :return: the value (a number as a Python float, a schedule as given)
    :raises TypeError: for anything else
    :raises ValueError: for a negative or non-finite rate
    """
    if value is None and allow_none:
        return None
    if callable(value) and not is_number(value):
        for progress in (1.0, 0.0):
            rate = value(progress)
            where = f"{name}(progress_remaining={progress:g})"
            if not is_number(rate):
                raise TypeError(f"{name} must be a number or a schedule returning numbers, got {where} = {rate!r}")
            check_float(where, rate, low=0.0)
        return value
    if not is_number(value):
        raise TypeError(f"{name} must be a number or a schedule (a callable of progress_remaining), got {value!r}")
    return check_float(name, value, low=0.0)


def check_seed(name: str, value: Any, allow_none: bool = True) -> int | None:
    """
    :param name: the argument's name, for the message
    :param value: a non-negative integer (or None)
    :return: the seed as a Python int (or None)
    :raises TypeError: for a non-integer
    :raises ValueError: for a negative integer
    """
    if value is None and allow_none:
        return None
    if not is_integer(value):
        raise TypeError(f"{name} must be a non-negative integer{' or None' if allow_none else ''}, got {value!r}")
    return check_int(name, value, minimum=0)


def check_schedule_value(name: str, schedule: Callable[[float], Any], progress_remaining: float) -> float:
    """
    The value of a schedule at one point, checked to be a finite, non-negative number.

    :param name: the schedule's name, for the message
    :param schedule: a callable of ``progress_remaining``
    :param progress_remaining: where to evaluate it
    :return: the value as a Python float
    """
    value = schedule(progress_remaining)
    where = f"{name}(progress_remaining={progress_remaining:g})"
    if not is_number(value):
        raise TypeError(f"{name} must return a number, got {where} = {value!r}")
    return check_float(where, value, low=0.0)
