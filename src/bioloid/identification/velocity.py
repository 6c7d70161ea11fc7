"""Velocity from sampled position: the backward difference of eq. 3.4 and an online filter."""

from __future__ import annotations

import math

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike

from bioloid.errors import InputError
from bioloid.units import FloatArray

__all__ = ["OnlineVelocityFilter", "difference_velocity", "filtered_velocity"]


def _check_ts(ts: float) -> float:
    if not isinstance(ts, (int, float)) or not math.isfinite(ts) or ts <= 0:
        raise InputError(f"sample time must be a positive number of seconds, got {ts!r}")
    return float(ts)


def difference_velocity(theta: ArrayLike, ts: float) -> FloatArray:
    """Eq. 3.4: ``(θ(t) − θ(t−1))/Ts``; the first sample (no predecessor) is 0 (at rest)."""
    th = np.asarray(theta, dtype=float)
    out = np.zeros_like(th)
    out[1:] = np.diff(th) / _check_ts(ts)
    return out


def _coefficients(ts: float, cutoff_hz: float) -> tuple[FloatArray, FloatArray]:
    if not isinstance(cutoff_hz, (int, float)) or not 0 < cutoff_hz < 0.5 / ts:
        raise InputError(f"cutoff must be in (0, {0.5 / ts:g}) Hz, got {cutoff_hz!r}")
    alpha = math.exp(-2.0 * math.pi * cutoff_hz * ts)
    # difference (1 − q⁻¹)/Ts followed by the first-order low-pass (1 − α)/(1 − α q⁻¹)
    b = np.array([1.0 - alpha, -(1.0 - alpha)]) / ts
    a = np.array([1.0, -alpha])
    return b, a


def filtered_velocity(theta: ArrayLike, ts: float, cutoff_hz: float = 10.0) -> FloatArray:
    """Batch form of :class:`OnlineVelocityFilter` (same numbers, sample by sample)."""
    ts = _check_ts(ts)
    th = np.asarray(theta, dtype=float)
    if th.size == 0:
        return th.copy()
    b, a = _coefficients(ts, cutoff_hz)
    zi = np.array([b[1] * th[0]])  # start at rest at the first position
    out, _ = scipy.signal.lfilter(b, a, th, zi=zi)
    return np.asarray(out, dtype=float)


class OnlineVelocityFilter:
    """Causal velocity estimate updated one position sample at a time (as Fig. B.6 online).

    The backward difference of eq. 3.4 smoothed by a first-order low-pass with the given
    cut-off: ``v(t) = α·v(t−1) + (1 − α)·(θ(t) − θ(t−1))/Ts``, ``α = exp(−2π·fc·Ts)``.

    Parameters
    ----------
    ts
        Sample time (s).
    cutoff_hz
        Low-pass cut-off (Hz), below Nyquist.
    """

    def __init__(self, ts: float, cutoff_hz: float = 10.0) -> None:
        self.ts = _check_ts(ts)
        self.cutoff_hz = float(cutoff_hz)
        _, a = _coefficients(self.ts, cutoff_hz)
        self._alpha = -float(a[1])
        self._last: float | None = None
        self._v = 0.0

    def reset(self) -> None:
        """Forget the history (the next sample starts at rest)."""
        self._last = None
        self._v = 0.0

    def update(self, theta: float) -> float:
        """Feed a new position sample (rad); return the velocity estimate (rad/s)."""
        if not math.isfinite(theta):
            raise InputError(f"position sample must be finite, got {theta!r}")
        if self._last is None:
            self._last = theta
            return 0.0
        raw = (theta - self._last) / self.ts
        self._last = theta
        self._v = self._alpha * self._v + (1.0 - self._alpha) * raw
        return self._v

    @property
    def value(self) -> float:
        """The latest estimate (rad/s)."""
        return self._v
