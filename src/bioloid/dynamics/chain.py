"""Dynamics of a planar n-link chain in the thesis convention (chapter 5).

q1 is the absolute angle of link 1 from +x, q2…qn are relative joint angles, gravity acts
along -y. Each link has a length, a CoG offset along and across its axis, a mass and a planar
inertia about its CoG; any subset of joints is actuated; each joint has viscous friction.

The equations come from the Lagrangian (eqs. 5.4-5.8) written in absolute link angles
θ = S·q (S lower-triangular ones). With every CoG Jacobian column of the form
λ·e(θ_j + β + π/2), the absolute-coordinate mass matrix is

    M_θ[j, k] = P[j, k]·cos(θ_j − θ_k) − Q[j, k]·sin(θ_j − θ_k) + δ_jk·I_j,

with constant P (symmetric) and Q (antisymmetric), and the velocity terms are
c_j = Σ_k (P[j, k]·sin(θ_j − θ_k) + Q[j, k]·cos(θ_j − θ_k))·θ̇_k². In joint coordinates
M(q) = Sᵀ·M_θ·S and bias(q, q̇) = Sᵀ·(c + g_θ) + D·q̇. Every function takes a batch of
states: arrays of shape (..., n).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from bioloid.dynamics.parameters import ChainParameters
from bioloid.errors import InputError
from bioloid.units import FloatArray


@dataclass(frozen=True)
class Energy:
    """Kinetic, potential and total mechanical energy (J), batched like the input."""

    kinetic: FloatArray
    potential: FloatArray

    @property
    def total(self) -> FloatArray:
        """Kinetic plus potential energy (J)."""
        return np.asarray(self.kinetic + self.potential)


class PlanarChain:
    """The equations of motion of a planar n-link chain.

    Parameters
    ----------
    params
        The chain's parameters (``ChainRobot.view(...)`` or built by hand).

    Examples
    --------
    >>> from bioloid.robots import load_chain_robot
    >>> chain = PlanarChain(load_chain_robot("gymnast").view("controller"))
    >>> chain.forward_dynamics([1.5708, 0, 0], [0, 0, 0], [0, 0]).shape
    (3,)
    """

    def __init__(self, params: ChainParameters) -> None:
        self.params = params
        n = params.n
        self.n = n
        self.S = np.tril(np.ones((n, n)))
        self.T = params.input_matrix()
        # lam[i, j], beta[i, j]: CoG i's Jacobian column for absolute angle j
        lam = np.zeros((n, n))
        beta = np.zeros((n, n))
        rho = np.hypot(params.com_along, params.com_across)
        for i in range(n):
            lam[i, :i] = params.length[:i]
            lam[i, i] = rho[i]
            beta[i, i] = np.arctan2(params.com_across[i], params.com_along[i])
        m = params.mass
        # P[j,k] = Σ_i m_i λ_ij λ_ik cos(β_ij − β_ik), Q likewise with sin
        dbeta = beta[:, :, None] - beta[:, None, :]
        w = m[:, None, None] * lam[:, :, None] * lam[:, None, :]
        self.P = np.einsum("ijk->jk", w * np.cos(dbeta))
        self.Q = np.einsum("ijk->jk", w * np.sin(dbeta))
        # gravity in absolute coordinates: g_θ_j = g·(h_j cos θ_j − v_j sin θ_j)
        tail = np.array([m[j + 1 :].sum() for j in range(n)])
        self._h = params.gravity * (tail * params.length + m * params.com_along)
        self._v = params.gravity * (m * params.com_across)
        self._inertia = params.inertia
        self._friction = params.friction

    # ------------------------------------------------------------------ base parameters

    @property
    def n_base(self) -> int:
        """Number of base parameters: n diagonal inertias, n(n−1)/2 of P and of Q, 2n gravity."""
        n = self.n
        return 3 * n + n * (n - 1)

    def base_parameters(self) -> FloatArray:
        """The chain's base parameters θ: the dynamics (M, bias, gravity) are linear in them.

        Layout: ``[P_jj + I_j (n), P_jk for j < k, Q_jk for j < k, h (n), v (n)]`` where h
        and v are the gravity coefficients of g_θ_j = h_j·cos θ_j − v_j·sin θ_j. Viscous
        friction is not part of θ. Any two chains with the same θ have the same motion.
        """
        iu = np.triu_indices(self.n, 1)
        diag = np.diag(self.P) + self._inertia
        return np.concatenate([diag, self.P[iu], self.Q[iu], self._h, self._v])

    @classmethod
    def from_base_parameters(
        cls,
        template: ChainParameters,
        theta: ArrayLike,
        friction: ArrayLike | None = None,
    ) -> PlanarChain:
        """A chain whose dynamics are the base parameters ``theta`` (see :meth:`base_parameters`).

        ``template`` gives n, the actuated joints and gravity; its masses and lengths are kept
        only for the kinematic helpers (joint and CoG positions, potential energy), which do
        not follow ``theta``. The dynamics (mass matrix, bias, gravity, forward and inverse
        dynamics) and the CoG's horizontal position sign (through ``gravity``) do.

        Raises
        ------
        InputError
            If ``theta`` does not have :attr:`n_base` finite entries.
        """
        n = template.n
        if friction is not None:
            fr = np.broadcast_to(np.asarray(friction, dtype=float), (n,)).copy()
            if not np.all(np.isfinite(fr)):
                raise InputError(f"friction must be finite, got {fr.tolist()}")
            template = dataclasses.replace(template, friction=fr)
        chain = cls(template)
        th = np.asarray(theta, dtype=float).reshape(-1)
        if th.size != chain.n_base or not np.all(np.isfinite(th)):
            raise InputError(
                f"theta must have {chain.n_base} finite base parameters for n = {n}, "
                f"got {th.size} entries"
            )
        k = n * (n - 1) // 2
        iu = np.triu_indices(n, 1)
        p = np.zeros((n, n))
        p[iu] = th[n : n + k]
        p = p + p.T
        p[np.arange(n), np.arange(n)] = th[:n]
        q = np.zeros((n, n))
        q[iu] = th[n + k : n + 2 * k]
        q = q - q.T
        chain.P, chain.Q = p, q
        chain._inertia = np.zeros(n)
        chain._h = th[n + 2 * k : 2 * n + 2 * k].copy()
        chain._v = th[2 * n + 2 * k :].copy()
        return chain

    def _unit_chains(self) -> list[PlanarChain]:
        """The chains whose only base parameter is θ_k = 1, k = 0…n_base−1 (cached)."""
        units: list[PlanarChain] | None = getattr(self, "_units", None)
        if units is None:
            zero = np.zeros(self.n)
            units = [
                PlanarChain.from_base_parameters(self.params, e, friction=zero)
                for e in np.eye(self.n_base)
            ]
            self._units = units
        return units

    def regressor(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> FloatArray:
        """Y(q, q̇, q̈), shape (..., n, n_base): inverse dynamics without friction is Y·θ.

        Column k is the inverse dynamics of the chain whose only base parameter is θ_k = 1
        (the dynamics are linear in θ); friction D·q̇ is left out, to be regressed apart.
        """
        cols = [unit.inverse_dynamics(q, qd, qdd) for unit in self._unit_chains()]
        return np.stack(cols, axis=-1)

    def momentum_regressor(self, q: ArrayLike, qd: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Regressors of the Lagrange equations in integral form, shapes (..., n, n_base).

        Returns ``(Yp, Yf)`` with the generalised momentum ``M(q)·q̇ = Yp·θ`` and the
        remaining force ``∂T/∂q − ∂U/∂q = Yf·θ``, so that over any interval
        ``Δ(Yp·θ) − ∫ Yf·θ dt + D·Δq = ∫ τ dt``: no accelerations are needed. ∂T/∂q is
        a central difference of M(q) in each joint angle.
        """
        q = self._q(q)
        qd = self._q(qd, "qd")
        trig = self._trig(q)
        eps = 1e-6
        shifted = [(self._trig(q + eps * e), self._trig(q - eps * e)) for e in np.eye(self.n)]
        yp, yf = [], []
        for unit in self._unit_chains():
            yp.append(np.einsum("...jk,...k->...j", unit._mass(*trig), qd))
            dt_dq = np.stack(
                [
                    np.einsum(
                        "...j,...jk,...k->...", qd, unit._mass(*plus) - unit._mass(*minus), qd
                    )
                    / (4 * eps)
                    for plus, minus in shifted
                ],
                axis=-1,
            )
            yf.append(dt_dq - unit.gravity(q))
        return np.stack(yp, axis=-1), np.stack(yf, axis=-1)

    # ------------------------------------------------------------------ helpers

    def _q(self, q: ArrayLike, name: str = "q") -> FloatArray:
        arr = np.asarray(q, dtype=float)
        if arr.ndim == 0 or arr.shape[-1] != self.n:
            raise InputError(f"{name} must have last dimension n = {self.n}, got shape {arr.shape}")
        return arr

    @staticmethod
    def _rsum(x: FloatArray, axis: int) -> FloatArray:
        """Reverse cumulative sum: (Sᵀ·x) along ``axis`` for S lower-triangular ones."""
        return np.flip(np.cumsum(np.flip(x, axis), axis=axis), axis)

    def _trig(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """cos(θ_j − θ_k) and sin(θ_j − θ_k), shape (..., n, n), from n sines and cosines."""
        th = np.cumsum(q, axis=-1)
        c, s = np.cos(th), np.sin(th)
        cc = c[..., :, None] * c[..., None, :] + s[..., :, None] * s[..., None, :]
        ss = s[..., :, None] * c[..., None, :] - c[..., :, None] * s[..., None, :]
        return cc, ss

    def absolute_angles(self, q: ArrayLike) -> FloatArray:
        """Absolute link angles θ_i = q_1 + … + q_i (rad)."""
        return np.asarray(np.cumsum(self._q(q), axis=-1))

    # ------------------------------------------------------------------ dynamics

    def mass_matrix(self, q: ArrayLike) -> FloatArray:
        """The joint-space mass matrix M(q), shape (..., n, n)."""
        return self._mass(*self._trig(self._q(q)))

    def _mass(self, cd: FloatArray, sd: FloatArray) -> FloatArray:
        m_abs = self.P * cd - self.Q * sd
        idx = np.arange(self.n)
        m_abs[..., idx, idx] += self._inertia
        return self._rsum(self._rsum(m_abs, -1), -2)

    def _coriolis(self, cd: FloatArray, sd: FloatArray, qd: FloatArray) -> FloatArray:
        thd = np.cumsum(qd, axis=-1)
        c_abs = np.einsum("...jk,...k->...j", self.P * sd + self.Q * cd, thd**2)
        return self._rsum(c_abs, -1)

    def _mass_and_bias(self, q: ArrayLike, qd: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """M(q) and bias(q, q̇) from one evaluation of the angle differences' trigonometry."""
        q = self._q(q)
        qd = self._q(qd, "qd")
        cd, sd = self._trig(q)
        bias = self._coriolis(cd, sd, qd) + self.gravity(q) + qd * self._friction
        return self._mass(cd, sd), bias

    def gravity(self, q: ArrayLike) -> FloatArray:
        """Gravity torques ∂U/∂q, shape (..., n)."""
        th = self.absolute_angles(q)
        g_abs = self._h * np.cos(th) - self._v * np.sin(th)
        return self._rsum(g_abs, -1)

    def coriolis(self, q: ArrayLike, qd: ArrayLike) -> FloatArray:
        """Coriolis and centrifugal torques h(q, q̇) of eq. 5.9, shape (..., n)."""
        return self._coriolis(*self._trig(self._q(q)), self._q(qd, "qd"))

    def friction(self, qd: ArrayLike) -> FloatArray:
        """Viscous friction torques D·q̇, shape (..., n)."""
        return np.asarray(self._q(qd, "qd") * self._friction)

    def bias(self, q: ArrayLike, qd: ArrayLike) -> FloatArray:
        """All velocity- and position-dependent torques: h + φ + D·q̇, shape (..., n)."""
        return self.coriolis(q, qd) + self.gravity(q) + self.friction(qd)

    def joint_torques(self, u: ArrayLike, batch_shape: tuple[int, ...] = ()) -> FloatArray:
        """Map actuator torques u (..., l) to joint torques T·u (..., n)."""
        u_arr = np.asarray(u, dtype=float)
        l_in = self.T.shape[1]
        if u_arr.ndim == 0 or u_arr.shape[-1] != l_in:
            raise InputError(
                f"u must have last dimension {l_in} (actuated joints), got shape {u_arr.shape}"
            )
        return np.asarray(u_arr @ self.T.T)

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, u: ArrayLike) -> FloatArray:
        """Joint accelerations q̈ = M⁻¹(T·u − bias), shape (..., n)."""
        m, bias = self._mass_and_bias(q, qd)
        rhs = self.joint_torques(u) - bias
        return np.asarray(np.linalg.solve(m, rhs[..., None])[..., 0])

    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> FloatArray:
        """Joint torques M·q̈ + bias needed for the motion, shape (..., n) (all joints)."""
        qdd = self._q(qdd, "qdd")
        m, bias = self._mass_and_bias(q, qd)
        return np.asarray(np.einsum("...jk,...k->...j", m, qdd) + bias)

    def state_derivative(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """ẋ for x = [q, q̇] (absolute q, not the thesis's shifted state)."""
        x = np.asarray(x, dtype=float)
        q, qd = x[..., : self.n], x[..., self.n :]
        return np.concatenate([qd, self.forward_dynamics(q, qd, u)], axis=-1)

    # ------------------------------------------------------------------ kinematics & energy

    def joint_positions(self, q: ArrayLike) -> FloatArray:
        """Positions of joints 1…n and the chain's tip, shape (..., n + 1, 2) (m)."""
        th = self.absolute_angles(q)
        seg = self.params.length * np.stack([np.cos(th), np.sin(th)], axis=-1).swapaxes(-1, -2)
        pts = np.cumsum(seg, axis=-1)
        zero = np.zeros((*pts.shape[:-1], 1))
        return np.asarray(np.concatenate([zero, pts], axis=-1).swapaxes(-1, -2))

    def com_positions(self, q: ArrayLike) -> FloatArray:
        """Position of each link's CoG, shape (..., n, 2) (m)."""
        th = self.absolute_angles(q)
        joints = self.joint_positions(q)[..., :-1, :]
        c, s = np.cos(th), np.sin(th)
        a, b = self.params.com_along, self.params.com_across
        off = np.stack([a * c - b * s, a * s + b * c], axis=-1)
        return np.asarray(joints + off)

    def com(self, q: ArrayLike) -> FloatArray:
        """The whole chain's CoG, shape (..., 2) (m)."""
        m = self.params.mass
        return np.asarray(np.einsum("...ik,i->...k", self.com_positions(q), m) / m.sum())

    def energy(self, q: ArrayLike, qd: ArrayLike) -> Energy:
        """Kinetic energy ½q̇ᵀMq̇ and potential energy Σ m g y (J)."""
        qd = self._q(qd, "qd")
        m = self.mass_matrix(q)
        kin = 0.5 * np.einsum("...j,...jk,...k->...", qd, m, qd)
        y = self.com_positions(q)[..., 1]
        pot = self.params.gravity * (y @ self.params.mass)
        return Energy(kinetic=np.asarray(kin), potential=np.asarray(pot))
