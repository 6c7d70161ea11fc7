"""Continuous and discrete linear-quadratic regulators (§6.1, §6.3)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from bioloid.errors import InputError
from bioloid.units import FloatArray


@dataclass(frozen=True)
class LQRResult:
    """Result of an LQR design for u = −K·x.

    Attributes
    ----------
    K
        State-feedback gain (l × m).
    S
        Solution of the (continuous or discrete) algebraic Riccati equation.
    closed_loop_poles
        Eigenvalues of A − B·K.
    ts
        Sample time for a discrete design, ``None`` for a continuous one.
    """

    K: FloatArray
    S: FloatArray
    closed_loop_poles: FloatArray
    ts: float | None = None

    def cost(self, x0: ArrayLike) -> float:
        """Optimal cost from x0: x0ᵀ·S·x0 (for J = ∫ or Σ of xᵀQx + uᵀRu)."""
        x = np.asarray(x0, dtype=float)
        return float(x @ self.S @ x)


MAX_WEIGHT = 1e12
"""The largest |entry| of Q or R that :func:`lqr` and :func:`dlqr` accept.

Measured on the gymnast's model with R = I: from Q = 1e12·I the slow closed-loop poles of
``solve_continuous_are`` lose digits (-0.93 for -1.00), at 1e16·I its answer no longer
stabilises (a pole at +7.7), and 1e300 makes it fail with overflow warnings.
"""


def _show(w: FloatArray) -> str:
    return f"{w[0, 0]:g}" if w.shape == (1, 1) else str(w.tolist())


def _qr(q: ArrayLike, r: ArrayLike) -> str:
    qa, ra = np.atleast_2d(np.asarray(q, dtype=float)), np.atleast_2d(np.asarray(r, dtype=float))
    return f"Q = {_show(qa)}, R = {_show(ra)}"


def _weights(
    a: FloatArray, b: FloatArray, q: ArrayLike, r: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    m, l_in = b.shape
    if a.shape != (m, m):
        raise InputError(f"A must be square with {m} rows like B, got shape {a.shape}")
    if l_in == 0:
        raise InputError(
            "B has no columns: the model has no actuated joint; an LQR needs at least one input"
        )
    qm = np.atleast_2d(np.asarray(q, dtype=float))
    rm = np.atleast_2d(np.asarray(r, dtype=float))
    for name, w in (("Q", qm), ("R", rm)):
        if not np.all(np.isfinite(w)):
            raise InputError(f"{name} must be finite, got {_show(w)}")
        if np.abs(w).max(initial=0.0) > MAX_WEIGHT:
            raise InputError(
                f"{name} = {_show(w)} is too large; expected weights of at most {MAX_WEIGHT:g} "
                "(the Riccati equation overflows double precision beyond)"
            )
    if qm.shape == (1, 1):
        qm = qm[0, 0] * np.eye(m)
    if rm.shape == (1, 1):
        rm = rm[0, 0] * np.eye(l_in)
    if qm.shape != (m, m):
        raise InputError(f"Q must be {m}x{m} (or a scalar), got shape {qm.shape}")
    if rm.shape != (l_in, l_in):
        raise InputError(f"R must be {l_in}x{l_in} (or a scalar), got shape {rm.shape}")
    if not (np.all(np.isfinite(qm)) and np.all(np.isfinite(rm))):
        raise InputError("Q and R must be finite")
    if not np.allclose(qm, qm.T):
        raise InputError(f"Q must be symmetric, got {qm.tolist()}")
    if not np.allclose(rm, rm.T):
        raise InputError(f"R must be symmetric, got {rm.tolist()}")
    qe = np.linalg.eigvalsh(qm)
    if qe.min() < -1e-10 * max(1.0, np.abs(qe).max()):
        raise InputError(
            f"Q must be positive semi-definite, got eigenvalues {np.round(qe, 6).tolist()}"
        )
    re = np.linalg.eigvalsh(rm)
    if re.min() <= 0:
        raise InputError(f"R must be positive definite, got eigenvalues {np.round(re, 6).tolist()}")
    return qm, rm


def _riccati(
    solve: Callable[..., Any], what: str, A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike
) -> tuple[NDArray[Any], NDArray[Any], Any, Any]:
    """A, B, the input weight matrix and the Riccati solution ``solve(A, B, Q, R)``."""
    a = np.asarray(A, dtype=float)
    b = np.asarray(B, dtype=float)
    qm, rm = _weights(a, b, Q, R)
    try:
        with np.errstate(all="ignore"):
            s = solve(a, b, qm, rm)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise InputError(
            f"no stabilising {what} solution for these A, B and {_qr(Q, R)}: {exc}"
        ) from None
    if not np.all(np.isfinite(s)):
        raise InputError(f"no finite {what} solution for these A, B and {_qr(Q, R)}")
    return a, b, rm, s


def lqr(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike) -> LQRResult:
    """Continuous LQR: minimise ∫ xᵀQx + uᵀRu; K = R⁻¹BᵀS (eqs. 6.2-6.4).

    Parameters
    ----------
    A, B
        Continuous state-space matrices.
    Q, R
        Weights: matrices, or scalars meaning Q·I and R·I.
    """
    a, b, rm, s = _riccati(scipy.linalg.solve_continuous_are, "LQR", A, B, Q, R)
    k = np.linalg.solve(rm, b.T @ s)
    poles = np.linalg.eigvals(a - b @ k)
    return LQRResult(K=k, S=s, closed_loop_poles=poles[np.argsort(poles.real)], ts=None)


def dlqr(
    Ad: ArrayLike, Bd: ArrayLike, Q: ArrayLike, R: ArrayLike, ts: float | None = None
) -> LQRResult:
    """Discrete LQR: minimise Σ xᵀQx + uᵀRu; K = (BᵀSB + R)⁻¹BᵀSA (eqs. 6.6-6.7).

    Parameters
    ----------
    Ad, Bd
        Discrete state-space matrices.
    Q, R
        Weights: matrices, or scalars meaning Q·I and R·I.
    ts
        The sample time, recorded in the result.
    """
    a, b, rm, s = _riccati(scipy.linalg.solve_discrete_are, "DLQR", Ad, Bd, Q, R)
    k = np.linalg.solve(b.T @ s @ b + rm, b.T @ s @ a)
    poles = np.linalg.eigvals(a - b @ k)
    return LQRResult(K=k, S=s, closed_loop_poles=poles[np.argsort(np.abs(poles))], ts=ts)
