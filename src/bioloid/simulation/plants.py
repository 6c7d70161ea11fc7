"""Plants: the simulated gymnast behind one interface, on MuJoCo or on the planar chain.

Both plants use the thesis's joint coordinates (q1 absolute from +x, q2, q3 relative) and
take the torques of the actuated joints (N·m). ``step(u, dt)`` holds ``u`` for ``dt``
seconds, integrating with the plant's own fixed step ``h`` (``dt`` must be a multiple of it).
With the CoGs on the link axes both integrate the same equations with the same RK4 scheme,
so they agree to round-off (tests/simulation/test_plants.py: < 1e-6 rad over 2 s).
"""

from __future__ import annotations

import math
from itertools import accumulate
from typing import Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from bioloid.dynamics import ChainView, PlanarChain
from bioloid.errors import InputError
from bioloid.robots import ChainRobot, load_chain_robot
from bioloid.units import FloatArray

PlantKind = Literal["planar", "mujoco"]


@runtime_checkable
class Plant(Protocol):
    """A simulated chain robot that a closed loop can step.

    Attributes
    ----------
    robot
        The robot data the plant was built from.
    h
        The plant's integration step (s).
    com
        Where the plant's CoGs are: ``"real"`` (Table 4.1's offsets) or ``"axis"`` (on the
        link axes, the controller's model); the task's CoG is computed on the same chain.
    """

    robot: ChainRobot
    h: float
    com: Literal["real", "axis"]

    @property
    def n(self) -> int:
        """Number of joints."""
        ...

    @property
    def q(self) -> FloatArray:
        """Joint angles (rad), thesis convention, shape (n,)."""
        ...

    @property
    def qd(self) -> FloatArray:
        """Joint rates (rad/s), shape (n,)."""
        ...

    @property
    def t(self) -> float:
        """Simulated time (s)."""
        ...

    def reset(self, q: ArrayLike, qd: ArrayLike | None = None) -> None:
        """Put the robot at ``q`` with rates ``qd`` (default at rest) and the clock at 0."""
        ...

    def step(self, u: ArrayLike, dt: float) -> None:
        """Hold the actuated-joint torques ``u`` (N·m) for ``dt`` seconds."""
        ...

    def torso_rate(self) -> float:
        """Absolute angular rate of the gyroscope's body (rad/s, about the bar axis)."""
        ...


def plant_substeps(dt: float, h: float) -> int:
    """The number of plant steps ``h`` in ``dt`` (s), which must be a whole multiple of it."""
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"dt must be a positive number of seconds, got {dt!r}")
    k = round(dt / h)
    if k < 1 or abs(k * h - dt) > 1e-9 * max(dt, 1.0):
        raise InputError(f"dt = {dt!r} s must be a whole multiple of the plant step h = {h!r} s")
    return int(k)


def _check_h(h: float) -> float:
    if not (math.isfinite(h) and h > 0):
        raise InputError(f"plant step h must be a positive number of seconds, got {h!r}")
    return float(h)


class _GymnastPlant:
    """What the gymnast's two plants share: the robot, the CoG placement, friction, the step,
    the gyro's link and the check of a start state."""

    def __init__(
        self, robot: ChainRobot | None, com: Literal["real", "axis"], friction: bool, h: float
    ) -> None:
        self.robot = robot if robot is not None else load_chain_robot("gymnast")
        if com not in ("real", "axis"):
            raise InputError(f"com must be 'real' or 'axis', got {com!r}")
        self.com = com
        self.friction = friction
        self.h = _check_h(h)
        self._gyro = self.robot.gyro_link

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.robot.n

    def _start(self, q: ArrayLike, qd: ArrayLike | None) -> tuple[FloatArray, FloatArray]:
        """``q`` and ``qd`` (default rest) as arrays of n entries each, checked."""
        q_arr = np.asarray(q, dtype=float).reshape(-1)
        qd_arr = np.zeros(self.n) if qd is None else np.asarray(qd, dtype=float).reshape(-1)
        if q_arr.size != self.n or qd_arr.size != self.n:
            raise InputError(
                f"q and qd must have n = {self.n} entries, got {q_arr.size} and {qd_arr.size}"
            )
        return q_arr, qd_arr


class PlanarPlant(_GymnastPlant):
    """The planar n-link chain (:class:`bioloid.dynamics.PlanarChain`) with fixed-step RK4.

    Parameters
    ----------
    robot
        Robot data (default: the gymnast).
    com
        ``"real"`` (Table 4.1 CoG offsets, the simulator of chapter 4) or ``"axis"``.
    friction
        Include the joints' viscous friction (hand-bar 0.3 N·m·s/rad).
    h
        RK4 step (s).
    torque_limit
        Clamp of each actuated joint's torque (N·m), as the MuJoCo motors' ``ctrlrange``;
        default: servos × 1 N·m from the data.
    """

    def __init__(
        self,
        robot: ChainRobot | None = None,
        *,
        com: Literal["real", "axis"] = "real",
        friction: bool = True,
        h: float = 1e-3,
        torque_limit: ArrayLike | None = None,
    ) -> None:
        super().__init__(robot, com, friction, h)
        view: ChainView = "real" if com == "real" else "controller"
        self.chain = PlanarChain(self.robot.view(view, friction=friction))
        act = [j for j in self.robot.joints if j.actuated]
        self.torque_limit = (
            np.array([max(j.servos, 1) * 1.0 for j in act])
            if torque_limit is None
            else np.broadcast_to(np.asarray(torque_limit, dtype=float), (len(act),)).copy()
        )
        self._T = self.chain.T
        ch = self.chain
        # the chain's coefficients as floats for _f; τ_q = Sᵀ·τ_θ  ⇒  τ_θ = S⁻ᵀ·τ_q
        self._coef = (
            ch.P.tolist(),
            ch.Q.tolist(),
            np.asarray(ch.params.inertia, dtype=float).tolist(),
            np.asarray(ch._h, dtype=float).tolist(),
            np.asarray(ch._v, dtype=float).tolist(),
            np.asarray(ch.params.friction, dtype=float).tolist(),
            np.linalg.inv(ch.S.T).tolist(),
        )
        self._x = np.zeros(2 * self.n)
        self._t = 0.0

    @property
    def q(self) -> FloatArray:
        """Joint angles (rad)."""
        return self._x[: self.n].copy()

    @property
    def qd(self) -> FloatArray:
        """Joint rates (rad/s)."""
        return self._x[self.n :].copy()

    @property
    def t(self) -> float:
        """Simulated time (s)."""
        return self._t

    def reset(self, q: ArrayLike, qd: ArrayLike | None = None) -> None:
        """Put the robot at ``q``, ``qd`` (default rest), time 0."""
        self._x = np.concatenate(self._start(q, qd))
        self._t = 0.0

    def _f(self, x: list[float], tau: list[float]) -> list[float]:
        # The chain's equations for one state, written out in absolute angles θ = S·q
        # (the same P, Q, h, v as PlanarChain): M_θ·θ̈ = S⁻ᵀ(τ − D·q̇) − c − g_θ, q̈ = S⁻¹·θ̈.
        # Python floats, not NumPy: for a handful of joints NumPy's per-call overhead is
        # most of the cost (5x slower; tests/simulation/test_plants.py checks it against
        # PlanarChain.state_derivative).
        n = self.n
        p_, q_, inertia, hh, vv, damping, s_inv_t = self._coef
        qd = x[n:]
        th = list(accumulate(x[:n]))
        thd2 = [w * w for w in accumulate(qd)]
        c = [math.cos(t) for t in th]
        s = [math.sin(t) for t in th]
        drive = [tau[k] - damping[k] * qd[k] for k in range(n)]
        m = [[0.0] * n for _ in range(n)]
        rhs = [0.0] * n
        for i in range(n):
            ci, si, pi, qi, mi = c[i], s[i], p_[i], q_[i], m[i]
            acc = sum(a * b for a, b in zip(s_inv_t[i], drive, strict=True))
            acc -= hh[i] * ci - vv[i] * si
            for j in range(n):
                cd = ci * c[j] + si * s[j]  # cos(θi − θj)
                sd = si * c[j] - ci * s[j]  # sin(θi − θj)
                mi[j] = pi[j] * cd - qi[j] * sd
                acc -= (pi[j] * sd + qi[j] * cd) * thd2[j]
            mi[i] += inertia[i]
            rhs[i] = acc
        # M_θ is symmetric positive definite: Gaussian elimination needs no pivoting
        for k in range(n):
            mk = m[k]
            for i in range(k + 1, n):
                r = m[i][k] / mk[k]
                if r:
                    mi = m[i]
                    for j in range(k + 1, n):
                        mi[j] -= r * mk[j]
                    rhs[i] -= r * rhs[k]
        thdd = [0.0] * n
        for i in range(n - 1, -1, -1):
            mi = m[i]
            thdd[i] = (rhs[i] - sum(mi[j] * thdd[j] for j in range(i + 1, n))) / mi[i]
        return [*qd, thdd[0], *(thdd[i] - thdd[i - 1] for i in range(1, n))]

    def step(self, u: ArrayLike, dt: float) -> None:
        """Hold torques ``u`` for ``dt`` s (RK4 steps of ``h``)."""
        u_arr = np.asarray(u, dtype=float).reshape(-1)
        if u_arr.size != self._T.shape[1]:
            raise InputError(f"u must have {self._T.shape[1]} entries, got {u_arr.size}")
        u_arr = np.clip(u_arr, -self.torque_limit, self.torque_limit)
        tau = (self._T @ u_arr).tolist()
        h = self.h
        h2, h6 = 0.5 * h, h / 6.0
        x = self._x.tolist()
        f = self._f
        for _ in range(plant_substeps(dt, h)):
            k1 = f(x, tau)
            k2 = f([a + h2 * b for a, b in zip(x, k1, strict=True)], tau)
            k3 = f([a + h2 * b for a, b in zip(x, k2, strict=True)], tau)
            k4 = f([a + h * b for a, b in zip(x, k3, strict=True)], tau)
            x = [
                a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4, strict=True)
            ]
        self._x = np.array(x)
        self._t += dt

    def torso_rate(self) -> float:
        """Absolute rate of the gyro's link: q̇1 + … + q̇k (rad/s)."""
        return float(self._x[self.n : self.n + self._gyro + 1].sum())


class MujocoPlant(_GymnastPlant):
    """The gymnast in MuJoCo (:func:`bioloid.robots.mjcf.gymnast_mjcf`), steppable per period.

    Parameters
    ----------
    robot, com, friction
        As for :class:`PlanarPlant`.
    h
        MuJoCo's time step (s); the integrator is RK4.
    limits
        Joint limits of §4.1 in the model.

    Attributes
    ----------
    model, data
        The ``mujoco.MjModel`` / ``mujoco.MjData`` (for rendering and for a virtual bus).
    """

    def __init__(
        self,
        robot: ChainRobot | None = None,
        *,
        com: Literal["real", "axis"] = "real",
        friction: bool = True,
        h: float = 1e-3,
        limits: bool = True,
    ) -> None:
        import mujoco

        from bioloid.robots.mjcf import gymnast_mjcf

        self._mj = mujoco
        super().__init__(robot, com, friction, h)
        xml = gymnast_mjcf(self.robot, com=com, friction=friction, limits=limits, timestep=self.h)
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        self._act = np.array([j.actuated for j in self.robot.joints])

    @property
    def q(self) -> FloatArray:
        """Joint angles (rad): MuJoCo's qpos is the thesis's q."""
        return np.array(self.data.qpos[: self.n], dtype=float)

    @property
    def qd(self) -> FloatArray:
        """Joint rates (rad/s)."""
        return np.array(self.data.qvel[: self.n], dtype=float)

    @property
    def qpos(self) -> FloatArray:
        """MuJoCo's full ``qpos`` (for rendering)."""
        return np.array(self.data.qpos, dtype=float)

    @property
    def t(self) -> float:
        """Simulated time (s)."""
        return float(self.data.time)

    def reset(self, q: ArrayLike, qd: ArrayLike | None = None) -> None:
        """Put the robot at ``q``, ``qd`` (default rest), time 0."""
        q_arr, qd_arr = self._start(q, qd)
        self._mj.mj_resetData(self.model, self.data)
        self.data.qpos[: self.n] = q_arr
        self.data.qvel[: self.n] = qd_arr
        self._mj.mj_forward(self.model, self.data)

    def step(self, u: ArrayLike, dt: float) -> None:
        """Hold torques ``u`` for ``dt`` s (``ctrlrange`` clamps them at servos × 1 N·m)."""
        u_arr = np.asarray(u, dtype=float).reshape(-1)
        if u_arr.size != self.model.nu:
            raise InputError(f"u must have {self.model.nu} entries, got {u_arr.size}")
        self.data.ctrl[:] = u_arr
        self._mj.mj_step(self.model, self.data, nstep=plant_substeps(dt, self.h))

    def torso_rate(self) -> float:
        """Absolute rate of the gyro's link (rad/s)."""
        return float(self.data.qvel[: self._gyro + 1].sum())


def make_plant(
    kind: PlantKind = "planar",
    robot: ChainRobot | None = None,
    *,
    com: Literal["real", "axis"] = "real",
    friction: bool = True,
    h: float = 1e-3,
) -> PlanarPlant | MujocoPlant:
    """Build a plant by name: ``"planar"`` or ``"mujoco"``."""
    if kind == "planar":
        return PlanarPlant(robot, com=com, friction=friction, h=h)
    if kind == "mujoco":
        return MujocoPlant(robot, com=com, friction=friction, h=h)
    raise InputError(f"plant must be 'planar' or 'mujoco', got {kind!r}")
