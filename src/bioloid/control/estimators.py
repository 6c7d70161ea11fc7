"""State estimators for the sampled-data balance controllers.

:class:`KalmanFilter` is the steady-state (constant-gain) discrete Kalman filter of a
linear model ``x⁺ = A·x + B·u + w``, ``y = C·x + v`` in predictor–corrector form. The gain
comes from the discrete algebraic Riccati equation of the dual problem (scipy), so the
filter costs two matrix–vector products a sample.

The measurement noise of a quantiser is the variance of a uniform rounding error,
``step² / 12`` (:func:`quantization_variance`): this is how the 0.293° encoders and the
10 °/s gyroscope enter the design.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from bioloid.errors import InputError

FloatArray = NDArray[np.float64]


def quantization_variance(step: float) -> float:
    """Variance of the rounding error of a quantiser of step ``step``: step²/12."""
    if not (np.isfinite(step) and step >= 0):
        raise InputError(f"quantiser step must be a finite number >= 0, got {step!r}")
    return float(step) ** 2 / 12.0


@dataclass(frozen=True)
class KalmanGain:
    """A steady-state Kalman design.

    Attributes
    ----------
    L
        Corrector gain (m × p): x̂ ← x̂⁻ + L·(y − C·x̂⁻).
    P
        Steady-state a-priori error covariance (m × m).
    """

    L: FloatArray
    P: FloatArray


def kalman_gain(A: ArrayLike, C: ArrayLike, Qn: ArrayLike, Rn: ArrayLike) -> KalmanGain:
    """Steady-state gain of the discrete Kalman filter (dual DARE).

    Parameters
    ----------
    A, C
        Discrete state and output matrices.
    Qn, Rn
        Process and measurement noise covariances (positive semi-definite / definite).
    """
    a = np.asarray(A, dtype=float)
    c = np.asarray(C, dtype=float)
    qn = np.asarray(Qn, dtype=float)
    rn = np.asarray(Rn, dtype=float)
    m, p = a.shape[0], c.shape[0]
    if a.shape != (m, m) or c.shape != (p, m) or qn.shape != (m, m) or rn.shape != (p, p):
        raise InputError(
            f"Kalman design: A {a.shape}, C {c.shape}, Qn {qn.shape}, Rn {rn.shape} "
            f"do not fit a model of {m} states and {p} outputs"
        )
    if np.linalg.eigvalsh(rn).min() <= 0:
        raise InputError("Kalman design: the measurement noise covariance Rn must be positive")
    try:
        pm = scipy.linalg.solve_discrete_are(a.T, c.T, qn, rn)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise InputError(f"Kalman design has no stabilising solution: {exc}") from None
    gain = pm @ c.T @ np.linalg.inv(c @ pm @ c.T + rn)
    return KalmanGain(L=np.asarray(gain), P=np.asarray(pm))


class KalmanFilter:
    """Constant-gain discrete Kalman filter (predict with the last input, then correct).

    Parameters
    ----------
    A, B, C
        The discrete model.
    L
        Corrector gain (from :func:`kalman_gain`).
    x0
        Initial estimate (default zeros).
    """

    def __init__(
        self, A: ArrayLike, B: ArrayLike, C: ArrayLike, L: ArrayLike, x0: ArrayLike | None = None
    ) -> None:
        self.A = np.asarray(A, dtype=float)
        self.B = np.asarray(B, dtype=float)
        self.C = np.asarray(C, dtype=float)
        self.L = np.asarray(L, dtype=float)
        m = self.A.shape[0]
        self._x0 = np.zeros(m) if x0 is None else np.asarray(x0, dtype=float).reshape(m)
        self.x = self._x0.copy()
        self._started = False

    def reset(self, x0: ArrayLike | None = None) -> None:
        """Restart from ``x0`` (default the constructor's); the first update only corrects."""
        self.x = self._x0.copy() if x0 is None else np.asarray(x0, dtype=float).copy()
        self._started = False

    def update(self, y: ArrayLike, u_prev: ArrayLike) -> FloatArray:
        """Predict with the input held since the last sample, correct with ``y``; the estimate."""
        if self._started:
            self.x = self.A @ self.x + self.B @ np.asarray(u_prev, dtype=float)
        self._started = True
        innovation = np.asarray(y, dtype=float) - self.C @ self.x
        self.x = self.x + self.L @ innovation
        return self.x.copy()
