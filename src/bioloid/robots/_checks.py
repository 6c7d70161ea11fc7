"""The checks of the robot files' values: each refuses with a :class:`ModelError` that
names where in the file the value is, the value, and what was expected."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from bioloid.errors import ModelError
from bioloid.units import FloatArray


def _positive(where: str, name: str, value: Any) -> float:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise ModelError(f"{where}: {name} must be a finite number, got {value!r}")
    if value <= 0:
        raise ModelError(f"{where}: {name} must be positive, got {value!r}")
    return float(value)


def _number(where: str, name: str, value: Any) -> float:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise ModelError(f"{where}: {name} must be a finite number, got {value!r}")
    return float(value)


def _nonnegative(where: str, name: str, value: Any, unit: str = "") -> float:
    v = _number(where, name, value)
    if v < 0:
        raise ModelError(f"{where}: {name} must be >= 0{unit}, got {value!r}")
    return v


def _vector3(where: str, name: str, value: Any) -> FloatArray:
    ok = isinstance(value, list) and len(value) == 3
    ok = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    if not ok or not all(math.isfinite(v) for v in value):
        raise ModelError(f"{where}: {name} must be 3 finite numbers [x, y, z] (m), got {value!r}")
    return np.asarray(value, dtype=float)


def _table(where: str, data: dict[str, Any], key: str) -> dict[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise ModelError(f"{where}: {key} must be a table [{key}], got {value!r}")
    return value


def _inertia(where: str, value: Any) -> FloatArray:
    try:
        t = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(
            f"{where}: inertia must be a 3x3 matrix of numbers, got {value!r}"
        ) from None
    if t.shape != (3, 3) or not np.all(np.isfinite(t)):
        raise ModelError(f"{where}: inertia must be a finite 3x3 matrix, got {value!r}")
    if not np.allclose(t, t.T, rtol=0, atol=1e-12 + 1e-9 * np.abs(t).max()):
        raise ModelError(f"{where}: inertia must be symmetric, got {t.tolist()}")
    eig = np.linalg.eigvalsh(t)
    if eig.min() <= 0:
        raise ModelError(
            f"{where}: inertia must be positive definite, got eigenvalues {eig.tolist()}"
        )
    a, b, c = eig
    if a + b < c * (1 - 1e-9):
        raise ModelError(
            f"{where}: inertia violates the triangle inequality (principal moments {eig.tolist()})"
        )
    return t
