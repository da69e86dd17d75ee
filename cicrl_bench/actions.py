"""Strict checks of single actions: exactly the actions of a ``Discrete`` or ``Box`` space pass.

Used by every lifetime env before its world sees an action. Wrong types raise ``TypeError``, wrong
values ``ValueError``, both naming ``action``; nothing is clipped or coerced (no strings, complex
numbers, booleans or ``np.timedelta64`` taken for numbers). The checks are small picklable objects
whose ``check`` method is the fast path an env calls on every step.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from ._checks import is_int, show


class DiscreteActionCheck:
    """:meth:`check` accepts exactly the actions of a ``Discrete`` space: ints and numpy integer
    scalars or 0-d integer arrays in range, returned as ``np.int64``; ``TypeError`` (other types) or
    ``ValueError`` (out of range) naming ``action`` otherwise."""

    __slots__ = ("high", "low", "space")

    def __init__(self, space: spaces.Discrete):
        self.space = space
        self.low, self.high = int(space.start), int(space.start + space.n)

    def check(self, action: Any) -> np.int64:
        """``action`` as an ``np.int64`` if it is an action of the space; else the error."""
        if type(action) is not int:  # the common case skips the type inspection below
            action = self._integer(action)
        if not self.low <= action < self.high:
            raise ValueError(f"action must be an int in [{self.low}, {self.high}) of {self.space}, got {show(action)}")
        return np.int64(action)

    def _integer(self, action: Any) -> int:
        if isinstance(action, np.ndarray):
            if action.ndim == 0 and action.dtype.kind in "iu":
                return int(action)
        elif is_int(action):
            return int(action)
        raise TypeError(f"action must be an int of {self.space}, got {show(action)}")


class BoxActionCheck:
    """:meth:`check` accepts exactly the actions of a ``Box`` space: real (int or float) arrays of
    its shape within its bounds, returned as a new array of its dtype; ``TypeError`` (strings,
    complex, booleans, objects) or ``ValueError`` (wrong shape, outside the box, NaN) naming
    ``action`` otherwise."""

    __slots__ = ("bounds", "dtype", "shape", "space")

    def __init__(self, space: spaces.Box):
        self.space = space
        self.shape, self.dtype = space.shape, np.dtype(space.dtype)
        self.bounds = list(zip(space.low.ravel().tolist(), space.high.ravel().tolist()))

    def check(self, action: Any) -> np.ndarray:
        """``action`` as a new array of the space's dtype if it is an action of the space; else the error."""
        dtype = self.dtype
        common = type(action) is np.ndarray and action.dtype is dtype  # no type inspection needed
        arr = action.copy() if common else self._real_array(action)
        if arr.shape != self.shape:
            raise ValueError(f"action must have shape {self.shape} of {self.space}, got shape {arr.shape}")
        # Python comparisons beat numpy reductions on a handful of values; NaN fails both. Checked before
        # the cast to the space's dtype, so a value too large for it is refused rather than made inf.
        if not all(lo <= v <= hi for (lo, hi), v in zip(self.bounds, arr.ravel().tolist())):
            raise ValueError(f"action must lie in {self.space} (no NaN), got {show(arr.tolist())}")
        # always a new array: later changes to the caller's array must not reach the observation
        return arr if common else arr.astype(dtype)

    def _real_array(self, action: Any) -> np.ndarray:
        try:
            arr = np.asarray(action)
        except (TypeError, ValueError):  # ragged nesting
            arr = None
        if arr is None or arr.dtype.kind not in "iuf":
            raise TypeError(f"action must be a real array of shape {self.shape} of {self.space}, got {show(action)}")
        return arr


def action_check(space: spaces.Space) -> DiscreteActionCheck | BoxActionCheck:
    """The validator of single actions of ``space`` (picklable; its ``check`` method does the work)."""
    if isinstance(space, spaces.Discrete):
        return DiscreteActionCheck(space)
    if isinstance(space, spaces.Box):
        return BoxActionCheck(space)
    raise TypeError(f"action_space must be Discrete or Box, got {show(space)}")
