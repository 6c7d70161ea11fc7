"""Linearisation of the n-link chain about an equilibrium, and its discretisation (§5.2-5.4).

The state is x = [q − q*, q̇] (for the handstand q* = (π/2, 0, …, 0), the thesis's
x = [q1 − π/2, q2, …, q̇n]) and the input u the actuated joints' torques. About an
equilibrium (q̇ = 0, q̈ = 0, T·u* = φ(q*)), M q̈ − Φ (q − q*) + D q̇ = T (u − u*) with
Φ = −∂φ/∂q, which gives eq. 5.26: A = [[0, I], [M⁻¹Φ, −M⁻¹D]], B = [[0], [M⁻¹T]].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from bioloid.dynamics.chain import PlanarChain
from bioloid.errors import InputError, ModelError, check_positive
from bioloid.units import FloatArray

MAX_CONDITION = 1e13
"""The largest condition number of the mass matrix :func:`linearize` inverts (the gymnast's
is 190, a chain of 200 equal links' 1.6e9; beyond 1e13 the inverse has no digit left)."""

MAX_ANALYSIS_LINKS = 200
"""The largest chain ``bioloid linearize`` and ``bioloid lqr`` analyse (links).

Measured on the 2-core development machine (docs/cli.md): ``lqr`` takes 1 s at 50 links,
1.5-2 s at 100 and 17-21 s at 200 (the QZ step of the Riccati solver grows as n³);
``linearize`` with its rank tests 5 s and 0.6 GB at 200, and at 500 102 s and 7.9 GB before
the SVD of its 1,000 × 499,000 reachability matrix fails.
"""


def _span(v: FloatArray) -> str:
    return f"{v.min():.3g} to {v.max():.3g}" if v.size > 1 else f"{v[0]:.3g}"


def check_analysis_size(n: int, what: str = "the chain") -> None:
    """Refuse a chain of more than :data:`MAX_ANALYSIS_LINKS` links for the analysis commands.

    Raises
    ------
    InputError
        Naming ``n`` and the limit.
    """
    if n > MAX_ANALYSIS_LINKS:
        raise InputError(
            f"{what} has {n} links; linearize and lqr accept at most {MAX_ANALYSIS_LINKS} "
            "(the Riccati and rank computations grow as n³: about 20 s at 200 links, "
            "minutes and gigabytes beyond)"
        )


@dataclass(frozen=True)
class LinearModel:
    """A linear state-space model x' = A x + B u, y = C x + D u (continuous or discrete).

    Attributes
    ----------
    A, B, C, D
        The state-space matrices.
    ts
        Sample time (s); ``None`` for a continuous-time model.
    q_eq, u_eq
        The equilibrium the model was linearised about (rad, N·m).
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray
    ts: float | None = None
    q_eq: FloatArray = field(default_factory=lambda: np.zeros(0))
    u_eq: FloatArray = field(default_factory=lambda: np.zeros(0))

    @property
    def n_states(self) -> int:
        """Order of the system."""
        return int(self.A.shape[0])

    def poles(self) -> FloatArray:
        """Eigenvalues of A, sorted by real part then imaginary part."""
        ev = np.linalg.eigvals(self.A)
        return np.asarray(ev[np.lexsort((ev.imag, ev.real))])

    def reachability_matrix(self) -> FloatArray:
        """[B, AB, …, A^(m−1)B] (eq. 5.38)."""
        blocks = [self.B]
        for _ in range(self.n_states - 1):
            blocks.append(self.A @ blocks[-1])
        return np.hstack(blocks)

    def observability_matrix(self) -> FloatArray:
        """[C; CA; …; CA^(m−1)] (eq. 5.39)."""
        blocks = [self.C]
        for _ in range(self.n_states - 1):
            blocks.append(blocks[-1] @ self.A)
        return np.vstack(blocks)

    def reachability_rank(self) -> int:
        """Rank of the reachability matrix."""
        return int(np.linalg.matrix_rank(self.reachability_matrix()))

    def observability_rank(self) -> int:
        """Rank of the observability matrix."""
        return int(np.linalg.matrix_rank(self.observability_matrix()))

    def zeros(self, output: int, input: int) -> FloatArray:
        """Transmission zeros of the SISO pair (output, input) (Appendix E).

        Finite generalised eigenvalues of the Rosenbrock pencil
        [[A, b], [c, d]] − s·[[I, 0], [0, 0]].
        """
        if not 0 <= output < self.C.shape[0]:
            raise InputError(f"output index must be in 0..{self.C.shape[0] - 1}, got {output}")
        if not 0 <= input < self.B.shape[1]:
            raise InputError(f"input index must be in 0..{self.B.shape[1] - 1}, got {input}")
        m = self.n_states
        top = np.hstack([self.A, self.B[:, [input]]])
        bot = np.hstack([self.C[[output], :], self.D[[output]][:, [input]]])
        pencil = np.vstack([top, bot])
        e = np.zeros((m + 1, m + 1))
        e[:m, :m] = np.eye(m)
        ev = scipy.linalg.eigvals(pencil, e)
        finite = ev[np.isfinite(ev) & (np.abs(ev) < 1e8)]
        return np.asarray(finite[np.lexsort((finite.imag, finite.real))])

    def discretize(self, ts: float) -> LinearModel:
        """Exact zero-order-hold discretisation (eq. 5.33)."""
        if self.ts is not None:
            raise InputError(f"the model is already discrete (Ts = {self.ts})")
        return c2d(self, ts)

    def to_statespace(self) -> object:
        """The model as a python-control ``StateSpace`` (discrete when ``ts`` is set)."""
        import control

        if self.ts is None:
            return control.ss(self.A, self.B, self.C, self.D)
        return control.ss(self.A, self.B, self.C, self.D, self.ts)


def c2d(model: LinearModel, ts: float) -> LinearModel:
    """Zero-order-hold discretisation: Ad = e^{A·Ts}, Bd = ∫₀^Ts e^{Aτ}dτ·B (eq. 5.33)."""
    ts = check_positive("sample time Ts", ts, what="a positive number of seconds")
    m, l_in = model.B.shape
    aug = np.zeros((m + l_in, m + l_in))
    aug[:m, :m] = model.A
    aug[:m, m:] = model.B
    with np.errstate(all="ignore"):
        ex = scipy.linalg.expm(aug * ts)
    if not np.all(np.isfinite(ex)):
        fastest = float(np.max(np.linalg.eigvals(model.A).real, initial=0.0))
        limit = f"below {700.0 / fastest:.3g} s" if fastest > 0 else "a smaller one"
        raise InputError(
            f"sample time Ts = {ts:g} s: the ZOH model e^(A·Ts) overflows double precision "
            f"(fastest unstable pole {fastest:.3g} 1/s); expected Ts {limit}"
        )
    return LinearModel(
        A=ex[:m, :m],
        B=ex[:m, m:],
        C=model.C.copy(),
        D=model.D.copy(),
        ts=ts,
        q_eq=model.q_eq,
        u_eq=model.u_eq,
    )


def equilibrium_input(chain: PlanarChain, q_eq: ArrayLike, tol: float = 1e-9) -> FloatArray:
    """The actuator torques u* that hold the chain still at ``q_eq``.

    Raises
    ------
    ModelError
        If no such input exists (gravity torque on a passive joint is not zero).
    """
    q = np.asarray(q_eq, dtype=float)
    phi = chain.gravity(q)
    u, *_ = np.linalg.lstsq(chain.T, phi, rcond=None)
    resid = phi - chain.T @ u
    scale = max(1.0, float(np.abs(phi).max()))
    if np.abs(resid).max() > tol * scale:
        raise ModelError(
            f"q = {q.tolist()} is not an equilibrium: gravity torque on the passive joints "
            f"is {resid[~chain.params.actuated].tolist()} N·m"
        )
    return np.asarray(u)


def handstand(n: int) -> FloatArray:
    """The upright equilibrium q* = (π/2, 0, …, 0) for CoGs on the link axes."""
    q = np.zeros(n)
    q[0] = np.pi / 2
    return q


def linearize(
    chain: PlanarChain, q_eq: ArrayLike | None = None, *, tol: float = 1e-9
) -> LinearModel:
    """Linearise the chain about an equilibrium, analytically (eqs. 5.18-5.26, n links).

    Parameters
    ----------
    chain
        The chain's equations of motion.
    q_eq
        The equilibrium posture; default the handstand (π/2, 0, …, 0).
    tol
        Relative tolerance on the passive joints' gravity torque at ``q_eq``.

    Returns
    -------
    LinearModel
        Continuous model with state x = [q − q*, q̇], C = I, D = 0.
    """
    n = chain.n
    q = handstand(n) if q_eq is None else np.asarray(q_eq, dtype=float)
    if q.shape != (n,):
        raise InputError(f"q_eq must have n = {n} entries, got shape {q.shape}")
    u_eq = equilibrium_input(chain, q, tol)
    th = chain.absolute_angles(q)
    # ∂g_θ_j/∂θ_j = −(h_j sin θ_j + v_j cos θ_j); g_q = Sᵀ g_θ(Sq)
    dg = -(chain._h * np.sin(th) + chain._v * np.cos(th))
    phi = -(chain.S.T @ np.diag(dg) @ chain.S)
    with np.errstate(all="ignore"):
        m = chain.mass_matrix(q)
        cond = float(np.linalg.cond(m)) if np.all(np.isfinite(m)) else math.inf
    if not cond < MAX_CONDITION:
        p = chain.params
        raise ModelError(
            f"the mass matrix at the equilibrium is singular in double precision (condition "
            f"number {cond:.3g}, above {MAX_CONDITION:g}); expected links of physical sizes, "
            f"got lengths {_span(p.length)} m, masses {_span(p.mass)} kg, inertias "
            f"{_span(p.inertia)} kg·m²"
        )
    minv = np.linalg.inv(m)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = minv @ phi
    a[n:, n:] = -minv @ np.diag(chain.params.friction)
    b = np.zeros((2 * n, chain.T.shape[1]))
    b[n:, :] = minv @ chain.T
    return LinearModel(
        A=a, B=b, C=np.eye(2 * n), D=np.zeros((2 * n, b.shape[1])), ts=None, q_eq=q, u_eq=u_eq
    )


def numeric_jacobian(
    chain: PlanarChain, q_eq: ArrayLike, u_eq: ArrayLike, eps: float = 1e-6
) -> tuple[FloatArray, FloatArray]:
    """Central-difference Jacobians (A, B) of the nonlinear state derivative, for checking."""
    n = chain.n
    x0 = np.concatenate([np.asarray(q_eq, dtype=float), np.zeros(n)])
    u0 = np.asarray(u_eq, dtype=float)
    a = np.zeros((2 * n, 2 * n))
    for i in range(2 * n):
        dx = np.zeros(2 * n)
        dx[i] = eps
        a[:, i] = (chain.state_derivative(x0 + dx, u0) - chain.state_derivative(x0 - dx, u0)) / (
            2 * eps
        )
    b = np.zeros((2 * n, u0.size))
    for j in range(u0.size):
        du = np.zeros(u0.size)
        du[j] = eps
        b[:, j] = (chain.state_derivative(x0, u0 + du) - chain.state_derivative(x0, u0 - du)) / (
            2 * eps
        )
    return a, b
