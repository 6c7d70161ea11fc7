"""Model validation: residual whiteness, input–residual independence, AIC/FPE order selection."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
import scipy.stats
from numpy.typing import ArrayLike

from bioloid.errors import InputError
from bioloid.identification.pem import Orders, PolynomialModel, estimate
from bioloid.units import FloatArray

__all__ = [
    "CRITERIA",
    "OrderSelection",
    "ResidualTest",
    "aic",
    "fpe",
    "residual_test",
    "select_order",
]

CRITERIA = ("aic", "fpe")


def _xcorr(a: FloatArray, b: FloatArray, lags: range) -> FloatArray:
    """Normalised cross-correlation ``Σ a(t)·b(t − k) / sqrt(Σa²·Σb²)`` for k in lags."""
    n = a.size
    den = math.sqrt(float(a @ a) * float(b @ b))
    out = np.empty(len(lags))
    for j, k in enumerate(lags):
        if k >= 0:
            out[j] = float(a[k:] @ b[: n - k]) if k < n else 0.0
        else:
            out[j] = float(a[: n + k] @ b[-k:]) if -k < n else 0.0
    return out / den if den > 0 else out


@dataclass(frozen=True)
class ResidualTest:
    """Residual analysis as MATLAB ``resid`` (Ljung 1999, §16.6).

    Attributes
    ----------
    lags
        1..max_lag for the autocorrelation.
    autocorr
        Normalised autocorrelation of the residuals at ``lags``.
    cross_lags
        −max_lag..max_lag for the cross-correlation.
    crosscorr
        Normalised correlation of residual ``e(t)`` with input ``u(t − k)``.
    auto_bound, cross_bound
        Half-widths of the confidence bands (``z/√N``; the cross band scaled by
        ``√(Σ r_u(k) r_e(k))`` as in Ljung's eq. 16.56).
    whiteness_p, independence_p
        p-values of the portmanteau tests (Ljung–Box on the autocorrelation; ``N·Σ r²/P`` on
        the cross-correlation over lags 0..max_lag, both χ²).
    confidence
        The confidence level used (0.99 as ``resid``).
    """

    lags: FloatArray
    autocorr: FloatArray
    cross_lags: FloatArray
    crosscorr: FloatArray
    auto_bound: float
    cross_bound: float
    whiteness_p: float
    independence_p: float
    confidence: float

    @property
    def white(self) -> bool:
        """The residuals pass the whiteness test at the confidence level."""
        return self.whiteness_p > 1.0 - self.confidence

    @property
    def independent(self) -> bool:
        """The residuals pass the independence-from-input test at the confidence level."""
        return self.independence_p > 1.0 - self.confidence


def residual_test(
    model: PolynomialModel,
    y: ArrayLike,
    u: ArrayLike,
    max_lag: int = 25,
    confidence: float = 0.99,
) -> ResidualTest:
    """Whiteness and input cross-correlation tests of ``model``'s residuals on ``(y, u)``.

    Raises
    ------
    InputError
        If ``max_lag`` is not a positive integer below N/2 or the confidence not in (0, 1).
    """
    ya, ua = np.asarray(y, dtype=float), np.asarray(u, dtype=float)
    n = ya.size
    if not isinstance(max_lag, int) or not 1 <= max_lag < n // 2:
        raise InputError(f"max_lag must be an integer in 1..{n // 2 - 1}, got {max_lag!r}")
    if not 0.0 < confidence < 1.0:
        raise InputError(f"confidence must be in (0, 1), got {confidence!r}")
    e = model.residuals(ya, ua)
    e = e - e.mean()
    uc = ua - ua.mean()
    z = float(scipy.stats.norm.ppf(0.5 + confidence / 2.0))
    lags = range(1, max_lag + 1)
    r_e = _xcorr(e, e, lags)
    q = n * (n + 2) * float(np.sum(r_e**2 / (n - np.arange(1, max_lag + 1))))
    p_white = float(scipy.stats.chi2.sf(q, max_lag))
    cl = range(-max_lag, max_lag + 1)
    r_eu = _xcorr(e, uc, cl)
    # variance factor P = Σ_k r_e(k)·r_u(k) over all lags (both normalised, r(0) = 1)
    r_u = _xcorr(uc, uc, cl)
    r_ee = _xcorr(e, e, cl)
    pvar = max(float(r_u @ r_ee), 1e-12)
    causal = r_eu[max_lag:]
    s = n * float(causal @ causal) / pvar
    p_ind = float(scipy.stats.chi2.sf(s, max_lag + 1))
    return ResidualTest(
        lags=np.arange(1, max_lag + 1, dtype=float),
        autocorr=r_e,
        cross_lags=np.arange(-max_lag, max_lag + 1, dtype=float),
        crosscorr=r_eu,
        auto_bound=z / math.sqrt(n),
        cross_bound=z * math.sqrt(pvar / n),
        whiteness_p=p_white,
        independence_p=p_ind,
        confidence=confidence,
    )


def aic(model: PolynomialModel) -> float:
    """Akaike's criterion as MATLAB ``aic``: ``N·log V + 2d + N·(log 2π + 1)``, V = Σe²/N."""
    n, d = model.n_samples, model.orders.n_params
    return n * math.log(model.loss) + 2 * d + n * (math.log(2 * math.pi) + 1)


def fpe(model: PolynomialModel) -> float:
    """Akaike's final prediction error: ``V·(1 + d/N)/(1 − d/N)``."""
    n, d = model.n_samples, model.orders.n_params
    return model.loss * (1 + d / n) / (1 - d / n)


@dataclass(frozen=True)
class OrderSelection:
    """Candidates ranked by a criterion; ``best`` is the one with the lowest value."""

    criterion: str
    candidates: tuple[tuple[Orders, float], ...]
    best: PolynomialModel


def select_order(
    y: ArrayLike,
    u: ArrayLike,
    structure: str,
    grid: Iterable[Mapping[str, int]],
    criterion: str = "aic",
    ts: float = 1.0,
) -> OrderSelection:
    """Estimate ``structure`` for every order set in ``grid``; pick the lowest AIC or FPE.

    Parameters
    ----------
    y, u
        Estimation data.
    structure
        ``arx``, ``armax``, ``oe`` or ``bj``.
    grid
        Order sets, each a mapping like ``{"nb": 1, "nf": 2, "nk": 1}``.
    criterion
        ``"aic"`` or ``"fpe"``.
    ts
        Sample time stored with the models.
    """
    if criterion not in CRITERIA:
        raise InputError(f"criterion must be one of {', '.join(CRITERIA)}, got {criterion!r}")
    score = aic if criterion == "aic" else fpe
    cands: list[tuple[Orders, float]] = []
    best: tuple[float, PolynomialModel] | None = None
    for orders in grid:
        m = estimate(y, u, structure, ts=ts, **dict(orders))
        v = score(m)
        cands.append((m.orders, v))
        if best is None or v < best[0]:
            best = (v, m)
    if best is None:
        raise InputError("order grid is empty")
    cands.sort(key=lambda c: c[1])
    return OrderSelection(criterion=criterion, candidates=tuple(cands), best=best[1])
