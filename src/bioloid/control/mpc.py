"""Constrained linear-quadratic control: the DLQR where it respects the limits, MPC where not.

Near the hand friction where the handstand's slow mode is close to uncontrollable
(docs/control.md), the DLQR answers a lean of a few milliradians with a hip motion that
runs into the hips' −11.7° stop (§4.1) within a tenth of a second. :class:`ConstrainedLQR`
keeps the DLQR's law while its predicted closed-loop path stays inside box limits on the
torques and on the actuated joints' angles, and otherwise solves the model-predictive
control problem

    min Σₖ xₖᵀQxₖ + uₖᵀRuₖ + x_Nᵀ P x_N   s.t.  x₊ = A x + B u,  u ∈ U,  q_act ∈ Q_box,

over ``horizon`` samples, with P the DLQR's Riccati solution, so that without active
limits the two laws coincide (the MPC's unconstrained solution *is* the DLQR). The QP is
dense (inputs only, states condensed out) and solved by the compiled dual active-set method
of :mod:`bioloid.control.qp` (Goldfarb–Idnani), exact like the qpOASES active sets it
replaced (through casadi: the same decisions, ``tests/control/test_qp.py``; ProxQP and
OSQP, at their tolerances, balanced fewer Monte Carlo samples). H is constant, so its
factor is computed once; a solve costs O(n²) per active-set change, no per-step set-up.
If the QP fails, the clipped DLQR law is used and counted in :attr:`fallbacks`.

With ``soft`` = ρ > 0 the state limits become soft: one slack sⱼ ≥ 0 per constrained
state, shared by the whole horizon, widens its bounds to [lower − sⱼ, upper + sⱼ], and
J + ρ·Σⱼ(2sⱼ + sⱼ²) is minimised instead (the QP's ½zᵀHz + gᵀz carries ρ on both terms).
The QP is then feasible for every state, so the law never falls back for want of a
feasible path; the linear term makes the penalty exact: wherever the hard QP is feasible
and ρ exceeds the sum of each state's multipliers, both give the same solution (sⱼ = 0).
The torque limits stay hard.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from bioloid.control.qp import OPTIMAL, inverse_cholesky, solve_qp
from bioloid.errors import InputError, check_nonnegative
from bioloid.units import FloatArray

#: Solves between refactorisations of the QP's warm-started factors (0: every solve builds
#: them anew from H's for the last active set; the updates' rounding, amplified by H's
#: condition number of about 1e11, would otherwise move u by up to 2e-6 N·m over a run).
QP_REFRESH = 0


class ConstrainedLQR:
    """DLQR with box limits on inputs and on chosen states, enforced by MPC when active.

    Parameters
    ----------
    A, B
        Discrete model x₊ = A·x + B·u (deviations from the operating point).
    Q, R
        Weights (matrices).
    horizon
        Prediction horizon (samples).
    u_lower, u_upper
        Input bounds (deviations), shape (m,).
    states
        Indices of the constrained states.
    x_lower, x_upper
        Their bounds (deviations), one per index.
    soft
        Price ρ ≥ 0 of the state limits' slacks (see the module docstring); 0 (default)
        keeps them hard.
    """

    def __init__(
        self,
        A: ArrayLike,
        B: ArrayLike,
        Q: ArrayLike,
        R: ArrayLike,
        *,
        horizon: int,
        u_lower: ArrayLike,
        u_upper: ArrayLike,
        states: ArrayLike,
        x_lower: ArrayLike,
        x_upper: ArrayLike,
        soft: float = 0.0,
    ) -> None:
        a = np.asarray(A, dtype=float)
        b = np.asarray(B, dtype=float)
        q = np.asarray(Q, dtype=float)
        r = np.asarray(R, dtype=float)
        nx, nu = b.shape
        if not (isinstance(horizon, int) and horizon >= 1):
            raise InputError(f"horizon must be a positive number of samples, got {horizon!r}")
        idx = np.asarray(states, dtype=int).reshape(-1)
        lo = np.asarray(x_lower, dtype=float).reshape(-1)
        hi = np.asarray(x_upper, dtype=float).reshape(-1)
        if not (lo.size == hi.size == idx.size and np.all(lo < hi)):
            raise InputError(
                f"state bounds need lower < upper, one pair per index, got {lo.tolist()}, "
                f"{hi.tolist()} for {idx.tolist()}"
            )
        self.soft = check_nonnegative("soft", soft, what="a finite price")
        self.u_lower = np.asarray(u_lower, dtype=float).reshape(nu)
        self.u_upper = np.asarray(u_upper, dtype=float).reshape(nu)
        if not np.all(self.u_lower < self.u_upper):
            raise InputError(
                f"input bounds need lower < upper, got {self.u_lower.tolist()}, "
                f"{self.u_upper.tolist()}"
            )
        n = horizon
        p = scipy.linalg.solve_discrete_are(a, b, q, r)
        self.K = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
        # condensed prediction of x_1..x_N: X = Φ x0 + Γ U
        phi = np.zeros((n * nx, nx))
        gam = np.zeros((n * nx, n * nu))
        powers = [np.eye(nx)]
        for _ in range(n):
            powers.append(a @ powers[-1])
        for k in range(n):
            phi[k * nx : (k + 1) * nx] = powers[k + 1]
            for j in range(k + 1):
                gam[k * nx : (k + 1) * nx, j * nu : (j + 1) * nu] = powers[k - j] @ b
        qbar = scipy.linalg.block_diag(*([q] * (n - 1) + [p]))
        rbar = scipy.linalg.block_diag(*([r] * n))
        h = gam.T @ qbar @ gam + rbar
        self._f = gam.T @ qbar @ phi
        sel = np.zeros((n * idx.size, n * nx))
        for k in range(n):
            sel[k * idx.size + np.arange(idx.size), k * nx + idx] = 1.0
        self._sphi = sel @ phi
        self._sgam = sel @ gam
        # soft limits: decision z = (U, s); rows Γ U − s ≤ upper − free, Γ U + s ≥ lower − free
        self._ns = idx.size if self.soft > 0 else 0
        a_rows = self._sgam
        if self._ns:
            h = scipy.linalg.block_diag(h, self.soft * np.eye(self._ns))
            ones = np.tile(np.eye(self._ns), (n, 1))
            a_rows = np.vstack([np.hstack([self._sgam, -ones]), np.hstack([self._sgam, ones])])
        self._h = 0.5 * (h + h.T)
        self._xlo = np.tile(lo, n)
        self._xhi = np.tile(hi, n)
        self._ulo = np.tile(self.u_lower, n)
        self._uhi = np.tile(self.u_upper, n)
        # the QP's constant parts: the slacks' price and bounds, the rows' open sides
        ns, rows = self._ns, self._xlo.size
        self._g_slack = np.full(ns, self.soft)
        self._open = np.full(rows if ns else 0, np.inf)
        self._lbz = np.concatenate([self._ulo, np.zeros(ns)])
        self._ubz = np.concatenate([self._uhi, np.full(ns, np.inf)])
        # the DLQR's own predicted path: x_k = (A − BK)^k x0, u_k = −K x_k
        acl = a - b @ self.K
        path = [np.eye(nx)]
        for _ in range(n):
            path.append(acl @ path[-1])
        self._cl_states = sel @ np.vstack(path[1:])
        self._cl_inputs = -np.vstack([self.K @ m for m in path[:-1]])
        self.horizon = n
        self._nu = nu
        self._rows = np.ascontiguousarray(a_rows, dtype=float)
        self._j0 = inverse_cholesky(self._h)
        self._max_iter = 50 * (self._h.shape[0] + self._rows.shape[0])
        #: Samples on which the QP was solved, and on which it failed (DLQR used).
        self.solves = 0
        self.fallbacks = 0
        #: The last solve's constraints added and dropped, and the size of the active set
        #: it leaves (with its factors) as the next solve's warm start.
        self.qp_info = np.zeros(4, dtype=np.int64)
        nz = self._h.shape[0]
        self._jm, self._rr = np.zeros((nz, nz)), np.zeros((nz, nz))
        self._active = np.zeros(nz, dtype=np.int64)

    def reset(self) -> None:
        """Forget the warm start (a new run's first QP starts cold)."""
        self.qp_info[:] = 0

    def __call__(self, x: ArrayLike) -> FloatArray:
        """The input deviation for the state deviation ``x``."""
        x0 = np.asarray(x, dtype=float)
        u_path = self._cl_inputs @ x0
        x_path = self._cl_states @ x0
        if (
            np.all(u_path >= self._ulo - 1e-12)
            and np.all(u_path <= self._uhi + 1e-12)
            and np.all(x_path >= self._xlo)
            and np.all(x_path <= self._xhi)
        ):
            return np.asarray(u_path[: self._nu])
        self.solves += 1
        z = np.empty(self._h.shape[0])
        g, lba, uba = self.qp_vectors(x0)
        status = solve_qp(
            self._j0, g, self._rows, lba, uba, self._lbz, self._ubz, z, self._max_iter,
            self._jm, self._rr, self._active, self.qp_info, QP_REFRESH,
        )  # fmt: skip
        u = z[: self._nu * self.horizon]
        if not (status == OPTIMAL and np.all(np.isfinite(u))):
            self.fallbacks += 1
            return np.asarray(np.clip(u_path[: self._nu], self.u_lower, self.u_upper))
        return np.asarray(u[: self._nu])

    def qp_vectors(self, x0: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The QP's linear term g and its rows' bounds lba, uba at the state ``x0``.

        The QP is ½zᵀHz + gᵀz, lba ≤ A z ≤ uba, lbz ≤ z ≤ ubz with H, A, lbz, ubz fixed
        (:meth:`qp_matrices`); z = (U, s).
        """
        free = self._sphi @ x0
        g = np.concatenate([self._f @ x0, self._g_slack])
        # soft: the upper rows (Γ U − s) have no lower side, the lower rows (Γ U + s) no upper
        lba = np.concatenate([-self._open, self._xlo - free])
        uba = np.concatenate([self._xhi - free, self._open])
        return g, lba, uba

    def qp_matrices(self) -> dict[str, FloatArray]:
        """The QP's fixed parts: ``H``, ``A``, ``lbz``, ``ubz``, and ``J0`` (H's
        :func:`~bioloid.control.qp.inverse_cholesky`); the compiled loop's copy of them."""
        return {
            "H": self._h,
            "A": self._rows,
            "lbz": self._lbz,
            "ubz": self._ubz,
            "J0": self._j0,
        }

    def law_arrays(self) -> dict[str, Any]:
        """What :meth:`__call__` computes with, for the compiled loop: the DLQR's predicted
        inputs and states (``cl_inputs``, ``cl_states``) and their bounds (``ulo``, ``uhi``,
        ``xlo``, ``xhi``), the QP's vectors' parts (``F``, ``sphi``, ``g_slack``, ``n_open``:
        the rows' open sides), the fallback's clip (``u_lower``, ``u_upper``),
        ``max_iter``, ``refresh``, and :meth:`qp_matrices`."""
        return {
            "cl_inputs": self._cl_inputs,
            "cl_states": self._cl_states,
            "ulo": self._ulo,
            "uhi": self._uhi,
            "xlo": self._xlo,
            "xhi": self._xhi,
            "F": self._f,
            "sphi": self._sphi,
            "g_slack": self._g_slack,
            "n_open": self._open.size,
            "u_lower": self.u_lower,
            "u_upper": self.u_upper,
            "max_iter": self._max_iter,
            "refresh": QP_REFRESH,
            **self.qp_matrices(),
        }
