"""State estimators for the sampled-data balance controllers.

:class:`KalmanFilter` is the steady-state (constant-gain) discrete Kalman filter of a
linear model ``x⁺ = A·x + B·u + w``, ``y = C·x + v`` in predictor–corrector form. The gain
comes from the discrete algebraic Riccati equation of the dual problem (scipy), so the
filter costs two matrix–vector products a sample.

The measurement noise of a quantiser is the variance of a uniform rounding error,
``step² / 12`` (:func:`quantization_variance`): this is how the 0.293° encoders and the
10 °/s gyroscope enter the design.

:class:`CellKalmanFilter` is the time-varying alternative that reads each quantised reading
as the cell it names (an edge crossing, or a truncation to the cell) rather than as white
noise; :func:`truncated_moments` gives the truncated Gaussian's mean and variance it uses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from bioloid.errors import InputError
from bioloid.units import FloatArray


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


_SQRT2 = math.sqrt(2.0)
_INV_SQRT2PI = 1.0 / math.sqrt(2.0 * math.pi)


def _exp_tail(rate: float, width: float) -> tuple[float, float]:
    """Mean and variance, from the near bound, of exp(−rate·t) on [0, width]."""
    lw = rate * width
    if lw > 700:
        return 1.0 / rate, 1.0 / rate**2
    e = math.expm1(lw)
    mean = 1.0 / rate - width / e
    var = 1.0 / rate**2 - width * width * (e + 1.0) / (e * e)
    return mean, max(var, 1e-300)


def truncated_moments(mean: float, std: float, lower: float, upper: float) -> tuple[float, float]:
    """Mean and variance of N(mean, std²) truncated to [lower, upper].

    Where the whole interval lies more than 25 std to one side the density across it is
    replaced by its exponential tail (rate d/std², d the distance to the near bound).
    """
    if not (std > 0 and upper > lower):
        raise InputError(
            f"truncation needs std > 0 and upper > lower, got std {std!r}, [{lower!r}, {upper!r}]"
        )
    alpha = (lower - mean) / std
    beta = (upper - mean) / std
    if alpha >= 25.0:
        m, v = _exp_tail(alpha / std, upper - lower)
        return lower + m, v
    if beta <= -25.0:
        m, v = _exp_tail(-beta / std, upper - lower)
        return upper - m, v
    if alpha > 0:
        z = 0.5 * (math.erfc(alpha / _SQRT2) - math.erfc(beta / _SQRT2))
    elif beta < 0:
        z = 0.5 * (math.erfc(-beta / _SQRT2) - math.erfc(-alpha / _SQRT2))
    else:
        z = 0.5 * (math.erf(beta / _SQRT2) - math.erf(alpha / _SQRT2))
    pa = _INV_SQRT2PI * math.exp(-0.5 * alpha * alpha) if alpha > -40 else 0.0
    pb = _INV_SQRT2PI * math.exp(-0.5 * beta * beta) if beta < 40 else 0.0
    shift = (pa - pb) / z
    var = std * std * max(1.0 + (alpha * pa - beta * pb) / z - shift * shift, 1e-12)
    return min(max(mean + std * shift, lower), upper), var


class CellKalmanFilter:
    """Time-varying Kalman filter for quantised readings: a reading names a cell.

    A quantiser that rounds to steps of Δ says that the true value lies in the cell
    [y − Δ/2, y + Δ/2]; its error is not white noise of variance Δ²/12 (near rest it stays
    the same for seconds). This filter propagates the Gaussian estimate with the model and
    uses each channel's reading as the event it is:

    * the reading changed to the next cell and the channel cannot have moved a whole cell
      in the sample (its reach: the model's motion plus two standard deviations of the
      process noise along it): the truth crossed the edge between the two cells within
      the sample, so the channel is measured half the reach past that edge, with the
      variance of a uniform spread over the reach, plus ``margin``²;
    * otherwise (the same cell, or a jump over several): the estimate's marginal along the
      channel is replaced by its truncation to the cell (its first two moments, the
      interval-constrained update of Simon & Simon, IET Control Theory Appl. 2010), but
      its variance is not brought below the smaller of the prior's and Δ²/12: a narrow
      estimate inside the cell is left as it is, a wide one is brought to the cell, and
      one that left the cell is moved back without being made surer than it was.

    Parameters
    ----------
    A, B
        The discrete model x⁺ = A·x + B·u + w.
    H
        Channel rows (p × m): reading i measures H[i]·x.
    steps
        Each channel's quantiser step Δ (p,), > 0.
    Qn
        Process-noise covariance (m × m): what the model leaves out between samples.
    P0
        Covariance of the first estimate (m × m).
    margin
        Standard deviation (same units as the channel) added to an edge crossing's
        measurement: noise before rounding, a crossing that is not exactly at the edge.
    """

    def __init__(
        self,
        A: ArrayLike,
        B: ArrayLike,
        H: ArrayLike,
        steps: ArrayLike,
        Qn: ArrayLike,
        P0: ArrayLike,
        margin: ArrayLike = 0.0,
    ) -> None:
        self.A = np.asarray(A, dtype=float)
        self.B = np.asarray(B, dtype=float)
        self.H = np.asarray(H, dtype=float)
        m = self.A.shape[0]
        p = self.H.shape[0] if self.H.ndim == 2 else -1
        if p < 1 or self.H.shape[1] != m:
            raise InputError(f"cell filter: H {self.H.shape} does not fit a model of {m} states")
        self.steps = np.broadcast_to(np.asarray(steps, dtype=float), (p,)).copy()
        self.margin = np.broadcast_to(np.asarray(margin, dtype=float), (p,)).copy()
        self.Qn = np.asarray(Qn, dtype=float)
        self.P0 = np.asarray(P0, dtype=float)
        if self.Qn.shape != (m, m) or self.P0.shape != (m, m):
            raise InputError(
                f"cell filter: Qn {self.Qn.shape}, P0 {self.P0.shape} do not fit a model of "
                f"{m} states"
            )
        if not np.all(np.isfinite(self.steps)) or np.any(self.steps <= 0):
            raise InputError(
                f"cell filter: every quantiser step must be positive, got {self.steps.tolist()}"
            )
        if not np.all(np.isfinite(self.margin)) or np.any(self.margin < 0):
            raise InputError(f"cell filter: margins must be >= 0, got {self.margin.tolist()}")
        hqh = np.einsum("ij,jk,ik->i", self.H, self.Qn, self.H)
        if not np.all(np.isfinite(hqh)) or np.any(hqh < 0):
            raise InputError(
                f"cell filter: Qn must be a covariance (h Qn h >= 0 for every channel), "
                f"got h Qn h = {hqh.tolist()}"
            )
        # two standard deviations of what the model leaves out, per channel, per sample
        self._unmodelled = 2.0 * np.sqrt(hqh)
        self.x = np.zeros(m)
        self.P = self.P0.copy()
        self._y: FloatArray | None = None

    def reset(self, x0: ArrayLike | None = None) -> None:
        """Restart from ``x0`` (default zeros) with covariance ``P0``."""
        m = self.A.shape[0]
        self.x = np.zeros(m) if x0 is None else np.asarray(x0, dtype=float).reshape(m).copy()
        self.P = self.P0.copy()
        self._y = None

    def _correct(self, h: FloatArray, y: float, r: float) -> None:
        ph = self.P @ h
        s = float(h @ ph) + r
        self.x = self.x + ph * ((y - float(h @ self.x)) / s)
        self.P = self.P - np.outer(ph, ph) / s

    def _truncate(self, h: FloatArray, lower: float, upper: float, white: float) -> None:
        ph = self.P @ h
        s2 = float(h @ ph)
        if s2 <= 1e-300:
            return
        mu = float(h @ self.x)
        new_mu, new_s2 = truncated_moments(mu, math.sqrt(s2), lower, upper)
        new_s2 = max(new_s2, min(s2, white))  # never more sure than the cell, nor than before
        self.x = self.x + ph * ((new_mu - mu) / s2)
        self.P = self.P - np.outer(ph, ph) * ((s2 - new_s2) / (s2 * s2))

    def update(self, y: ArrayLike, u_prev: ArrayLike) -> FloatArray:
        """Predict with the input held since the last sample, then use each reading's cell."""
        yy = np.asarray(y, dtype=float).reshape(self.H.shape[0])
        x_before = self.x.copy()
        if self._y is not None:
            self.x = self.A @ self.x + self.B @ np.asarray(u_prev, dtype=float)
            self.P = self.A @ self.P @ self.A.T + self.Qn
        for i, h in enumerate(self.H):
            step = self.steps[i]
            white = step * step / 12.0
            if self._y is None:
                self._correct(h, float(yy[i]), white)
                continue
            cells = round((yy[i] - self._y[i]) / step)
            # how far the channel can have moved in the sample: the model's motion plus
            # what it leaves out
            reach = abs(float(h @ (self.x - x_before))) + float(self._unmodelled[i])
            if abs(cells) == 1 and reach < step:
                edge = 0.5 * (yy[i] + self._y[i])
                self._correct(
                    h,
                    edge + math.copysign(0.5 * reach, cells),
                    reach * reach / 12.0 + self.margin[i] ** 2 + 1e-18,
                )
            else:  # the truth is in this reading's cell: truncate the estimate to it
                self._truncate(h, float(yy[i]) - step / 2, float(yy[i]) + step / 2, white)
        self._y = yy.copy()
        self.P = 0.5 * (self.P + self.P.T)
        return self.x.copy()
