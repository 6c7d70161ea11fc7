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
dense (inputs only, states condensed out) and solved by qpOASES through casadi's ``conic``
interface: an exact active-set method (ProxQP and OSQP, at their tolerances, balanced fewer
Monte Carlo samples). If the QP fails, the clipped DLQR law is used and counted in
:attr:`fallbacks`.

With ``soft`` = ρ > 0 the state limits become soft: one slack sⱼ ≥ 0 per constrained
state, shared by the whole horizon, widens its bounds to [lower − sⱼ, upper + sⱼ], and
J + ρ·Σⱼ(2sⱼ + sⱼ²) is minimised instead (the QP's ½zᵀHz + gᵀz carries ρ on both terms).
The QP is then feasible for every state, so the law never falls back for want of a
feasible path; the linear term makes the penalty exact: wherever the hard QP is feasible
and ρ exceeds the sum of each state's multipliers, both give the same solution (sⱼ = 0).
The torque limits stay hard.
"""

from __future__ import annotations

import io
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager, redirect_stdout
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from bioloid.errors import InputError, check_nonnegative
from bioloid.units import FloatArray


@contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence standard output, Python's and file descriptor 1, while qpOASES may print.

    casadi routes its C++ output through ``sys.stdout``, the library may also write to the
    descriptor directly; both are sent away for the duration.
    """
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        with redirect_stdout(io.StringIO()):
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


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
        import casadi as ca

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
        self._ca = ca
        self._hd = ca.DM(self._h)
        self._ad = ca.DM(a_rows)
        with _quiet_stdout():  # qpOASES's licence banner would land in --json output
            self._qp: Any = ca.conic(
                "mpc",
                "qpoases",
                {"h": self._hd.sparsity(), "a": self._ad.sparsity()},
                {"error_on_fail": False, "printLevel": "none"},
            )
        #: Samples on which the QP was solved, and on which it failed (DLQR used).
        self.solves = 0
        self.fallbacks = 0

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
        ca = self._ca
        free = self._sphi @ x0
        # qpOASES reports a failed homotopy ("QP is infeasible") on standard output whatever
        # its printLevel, once a process has made more than one solver: it would land in a
        # --json report (the failure is counted in `fallbacks` instead)
        g = np.concatenate([self._f @ x0, self._g_slack])
        # soft: the upper rows (Γ U − s) have no lower side, the lower rows (Γ U + s) no upper
        lba = np.concatenate([-self._open, self._xlo - free])
        uba = np.concatenate([self._xhi - free, self._open])
        with _quiet_stdout():
            sol = self._qp(
                h=self._hd,
                g=ca.DM(g),
                a=self._ad,
                lba=ca.DM(lba),
                uba=ca.DM(uba),
                lbx=ca.DM(self._lbz),
                ubx=ca.DM(self._ubz),
            )
        u = np.asarray(sol["x"], dtype=float).reshape(-1)[: self._nu * self.horizon]
        if not (self._qp.stats().get("success", False) and np.all(np.isfinite(u))):
            self.fallbacks += 1
            return np.asarray(np.clip(u_path[: self._nu], self.u_lower, self.u_upper))
        return np.asarray(u[: self._nu])
