"""Argument checks shared by the whole package: one error policy and one message form.

* ``TypeError`` when a value has the wrong type, ``ValueError`` when it has the right type and a
  wrong value (out of range, not one of the choices).
* Every message names the argument and shows the value: ``"<name> must be <what>, got <value>"``.
* numpy scalars count as the Python type they hold: ``np.int64(3)`` is an int, ``np.float32(0.2)``
  a float, ``np.bool_(True)`` a bool. Booleans are never ints or floats here (``True`` is not a
  count), and ints are accepted wherever a float is.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Collection
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")

#: Longest value representation quoted in a message (a 5,000-character string is shown cut).
MAX_SHOWN = 80


def show(value: Any) -> str:
    """``repr(value)``, cut to :data:`MAX_SHOWN` characters."""
    try:
        text = repr(value)
    except Exception:  # a broken __repr__ must not hide the real error
        text = f"<{type(value).__name__} object>"
    return text if len(text) <= MAX_SHOWN else text[: MAX_SHOWN - 5] + "...'" + f" ({len(text)} chars)"


def is_bool(value: Any) -> bool:
    """Whether ``value`` is a Python or numpy boolean."""
    return isinstance(value, (bool, np.bool_))


def is_int(value: Any) -> bool:
    """Whether ``value`` is a Python or numpy integer (booleans and ``np.timedelta64`` excluded)."""
    return isinstance(value, (int, np.integer)) and not is_bool(value) and not isinstance(value, np.timedelta64)


def is_real(value: Any) -> bool:
    """Whether ``value`` is a real number: an int or a float, Python or numpy (booleans and ``np.timedelta64``
    excluded)."""
    return (
        isinstance(value, (numbers.Real, np.integer, np.floating))
        and not is_bool(value)
        and not isinstance(value, np.timedelta64)
    )


def _bounds_text(minimum: float | None, maximum: float | None, min_open: bool, max_open: bool) -> str:
    parts = []
    if minimum is not None:
        parts.append(
            f"{'>' if min_open else '>='} {minimum:g}"
            if isinstance(minimum, float)
            else f"{'>' if min_open else '>='} {minimum}"
        )
    if maximum is not None:
        parts.append(
            f"{'<' if max_open else '<='} {maximum:g}"
            if isinstance(maximum, float)
            else f"{'<' if max_open else '<='} {maximum}"
        )
    return " and ".join(parts)


def check_int(name: str, value: Any, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """``value`` as a Python int; ``TypeError`` unless it is an integer, ``ValueError`` out of range."""
    bounds = _bounds_text(minimum, maximum, False, False)
    what = "an int" + (f" {bounds}" if bounds else "")
    if not is_int(value):
        raise TypeError(f"{name} must be {what}, got {show(value)}")
    v = int(value)
    if (minimum is not None and v < minimum) or (maximum is not None and v > maximum):
        raise ValueError(f"{name} must be {what}, got {show(v)}")
    return v


def check_float(
    name: str,
    value: Any,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    min_open: bool = False,
    max_open: bool = False,
) -> float:
    """``value`` as a finite Python float (ints accepted); ``TypeError`` unless real, else ``ValueError``
    when non-finite or outside ``[minimum, maximum]`` (open ends with ``min_open`` / ``max_open``)."""
    bounds = _bounds_text(minimum, maximum, min_open, max_open)
    what = "a finite number" + (f" {bounds}" if bounds else "")
    if not is_real(value):
        raise TypeError(f"{name} must be {what}, got {show(value)}")
    try:
        v = float(value)
    except OverflowError:  # an int too large for a float
        raise ValueError(f"{name} must be {what}, got an integer of {len(str(abs(int(value))))} digits") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be {what}, got {show(value)}")
    low_bad = minimum is not None and (v <= minimum if min_open else v < minimum)
    high_bad = maximum is not None and (v >= maximum if max_open else v > maximum)
    if low_bad or high_bad:
        raise ValueError(f"{name} must be {what}, got {show(value)}")
    return v


def check_bool(name: str, value: Any) -> bool:
    """``value`` as a Python bool; ``TypeError`` for anything but a (numpy) boolean."""
    if not is_bool(value):
        raise TypeError(f"{name} must be a bool, got {show(value)}")
    return bool(value)


def check_str(name: str, value: Any) -> str:
    """``value`` itself; ``TypeError`` unless it is a string."""
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a string, got {show(value)}")
    return value


def check_choice(name: str, value: T, choices: Collection[T]) -> T:
    """``value`` itself if it is one of ``choices``; else ``TypeError`` (wrong type) or ``ValueError``."""
    kinds = {type(c) for c in choices}
    listed = ", ".join(show(c) for c in choices)
    if kinds == {str} and not isinstance(value, str):
        raise TypeError(f"{name} must be one of {listed}, got {show(value)}")
    try:
        known = value in choices
    except TypeError:  # unhashable value against a set or dict
        known = False
    if not known:
        raise ValueError(f"{name} must be one of {listed}, got {show(value)}")
    return value


def check_optional_int(name: str, value: Any, *, minimum: int | None = None, maximum: int | None = None) -> int | None:
    """``None``, or :func:`check_int` of ``value``."""
    return None if value is None else check_int(name, value, minimum=minimum, maximum=maximum)
