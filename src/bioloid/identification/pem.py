"""Prediction-error estimation of polynomial models: ARX, ARMAX, output-error and Box–Jenkins.

The general single-input model, in MATLAB's convention (System Identification Toolbox)::

    A(q) y(t) = B(q)/F(q) u(t) + C(q)/D(q) e(t)

with every polynomial in powers of q⁻¹, ``A, C, D, F`` monic and ``B`` carrying ``nk``
leading zeros (``B = [0]*nk + [b1 ... b_nb]``). The four structures fix the others to 1:

========  ==============================  ===================
ARX       ``A y = B u + e``               na, nb, nk
ARMAX     ``A y = B u + C e``             na, nb, nc, nk
OE        ``y = B/F u + e``               nb, nf, nk
BJ        ``y = B/F u + C/D e``           nb, nc, nd, nf, nk
========  ==============================  ===================

ARX is solved by linear least squares. The others minimise the sum of squared one-step
prediction errors ``e = D/C·(A y − B/F u)`` with Levenberg–Marquardt
(:func:`scipy.optimize.least_squares`), started from an instrumental-variable estimate (OE,
BJ) or a pseudo-linear regression (ARMAX). F and C are kept stable (roots reflected into the
unit disc), as the predictor needs. Initial conditions are zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import scipy.optimize
import scipy.signal
from numpy.typing import ArrayLike, NDArray

from bioloid.errors import InputError
from bioloid.units import FloatArray

Structure = Literal["arx", "armax", "oe", "bj"]
STRUCTURES: tuple[Structure, ...] = ("arx", "armax", "oe", "bj")

_FREE: dict[str, tuple[str, ...]] = {
    "arx": ("na", "nb"),
    "armax": ("na", "nb", "nc"),
    "oe": ("nb", "nf"),
    "bj": ("nb", "nc", "nd", "nf"),
}

__all__ = [
    "STRUCTURES",
    "Orders",
    "PolynomialModel",
    "estimate",
    "fit_percent",
]


@dataclass(frozen=True)
class Orders:
    """Polynomial orders in MATLAB's convention (``nk`` is the input delay in samples)."""

    na: int = 0
    nb: int = 1
    nc: int = 0
    nd: int = 0
    nf: int = 0
    nk: int = 1

    @property
    def n_params(self) -> int:
        """The number of free coefficients."""
        return self.na + self.nb + self.nc + self.nd + self.nf

    @property
    def max_lag(self) -> int:
        """The longest lag in any polynomial."""
        return max(self.na, self.nb + self.nk - 1, self.nc, self.nd, self.nf)

    def min_samples(self) -> int:
        """The fewest samples an estimate with these orders accepts."""
        return self.max_lag + 2 * self.n_params + 1

    @classmethod
    def for_structure(cls, structure: str, **orders: int | None) -> Orders:
        """Orders for ``structure``; orders the structure has no room for must be 0 or None.

        Raises
        ------
        InputError
            For an unknown structure, a negative or non-integer order, ``nb < 1``, or an
            order the structure does not have.
        """
        s = structure.lower()
        if s not in _FREE:
            raise InputError(f"structure must be one of {', '.join(STRUCTURES)}, got {structure!r}")
        vals: dict[str, int] = {}
        for name in ("na", "nb", "nc", "nd", "nf", "nk"):
            v = orders.get(name)
            if v is None:
                v = 1 if name in ("nb", "nk") else 0
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                raise InputError(f"order {name} must be a non-negative integer, got {v!r}")
            if name not in ("nk", *_FREE[s]) and v != 0:
                raise InputError(f"structure {s} has no {name}; got {name}={v} (leave it 0)")
            vals[name] = v
        if vals["nb"] < 1:
            raise InputError(f"order nb must be at least 1, got {vals['nb']}")
        return cls(**vals)


def fit_percent(y: ArrayLike, y_hat: ArrayLike) -> float:
    """MATLAB ``compare``'s fit: ``100·(1 − ‖y − ŷ‖/‖y − mean(y)‖)`` (normalised RMSE)."""
    ya, yh = np.asarray(y, dtype=float), np.asarray(y_hat, dtype=float)
    den = float(np.linalg.norm(ya - ya.mean()))
    if den == 0.0:
        raise InputError("fit percent needs an output that is not constant")
    return 100.0 * (1.0 - float(np.linalg.norm(ya - yh)) / den)


def _stabilize(poly: FloatArray) -> FloatArray:
    """Reflect roots outside the unit circle to the inside (monic polynomial in q⁻¹)."""
    if len(poly) <= 1:
        return poly
    roots = np.roots(poly)
    big = np.abs(roots) > 1.0
    if not np.any(big):
        return poly
    roots[big] = 1.0 / np.conj(roots[big])
    return np.real(np.poly(roots)).astype(float)


@dataclass(frozen=True)
class PolynomialModel:
    """An estimated polynomial model (MATLAB convention; see the module docstring).

    Attributes
    ----------
    structure
        ``"arx"``, ``"armax"``, ``"oe"`` or ``"bj"``.
    A, B, C, D, F
        Coefficients in powers of q⁻¹; ``B`` has ``nk`` leading zeros; unused ones are ``(1.0,)``.
    orders
        The orders it was estimated with.
    ts
        Sample time (s).
    noise_variance
        Variance of the innovations ``e``: ``Σe²/(N − n_params)``.
    loss
        ``Σe²/N`` on the estimation data.
    n_samples
        Samples it was estimated from.
    std
        Standard deviations of the free coefficients (from the Gauss–Newton Hessian), in the
        order A, B (without the leading zeros), C, D, F.
    """

    structure: Structure
    A: tuple[float, ...]
    B: tuple[float, ...]
    C: tuple[float, ...]
    D: tuple[float, ...]
    F: tuple[float, ...]
    orders: Orders
    ts: float
    noise_variance: float
    loss: float
    n_samples: int
    std: tuple[float, ...] = field(default=(), compare=False)

    # -- simulation ----------------------------------------------------------------------

    def simulate(self, u: ArrayLike) -> FloatArray:
        """Noise-free output ``B/(A·F) u`` from zero initial conditions (as ``compare``)."""
        den = np.convolve(self.A, self.F)
        out: FloatArray = scipy.signal.lfilter(self.B, den, np.asarray(u, dtype=float))
        return out

    def residuals(self, y: ArrayLike, u: ArrayLike) -> FloatArray:
        """One-step prediction errors ``e = D/C·(A y − B/F u)`` from zero initial conditions."""
        return _residual(
            np.asarray(self.A),
            np.asarray(self.B),
            np.asarray(self.C),
            np.asarray(self.D),
            np.asarray(self.F),
            np.asarray(y, dtype=float),
            np.asarray(u, dtype=float),
        )

    def predict(self, y: ArrayLike, u: ArrayLike) -> FloatArray:
        """One-step-ahead prediction ``ŷ = y − e``."""
        return np.asarray(y, dtype=float) - self.residuals(y, u)

    def fit_percent(self, y: ArrayLike, u: ArrayLike) -> float:
        """Fit % of the simulated output against measured ``y`` (MATLAB ``compare``)."""
        return fit_percent(y, self.simulate(u))

    # -- properties ----------------------------------------------------------------------

    @property
    def dc_gain(self) -> float:
        """Steady-state gain of ``B/(A·F)``."""
        return float(sum(self.B) / (sum(self.A) * sum(self.F)))

    @property
    def poles(self) -> NDArray[np.complex128]:
        """Poles of ``B/(A·F)`` in the z-plane."""
        den = np.convolve(self.A, self.F)
        return np.asarray(np.roots(den), dtype=complex)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``B``, ``C``, ``D``, ``F`` (and ``A`` for ARX/ARMAX), orders, variance."""
        out: dict[str, Any] = {"structure": self.structure}
        if self.structure in ("arx", "armax"):
            out["A"] = list(self.A)
        out.update(B=list(self.B), C=list(self.C), D=list(self.D), F=list(self.F))
        o = self.orders
        out["orders"] = {"na": o.na, "nb": o.nb, "nc": o.nc, "nd": o.nd, "nf": o.nf, "nk": o.nk}
        out.update(ts=self.ts, noise_variance=self.noise_variance, loss=self.loss)
        out["dc_gain"] = self.dc_gain
        return out


def _residual(
    a: FloatArray,
    b: FloatArray,
    c: FloatArray,
    d: FloatArray,
    f: FloatArray,
    y: FloatArray,
    u: FloatArray,
) -> FloatArray:
    w = scipy.signal.lfilter(b, f, u) if len(f) > 1 else np.convolve(u, b)[: len(u)]
    v = (scipy.signal.lfilter(a, [1.0], y) if len(a) > 1 else y) - w
    if len(c) == 1 and len(d) == 1:
        return np.asarray(v, dtype=float)
    return np.asarray(scipy.signal.lfilter(d, c, v), dtype=float)


_Polys = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]


def _split(theta: FloatArray, o: Orders) -> _Polys:
    i = 0
    parts = []
    for n in (o.na, o.nb, o.nc, o.nd, o.nf):
        parts.append(theta[i : i + n])
        i += n
    a = np.concatenate([[1.0], parts[0]])
    b = np.concatenate([np.zeros(o.nk), parts[1]])
    c = np.concatenate([[1.0], parts[2]])
    d = np.concatenate([[1.0], parts[3]])
    f = np.concatenate([[1.0], parts[4]])
    return a, b, c, d, f


def _lagged(x: FloatArray, lags: range) -> FloatArray:
    """Columns x(t − k) for k in lags, zero before the start."""
    n = len(x)
    cols = np.zeros((n, len(lags)))
    for j, k in enumerate(lags):
        if k < n:
            cols[k:, j] = x[: n - k]
    return cols


def _arx_ls(
    y: FloatArray, u: FloatArray, na: int, nb: int, nk: int
) -> tuple[FloatArray, FloatArray]:
    """Least-squares ARX: returns (A, B) with A monic and B with nk leading zeros."""
    start = max(na, nb + nk - 1)
    phi = np.hstack([-_lagged(y, range(1, na + 1)), _lagged(u, range(nk, nk + nb))])
    theta, *_ = np.linalg.lstsq(phi[start:], y[start:], rcond=None)
    return np.concatenate([[1.0], theta[:na]]), np.concatenate([np.zeros(nk), theta[na:]])


def _iv_oe(
    y: FloatArray, u: FloatArray, nf: int, nb: int, nk: int
) -> tuple[FloatArray, FloatArray]:
    """Instrumental-variable estimate of (F, B) with instruments from an ARX model's output."""
    f, b = _arx_ls(y, u, nf, nb, nk)
    start = max(nf, nb + nk - 1)
    for _ in range(3):
        f = _stabilize(f)
        x = scipy.signal.lfilter(b, f, u)
        phi = np.hstack([-_lagged(y, range(1, nf + 1)), _lagged(u, range(nk, nk + nb))])
        zeta = np.hstack([-_lagged(x, range(1, nf + 1)), _lagged(u, range(nk, nk + nb))])
        theta, *_ = np.linalg.lstsq(
            zeta[start:].T @ phi[start:], zeta[start:].T @ y[start:], rcond=None
        )
        f = np.concatenate([[1.0], theta[:nf]])
        b = np.concatenate([np.zeros(nk), theta[nf:]])
    return _stabilize(f), b


def _arma_init(v: FloatArray, nc: int, nd: int) -> tuple[FloatArray, FloatArray]:
    """(C, D) of ``D v = C e`` by a long AR model and one linear regression (Hannan–Rissanen)."""
    if nc == 0 and nd == 0:
        return np.ones(1), np.ones(1)
    p = min(max(20, 3 * (nc + nd)), max(1, len(v) // 10))
    phi = -_lagged(v, range(1, p + 1))
    ar, *_ = np.linalg.lstsq(phi[p:], v[p:], rcond=None)
    e = scipy.signal.lfilter(np.concatenate([[1.0], ar]), [1.0], v)
    reg = np.hstack([-_lagged(v, range(1, nd + 1)), _lagged(e, range(1, nc + 1))])
    start = max(p, nc, nd)
    theta, *_ = np.linalg.lstsq(reg[start:], v[start:], rcond=None)
    d = _stabilize(np.concatenate([[1.0], theta[:nd]]))
    c = _stabilize(np.concatenate([[1.0], theta[nd:]]))
    return c, d


def _check_data(y: ArrayLike, u: ArrayLike, orders: Orders) -> tuple[FloatArray, FloatArray]:
    ya = np.asarray(y, dtype=float).ravel()
    ua = np.asarray(u, dtype=float).ravel()
    if ya.shape != ua.shape:
        raise InputError(f"input and output must have the same length, got {ua.size} and {ya.size}")
    for name, arr in (("output", ya), ("input", ua)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise InputError(f"{name} has {bad.size} non-finite values (first at sample {bad[0]})")
    need = orders.min_samples()
    if ya.size < need:
        raise InputError(f"too few samples for these orders: need at least {need}, got {ya.size}")
    if np.ptp(ua) == 0.0:
        raise InputError("the input is constant: nothing to identify")
    return ya, ua


def estimate(
    y: ArrayLike,
    u: ArrayLike,
    structure: str,
    *,
    na: int | None = None,
    nb: int | None = None,
    nc: int | None = None,
    nd: int | None = None,
    nf: int | None = None,
    nk: int | None = None,
    ts: float = 1.0,
    max_nfev: int = 400,
) -> PolynomialModel:
    """Estimate a polynomial model of ``structure`` from output ``y`` and input ``u``.

    Parameters
    ----------
    y, u
        Output and input samples (same length, finite).
    structure
        ``"arx"``, ``"armax"``, ``"oe"`` or ``"bj"``.
    na, nb, nc, nd, nf, nk
        Orders (MATLAB convention); those the structure lacks must be 0 or None.
    ts
        Sample time (s), stored with the model.
    max_nfev
        Cap on residual evaluations of the iterative search.

    Returns
    -------
    PolynomialModel

    Raises
    ------
    InputError
        Bad orders, mismatched or non-finite data, too few samples, or a constant input.

    Examples
    --------
    >>> import numpy as np, scipy.signal
    >>> u = np.sign(np.random.default_rng(0).standard_normal(500))
    >>> y = scipy.signal.lfilter([0, 0.5], [1, -0.8], u)
    >>> m = estimate(y, u, "oe", nb=1, nf=1, nk=1)
    >>> [round(x, 6) for x in m.F]
    [1.0, -0.8]
    """
    orders = Orders.for_structure(structure, na=na, nb=nb, nc=nc, nd=nd, nf=nf, nk=nk)
    s: Structure = structure.lower()  # type: ignore[assignment]
    if not (isinstance(ts, (int, float)) and math.isfinite(ts) and ts > 0):
        raise InputError(f"sample time must be a positive number of seconds, got {ts!r}")
    ya, ua = _check_data(y, u, orders)
    o = orders
    if s == "arx":
        a, b = _arx_ls(ya, ua, o.na, o.nb, o.nk)
        c = d = f = np.ones(1)
        theta0 = np.concatenate([a[1:], b[o.nk :]])
        return _finish(s, theta0, o, ya, ua, ts)
    if s == "armax":
        a0, b0 = _arx_ls(ya, ua, o.na + o.nc + 2, o.nb + o.nc + 2, o.nk)
        e0 = _residual(a0, b0, np.ones(1), np.ones(1), np.ones(1), ya, ua)
        start = max(o.na, o.nb + o.nk - 1, o.nc)
        phi = np.hstack(
            [
                -_lagged(ya, range(1, o.na + 1)),
                _lagged(ua, range(o.nk, o.nk + o.nb)),
                _lagged(e0, range(1, o.nc + 1)),
            ]
        )
        th, *_ = np.linalg.lstsq(phi[start:], ya[start:], rcond=None)
        c = _stabilize(np.concatenate([[1.0], th[o.na + o.nb :]]))
        theta0 = np.concatenate([th[: o.na + o.nb], c[1:]])
    else:
        f, b = _iv_oe(ya, ua, o.nf, o.nb, o.nk)
        c = d = np.ones(1)
        if s == "bj":
            oe = _search(
                np.concatenate([b[o.nk :], f[1:]]),
                Orders(nb=o.nb, nf=o.nf, nk=o.nk),
                ya,
                ua,
                max_nfev,
            )
            _, b, _, _, f = _split(oe, Orders(nb=o.nb, nf=o.nf, nk=o.nk))
            v = ya - scipy.signal.lfilter(b, f, ua)
            c, d = _arma_init(v, o.nc, o.nd)
        theta0 = np.concatenate([b[o.nk :], c[1:], d[1:], f[1:]])
    theta = _search(theta0, o, ya, ua, max_nfev)
    return _finish(s, theta, o, ya, ua, ts)


def _stable_parts(theta: FloatArray, o: Orders) -> _Polys:
    a, b, c, d, f = _split(theta, o)
    return a, b, _stabilize(c), d, _stabilize(f)


def _search(
    theta0: FloatArray, o: Orders, y: FloatArray, u: FloatArray, max_nfev: int
) -> FloatArray:
    scale = float(np.linalg.norm(y)) + 1.0

    def fun(theta: FloatArray) -> FloatArray:
        e = _residual(*_stable_parts(theta, o), y, u)
        if not np.all(np.isfinite(e)):
            return np.full_like(y, scale)
        return e

    if theta0.size == 0:
        return theta0
    sol = scipy.optimize.least_squares(
        fun,
        theta0,
        method="lm",
        max_nfev=max_nfev * (theta0.size + 1),
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
    )
    a, b, c, d, f = _stable_parts(np.asarray(sol.x, dtype=float), o)
    return np.concatenate([a[1:], b[o.nk :], c[1:], d[1:], f[1:]])


def _finish(
    s: Structure, theta: FloatArray, o: Orders, y: FloatArray, u: FloatArray, ts: float
) -> PolynomialModel:
    a, b, c, d, f = _split(theta, o)
    e = _residual(a, b, c, d, f, y, u)
    n = y.size
    sse = float(e @ e)
    var = sse / max(1, n - o.n_params)
    std: tuple[float, ...] = ()
    if theta.size:
        jm = _jacobian(theta, o, y, u, e)
        try:
            cov = var * np.linalg.inv(jm.T @ jm)
            std = tuple(float(x) for x in np.sqrt(np.clip(np.diag(cov), 0.0, None)))
        except np.linalg.LinAlgError:
            std = tuple(math.nan for _ in theta)
    return PolynomialModel(
        structure=s,
        A=tuple(float(x) for x in a),
        B=tuple(float(x) for x in b),
        C=tuple(float(x) for x in c),
        D=tuple(float(x) for x in d),
        F=tuple(float(x) for x in f),
        orders=o,
        ts=float(ts),
        noise_variance=var,
        loss=sse / n,
        n_samples=n,
        std=std,
    )


def _jacobian(
    theta: FloatArray, o: Orders, y: FloatArray, u: FloatArray, e: FloatArray
) -> FloatArray:
    jm = np.empty((y.size, theta.size))
    for i in range(theta.size):
        h = 1e-6 * max(1.0, abs(theta[i]))
        t = theta.copy()
        t[i] += h
        jm[:, i] = (_residual(*_split(t, o), y, u) - e) / h
    return jm
