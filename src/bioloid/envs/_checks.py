"""The environments' checks of their arguments and actions: each refuses with a one-line
:class:`~bioloid.errors.InputError` that names the value and what was expected."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from bioloid.errors import InputError
from bioloid.units import FloatArray

#: A (low, high) range of a randomised option.
Range = tuple[float, float]


def value_range(name: str, value: Any, low: float, high: float, *, closed: bool) -> Range:
    """A fixed value or a (low, high) pair as a range within [low, high] (``closed``) or
    [low, high)."""
    if isinstance(value, bool) or value is None:
        raise InputError(f"{name} must be a number or a (low, high) pair, got {value!r}")
    try:
        lo, hi = (float(value), float(value)) if np.ndim(value) == 0 else map(float, value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number or a (low, high) pair, got {value!r}") from None
    below = hi <= high if closed else hi < high
    if not (math.isfinite(lo) and math.isfinite(hi) and low <= lo <= hi and below):
        op = "<=" if closed else "<"
        raise InputError(f"{name} must satisfy {low:g} <= low <= high {op} {high:g}, got {value!r}")
    return (lo, hi)


def checked_action(action: Any, size: int, what: str) -> FloatArray:
    """``action`` as a flat float array of ``size`` finite ``what`` (named in the error)."""
    a: FloatArray = np.asarray(action, dtype=np.float64).reshape(-1)
    if a.size != size:
        raise InputError(f"action must have {size} {what}, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"action must be finite, got {a.tolist()}")
    return a
