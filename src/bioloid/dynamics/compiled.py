"""The planar chain's RK4 as compiled (Numba) kernels, for any n, one state or a batch.

The kernels integrate exactly the equations of :class:`bioloid.dynamics.PlanarChain` the way
``bioloid.simulation.plants.PlanarPlant`` writes them out for one state: in absolute angles
θ = S·q, ``M_θ·θ̈ = S⁻ᵀ(τ − D·q̇) − c − g_θ`` with the chain's P, Q, h, v, solved by Gaussian
elimination without pivoting (M_θ is symmetric positive definite), ``q̈ = S⁻¹·θ̈``. Every
floating-point operation is the plant's, in the plant's order (no fast-math, no FMA
contraction), so a compiled trajectory is the Python plant's to the last bit on the machines
we ran (tests/dynamics/test_compiled.py: 10 s, 1e-12 rad).

:class:`ChainCoefficients` holds the constants of one chain or of a batch of chains (one per
sample: arrays with a leading axis N). The kernels are compiled on first use and cached on
disk (``cache=True``, in ``__pycache__`` beside this file, or under ``NUMBA_CACHE_DIR``): the
first call in a fresh checkout compiles them (a few seconds, see docs/simulation.md), later
processes load them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar, cast

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from bioloid.dynamics.chain import PlanarChain
from bioloid.errors import InputError
from bioloid.units import FloatArray

_F = TypeVar("_F", bound=Callable[..., Any])


def jit(fn: _F) -> _F:
    """``numba.njit(cache=True)``, typed for mypy (the decorator keeps the signature)."""
    return cast(_F, numba.njit(cache=True)(fn))


def jit_parallel(fn: _F) -> _F:
    """``numba.njit(cache=True, parallel=True)`` (``numba.prange`` loops run on threads)."""
    return cast(_F, numba.njit(cache=True, parallel=True)(fn))


@dataclass(frozen=True)
class ChainCoefficients:
    """The constants the kernels need, for one chain (arrays (n,) and (n, n)) or a batch.

    Attributes
    ----------
    P, Q
        The chain's mass-matrix coefficients, shape (N, n, n).
    inertia, h, v, friction
        Diagonal inertias (used as the plant uses them), gravity coefficients
        (g_θ_j = h_j cos θ_j − v_j sin θ_j) and viscous friction, shape (N, n).
    s_inv_t
        S⁻ᵀ (shared: it only depends on n), shape (n, n).
    """

    P: FloatArray
    Q: FloatArray
    inertia: FloatArray
    h: FloatArray
    v: FloatArray
    friction: FloatArray
    s_inv_t: FloatArray

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.s_inv_t)

    @property
    def batch(self) -> int:
        """Number of chains N."""
        return int(self.P.shape[0])

    @classmethod
    def from_chains(cls, chains: Sequence[PlanarChain]) -> ChainCoefficients:
        """Stack the coefficients of ``chains`` (all with the same n) into a batch.

        The inertia is ``params.inertia`` and the gravity terms the chain's own (as
        ``PlanarPlant`` takes them), so a chain from :meth:`PlanarChain.from_base_parameters`
        is only reproduced when its ``params.inertia`` is the base one (zero).

        Raises
        ------
        InputError
            If ``chains`` is empty or the chains differ in n.
        """
        if not chains:
            raise InputError("ChainCoefficients.from_chains: give at least one chain")
        n = chains[0].n
        bad = [c.n for c in chains if c.n != n]
        if bad:
            raise InputError(
                f"every chain of a batch must have the same n = {n} joints, got n = {bad[0]}"
            )

        def stack(get: Callable[[PlanarChain], ArrayLike]) -> FloatArray:
            return np.ascontiguousarray(np.stack([np.asarray(get(c), dtype=float) for c in chains]))

        return cls(
            P=stack(lambda c: c.P),
            Q=stack(lambda c: c.Q),
            inertia=stack(lambda c: c.params.inertia),
            h=stack(lambda c: c._h),
            v=stack(lambda c: c._v),
            friction=stack(lambda c: c.params.friction),
            s_inv_t=np.ascontiguousarray(np.linalg.inv(chains[0].S.T)),
        )


# --------------------------------------------------------------------------- kernels


@jit
def chain_derivative(
    x: FloatArray, tau: FloatArray, coef: Any, m: FloatArray, work: FloatArray, out: FloatArray
) -> None:  # pragma: no cover - compiled (coverage does not see inside Numba)
    """ẋ for one state ``x`` (2n) and joint torques ``tau`` (n), written into ``out``.

    ``coef`` is one chain's ``(p, q, inertia, hh, vv, damping, s_inv_t)`` (the fields of
    :class:`ChainCoefficients` for one sample); ``m`` (n, n) and ``work`` (6n) are scratch
    space. The operations and their order are ``PlanarPlant._f``'s.
    """
    p, q, inertia, hh, vv, damping, s_inv_t = coef
    n = tau.shape[0]
    th = work[0:n]
    thd2 = work[n : 2 * n]
    c = work[2 * n : 3 * n]
    s = work[3 * n : 4 * n]
    rhs = work[4 * n : 5 * n]
    thdd = work[5 * n : 6 * n]
    a = 0.0
    w = 0.0
    for i in range(n):
        a += x[i]
        w += x[n + i]
        th[i] = a
        thd2[i] = w * w
        c[i] = math.cos(a)
        s[i] = math.sin(a)
    for i in range(n):
        ci = c[i]
        si = s[i]
        acc = 0.0
        for k in range(n):
            acc += s_inv_t[i, k] * (tau[k] - damping[k] * x[n + k])
        acc -= hh[i] * ci - vv[i] * si
        for j in range(n):
            cd = ci * c[j] + si * s[j]
            sd = si * c[j] - ci * s[j]
            m[i, j] = p[i, j] * cd - q[i, j] * sd
            acc -= (p[i, j] * sd + q[i, j] * cd) * thd2[j]
        m[i, i] += inertia[i]
        rhs[i] = acc
    for k in range(n):
        for i in range(k + 1, n):
            r = m[i, k] / m[k, k]
            if r != 0.0:
                for j in range(k + 1, n):
                    m[i, j] -= r * m[k, j]
                rhs[i] -= r * rhs[k]
    for i in range(n - 1, -1, -1):
        acc = 0.0
        for j in range(i + 1, n):
            acc += m[i, j] * thdd[j]
        thdd[i] = (rhs[i] - acc) / m[i, i]
    for i in range(n):
        out[i] = x[n + i]
    out[n] = thdd[0]
    for i in range(1, n):
        out[n + i] = thdd[i] - thdd[i - 1]


@jit
def rk4_steps(
    x: FloatArray,
    tau: FloatArray,
    h: float,
    steps: int,
    p: FloatArray,
    q: FloatArray,
    inertia: FloatArray,
    hh: FloatArray,
    vv: FloatArray,
    damping: FloatArray,
    s_inv_t: FloatArray,
    scratch: FloatArray,
) -> None:  # pragma: no cover - compiled
    """``steps`` RK4 steps of ``h`` of one state ``x`` (2n, updated in place) under the
    joint torques ``tau`` (n, held); ``scratch`` has at least 2n² + 22n entries."""
    n = tau.shape[0]
    nx = 2 * n
    m = scratch[: n * n].reshape((n, n))
    work = scratch[n * n : n * n + 6 * n]
    base = n * n + 6 * n
    k1 = scratch[base : base + nx]
    k2 = scratch[base + nx : base + 2 * nx]
    k3 = scratch[base + 2 * nx : base + 3 * nx]
    k4 = scratch[base + 3 * nx : base + 4 * nx]
    xt = scratch[base + 4 * nx : base + 5 * nx]
    h2 = 0.5 * h
    h6 = h / 6.0
    coef = (p, q, inertia, hh, vv, damping, s_inv_t)
    for _ in range(steps):
        chain_derivative(x, tau, coef, m, work, k1)
        for i in range(nx):
            xt[i] = x[i] + h2 * k1[i]
        chain_derivative(xt, tau, coef, m, work, k2)
        for i in range(nx):
            xt[i] = x[i] + h2 * k2[i]
        chain_derivative(xt, tau, coef, m, work, k3)
        for i in range(nx):
            xt[i] = x[i] + h * k3[i]
        chain_derivative(xt, tau, coef, m, work, k4)
        for i in range(nx):
            x[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@jit
def _rk4_sample(
    i: int, x: FloatArray, tau: FloatArray, h: float, steps: int, coef: Any, scratch: FloatArray
) -> None:  # pragma: no cover - compiled
    """:func:`rk4_steps` of sample ``i`` of a batch; ``coef`` is ``(p, q, inertia, hh, vv,
    damping, s_inv_t)``, the first six with one row a sample."""
    p, q, inertia, hh, vv, damping, s_inv_t = coef
    rk4_steps(
        x[i], tau[i], h, steps, p[i], q[i], inertia[i], hh[i], vv[i], damping[i], s_inv_t,
        scratch,
    )  # fmt: skip


@jit
def rk4_steps_serial(
    x: FloatArray, tau: FloatArray, h: float, steps: int, active: NDArray[np.bool_], *coef: Any
) -> None:  # pragma: no cover - compiled
    """:func:`rk4_steps_batch` on this thread (small batches: no thread start-up)."""
    n = tau.shape[1]
    scratch = np.empty(2 * n * n + 22 * n)
    for i in range(x.shape[0]):
        if active[i]:
            _rk4_sample(i, x, tau, h, steps, coef, scratch)


#: Batches at least this large run on Numba's threads (:func:`rk4_steps_batch`).
PARALLEL_BATCH = 64


def scratch_size(n: int) -> int:
    """Entries of the ``scratch`` array :func:`rk4_steps` needs for n joints."""
    return 2 * n * n + 22 * n


@jit_parallel
def rk4_steps_batch(
    x: FloatArray, tau: FloatArray, h: float, steps: int, active: NDArray[np.bool_], *coef: Any
) -> None:  # pragma: no cover - compiled
    """``steps`` RK4 steps of every active state of the batch ``x`` (N, 2n), in place,
    sample i under ``tau[i]`` (N, n) with its own coefficients ``coef`` = ``(p, q, inertia,
    hh, vv, damping, s_inv_t)`` (rows ``p[i]`` … ``damping[i]``, ``s_inv_t`` shared); the
    samples run in parallel (``numba.prange``)."""
    nb = x.shape[0]
    n = tau.shape[1]
    size = 2 * n * n + 22 * n
    for i in numba.prange(nb):
        if active[i]:
            _rk4_sample(i, x, tau, h, steps, coef, np.empty(size))


# --------------------------------------------------------------------------- Python API


def _states(x: ArrayLike, n: int, batch: int | None) -> FloatArray:
    arr = np.array(x, dtype=float, order="C", ndmin=1)
    want = (2 * n,) if batch is None else (batch, 2 * n)
    if arr.shape != want:
        raise InputError(f"states must have shape {want} (x = [q, q̇]), got {arr.shape}")
    return arr


def rk4(
    coef: ChainCoefficients,
    x: ArrayLike,
    tau: ArrayLike,
    h: float,
    steps: int = 1,
    active: ArrayLike | None = None,
) -> FloatArray:
    """``steps`` RK4 steps of ``h`` of a batch of states under held joint torques.

    Parameters
    ----------
    coef
        The batch's chains (N of them).
    x
        States [q, q̇], shape (N, 2n).
    tau
        Joint torques (all n joints: T·u for actuator torques u), shape (N, n).
    h
        RK4 step (s).
    steps
        Number of steps.
    active
        Which samples to integrate (default all); the others are returned unchanged.

    Returns
    -------
    numpy.ndarray
        The states after ``steps·h`` seconds, shape (N, 2n).

    Raises
    ------
    InputError
        On shapes that do not match ``coef``, a non-positive ``h`` or a negative ``steps``.
    """
    n, nb = coef.n, coef.batch
    xs = _states(x, n, nb)
    t = np.array(tau, dtype=float, order="C", ndmin=2)
    if t.shape != (nb, n):
        raise InputError(f"tau must have shape {(nb, n)} (joint torques), got {t.shape}")
    if not (math.isfinite(h) and h > 0):
        raise InputError(f"h must be a positive number of seconds, got {h!r}")
    if not (isinstance(steps, int) and steps >= 0):
        raise InputError(f"steps must be an integer >= 0, got {steps!r}")
    act = np.ones(nb, dtype=bool) if active is None else np.asarray(active, dtype=bool)
    if act.shape != (nb,):
        raise InputError(f"active must have shape {(nb,)}, got {act.shape}")
    kernel = rk4_steps_batch if nb >= PARALLEL_BATCH else rk4_steps_serial
    kernel(
        xs,
        t,
        float(h),
        int(steps),
        act,
        coef.P,
        coef.Q,
        coef.inertia,
        coef.h,
        coef.v,
        coef.friction,
        coef.s_inv_t,
    )
    return xs


def derivative(coef: ChainCoefficients, x: ArrayLike, tau: ArrayLike) -> FloatArray:
    """ẋ of a batch of states, shape (N, 2n), from the compiled derivative (for tests)."""
    n, nb = coef.n, coef.batch
    xs = _states(x, n, nb)
    t = np.array(tau, dtype=float, order="C", ndmin=2)
    if t.shape != (nb, n):
        raise InputError(f"tau must have shape {(nb, n)} (joint torques), got {t.shape}")
    out = np.empty_like(xs)
    m = np.empty((n, n))
    work = np.empty(6 * n)
    for i in range(nb):
        rows = (coef.P[i], coef.Q[i], coef.inertia[i], coef.h[i], coef.v[i], coef.friction[i])
        chain_derivative(xs[i], t[i], (*rows, coef.s_inv_t), m, work, out[i])
    return out
