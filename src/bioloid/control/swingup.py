"""Swing-up from hanging to the handstand: direct collocation, time-varying LQR, then balance.

The thesis left the swing-up for later (chapter 7). The method (evidence in docs/control.md):

1. **Plan** (:func:`plan_swingup`): Hermite–Simpson direct collocation (casadi + IPOPT) of
   the chain with the real CoG offsets and the hand–bar friction, from hanging at rest
   (q = (−π/2, 0, 0)) to the upright equilibrium at rest, minimising ∫u² under
   |u| ≤ ``u_max`` per joint and the joint limits of §4.1 (with a margin). The NLP is
   solved by homotopy on the torque bound: a solution with a generous bound (3 N·m) is the
   starting guess of a tighter one, down to ``u_max`` (1.8 N·m by default, leaving 0.2 N·m
   of the servos' 2 N·m for feedback).
2. **Track** (:func:`tvlqr`): the plan sampled at the controller's 10 ms, each step's ZOH
   map linearised exactly (casadi's Jacobian of an RK4 step), a backward Riccati recursion
   from the balance LQR's cost-to-go at the top gives time-varying gains.
3. **Switch** (:class:`SwingupController`): at the end of the plan, where the tracking
   error is inside the balance controller's basin, the balance controller takes over.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from bioloid.control.base import Controller, Measurement, controller_name
from bioloid.control.lqr import dlqr
from bioloid.dynamics import PlanarChain, linearize, statics
from bioloid.errors import InputError, SimulationError
from bioloid.robots import ChainRobot, load_chain_robot
from bioloid.units import FloatArray

#: Torque bounds of the homotopy (N·m per joint), before the final ``u_max``.
HOMOTOPY = (3.0, 2.5, 2.0)


@dataclass(frozen=True)
class SwingupPlan:
    """A planned swing-up (collocation nodes).

    Attributes
    ----------
    t
        Node times (s), shape (N + 1,).
    x
        States [q, q̇] at the nodes (absolute q1), shape (N + 1, 2n).
    u
        Torques of the actuated joints at the nodes (N·m), shape (N + 1, l); linear between.
    duration
        Planned time (s).
    u_max
        The torque bound the plan respects (N·m).
    x_goal
        The upright equilibrium it ends in, shape (2n,).
    """

    t: FloatArray
    x: FloatArray
    u: FloatArray
    duration: float
    u_max: float
    x_goal: FloatArray

    def input_at(self, t: float) -> FloatArray:
        """The planned torque at time ``t`` (linear between nodes, held after the end)."""
        return np.array([np.interp(t, self.t, self.u[:, j]) for j in range(self.u.shape[1])])

    def state_at(self, t: float) -> FloatArray:
        """The planned state at time ``t`` (linear between nodes, the goal after the end)."""
        if t >= self.duration:
            return self.x_goal.copy()
        return np.array([np.interp(t, self.t, self.x[:, j]) for j in range(self.x.shape[1])])


def _casadi_dynamics(chain: PlanarChain) -> Any:
    """The chain's state derivative as a casadi Function f(x, u) (same P, Q, h, v terms)."""
    import casadi as ca

    n = chain.n
    x = ca.SX.sym("x", 2 * n)
    u = ca.SX.sym("u", chain.T.shape[1])
    q, qd = x[:n], x[n:]
    th = [ca.sum1(q[: i + 1]) for i in range(n)]
    thd = [ca.sum1(qd[: i + 1]) for i in range(n)]
    m_abs = ca.SX.zeros(n, n)
    c_abs = ca.SX.zeros(n, 1)
    for j in range(n):
        for k in range(n):
            d = th[j] - th[k]
            m_abs[j, k] = chain.P[j, k] * ca.cos(d) - chain.Q[j, k] * ca.sin(d)
            c_abs[j] += (chain.P[j, k] * ca.sin(d) + chain.Q[j, k] * ca.cos(d)) * thd[k] ** 2
        m_abs[j, j] += chain.params.inertia[j]
    g_abs = ca.vertcat(
        *[chain._h[j] * ca.cos(th[j]) - chain._v[j] * ca.sin(th[j]) for j in range(n)]
    )
    s = np.tril(np.ones((n, n)))
    mass = s.T @ m_abs @ s
    bias = s.T @ (c_abs + g_abs) + ca.diag(chain.params.friction) @ qd
    qdd = ca.solve(mass, chain.T @ u - bias)
    return ca.Function("f", [x, u], [ca.vertcat(qd, qdd)])


def _rk4_map(f: Any, n_x: int, n_u: int, dt: float, substeps: int) -> Any:
    import casadi as ca

    x = ca.SX.sym("x", n_x)
    u = ca.SX.sym("u", n_u)
    h = dt / substeps
    xk = x
    for _ in range(substeps):
        k1 = f(xk, u)
        k2 = f(xk + h / 2 * k1, u)
        k3 = f(xk + h / 2 * k2, u)
        k4 = f(xk + h * k3, u)
        xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    jac_x = ca.jacobian(xk, x)
    jac_u = ca.jacobian(xk, u)
    return ca.Function("phi", [x, u], [xk, jac_x, jac_u])


def plan_swingup(
    robot: ChainRobot | None = None,
    *,
    u_max: float = 1.8,
    nodes: int = 300,
    min_duration: float = 6.0,
    max_duration: float = 12.0,
    limit_margin: float = math.radians(1.7),
    homotopy: tuple[float, ...] = HOMOTOPY,
    max_iter: int = 1500,
) -> SwingupPlan:
    """Plan the swing-up by direct collocation (see the module docstring).

    Parameters
    ----------
    robot
        Robot data (default the gymnast); the plan uses its real view with friction.
    u_max
        Torque bound of the plan (N·m per joint).
    nodes
        Collocation intervals.
    min_duration, max_duration
        Bounds on the free final time (s). A long lower bound lets the optimiser pump over
        several swings, which is what makes low torque bounds feasible.
    limit_margin
        Distance kept from the joint limits of §4.1 (rad).
    homotopy
        Looser torque bounds solved first, each warm-starting the next.
    max_iter
        IPOPT iterations per stage.

    Raises
    ------
    InputError
        Non-physical options.
    SimulationError
        The optimiser found no feasible swing-up.
    """
    robot = robot if robot is not None else load_chain_robot("gymnast")
    if not (math.isfinite(u_max) and u_max > 0):
        raise InputError(f"u_max must be a positive torque (N·m), got {u_max!r}")
    if not (isinstance(nodes, int) and nodes >= 10):
        raise InputError(f"nodes must be an integer >= 10, got {nodes!r}")
    if not (0 < min_duration < max_duration):
        raise InputError(
            f"need 0 < min_duration < max_duration, got {min_duration!r}, {max_duration!r}"
        )
    key = (
        json.dumps(robot.to_dict(), sort_keys=True, default=str),
        float(u_max),
        nodes,
        float(min_duration),
        float(max_duration),
        float(limit_margin),
        tuple(float(v) for v in homotopy),
        int(max_iter),
    )
    if key not in _PLANS:
        _PLANS[key] = _plan(robot, *key[1:])
    return _PLANS[key]


#: Plans already solved in this process (the NLP takes tens of seconds).
_PLANS: dict[tuple[object, ...], SwingupPlan] = {}


def _plan(
    robot: ChainRobot,
    u_max: float,
    nodes: int,
    min_duration: float,
    max_duration: float,
    limit_margin: float,
    homotopy: tuple[float, ...],
    max_iter: int,
) -> SwingupPlan:
    import casadi as ca

    chain = PlanarChain(robot.view("real", friction=True))
    n = chain.n
    l_in = chain.T.shape[1]
    f = _casadi_dynamics(chain)
    q_goal = statics.upright_equilibrium(chain)
    x_goal = np.concatenate([q_goal, np.zeros(n)])
    x_start = np.zeros(2 * n)
    x_start[0] = -math.pi / 2

    opti = ca.Opti()
    xv = opti.variable(2 * n, nodes + 1)
    uv = opti.variable(l_in, nodes + 1)
    tf = opti.variable()
    bound = opti.parameter()
    dt = tf / nodes
    mids: list[Any] = []
    for k in range(nodes):
        x0, x1 = xv[:, k], xv[:, k + 1]
        f0, f1 = f(x0, uv[:, k]), f(x1, uv[:, k + 1])
        xc = 0.5 * (x0 + x1) + dt / 8 * (f0 - f1)
        fc = f(xc, 0.5 * (uv[:, k] + uv[:, k + 1]))
        opti.subject_to(x1 - x0 == dt / 6 * (f0 + 4 * fc + f1))
        mids.append(xc)
    opti.subject_to(opti.bounded(-bound, uv, bound))
    act_idx = [i for i, j in enumerate(robot.joints) if j.actuated]
    for i in act_idx:
        lo = robot.joints[i].lower + limit_margin
        hi = robot.joints[i].upper - limit_margin
        opti.subject_to(opti.bounded(lo, xv[i, :], hi))
        for xc in mids:  # the limits hold between the nodes too
            opti.subject_to(opti.bounded(lo, xc[i], hi))
    opti.subject_to(xv[:, 0] == x_start)
    opti.subject_to(xv[:, nodes] == x_goal)
    opti.subject_to(opti.bounded(min_duration, tf, max_duration))
    opti.minimize(ca.sumsqr(uv) * dt)
    s = np.linspace(0.0, 1.0, nodes + 1)
    guess = np.zeros((2 * n, nodes + 1))
    guess[0] = x_start[0] + s * (x_goal[0] - x_start[0])
    opti.set_initial(xv, guess)
    opti.set_initial(uv, 0.0)
    opti.set_initial(tf, min_duration)
    opti.solver(
        "ipopt",
        {"print_time": False},
        {"print_level": 0, "max_iter": max_iter, "sb": "yes"},
    )
    stages = [b for b in homotopy if b > u_max] + [u_max]
    sol = None
    for b in stages:
        opti.set_value(bound, b)
        try:
            sol = opti.solve()
        except RuntimeError as exc:
            raise SimulationError(
                f"swing-up collocation found no feasible plan at |u| <= {b:g} N·m: "
                f"{str(exc).splitlines()[-1]}"
            ) from None
        opti.set_initial(xv, sol.value(xv))
        opti.set_initial(uv, sol.value(uv))
        opti.set_initial(tf, sol.value(tf))
    assert sol is not None
    duration = float(sol.value(tf))
    x_nodes = np.asarray(sol.value(xv)).T
    u_nodes = np.asarray(sol.value(uv)).reshape(l_in, nodes + 1).T
    return SwingupPlan(
        t=np.linspace(0.0, duration, nodes + 1),
        x=x_nodes,
        u=u_nodes,
        duration=duration,
        u_max=u_max,
        x_goal=x_goal,
    )


@dataclass(frozen=True)
class TrackingGains:
    """Time-varying LQR along a plan, at the controller's samples.

    Attributes
    ----------
    ts
        Sample time (s).
    x_ref, u_ref
        Reference state and ZOH input per sample, shapes (N, 2n), (N, l).
    K
        Gains per sample, shape (N, l, 2n): u = u_ref − K·(x − x_ref).
    """

    ts: float
    x_ref: FloatArray
    u_ref: FloatArray
    K: FloatArray


#: The tracking cost's state weights (angles, then rates) of :func:`tvlqr`.
TRACKING_Q = (10.0, 10.0, 10.0, 1.0, 1.0, 1.0)


def tvlqr(
    plan: SwingupPlan,
    robot: ChainRobot | None = None,
    *,
    ts: float = 0.01,
    Q: ArrayLike = TRACKING_Q,
    R: float = 1.0,
    substeps: int = 10,
) -> TrackingGains:
    """Time-varying LQR gains along ``plan`` (see the module docstring).

    The reference state is the cubic Hermite interpolation of the nodes (with their
    derivatives), the reference input the planned input averaged over each sample (ZOH);
    each sample's ZOH map is linearised there (RK4 of ``substeps`` steps, exact Jacobian).
    The terminal cost is the DLQR cost-to-go at the goal.
    """
    robot = robot if robot is not None else load_chain_robot("gymnast")
    if not (math.isfinite(ts) and ts > 0):
        raise InputError(f"ts must be a positive sample time (s), got {ts!r}")
    chain = PlanarChain(robot.view("real", friction=True))
    f = _casadi_dynamics(chain)
    m = 2 * chain.n
    l_in = chain.T.shape[1]
    phi = _rk4_map(f, m, l_in, ts, substeps)
    steps = math.floor(plan.duration / ts + 1e-9)
    u_ref = np.zeros((steps, l_in))
    for k in range(steps):
        a, b = k * ts, (k + 1) * ts
        u_ref[k] = 0.5 * (plan.input_at(a) + plan.input_at(b))
    # reference: cubic Hermite interpolation of the nodes with their derivatives f(x, u)
    fd = np.array([np.asarray(f(x, u)).ravel() for x, u in zip(plan.x, plan.u, strict=True)])
    x_ref = np.zeros((steps, m))
    for k in range(steps):
        t = k * ts
        i = min(int(np.searchsorted(plan.t, t, side="right")) - 1, plan.t.size - 2)
        h = plan.t[i + 1] - plan.t[i]
        r = (t - plan.t[i]) / h
        h00, h10 = 2 * r**3 - 3 * r**2 + 1, r**3 - 2 * r**2 + r
        h01, h11 = -2 * r**3 + 3 * r**2, r**3 - r**2
        x_ref[k] = h00 * plan.x[i] + h10 * h * fd[i] + h01 * plan.x[i + 1] + h11 * h * fd[i + 1]
    a_seq = np.zeros((steps, m, m))
    b_seq = np.zeros((steps, m, l_in))
    for k in range(steps):
        _, ja, jb = phi(x_ref[k], u_ref[k])
        a_seq[k], b_seq[k] = np.asarray(ja), np.asarray(jb)
    qm = np.diag(np.asarray(Q, dtype=float)) if np.ndim(Q) == 1 else np.asarray(Q, dtype=float)
    rm = float(R) * np.eye(l_in)
    top = linearize(chain, plan.x_goal[: chain.n]).discretize(ts)
    s = dlqr(top.A, top.B, qm, rm, ts).S
    gains = np.zeros((steps, l_in, m))
    for k in range(steps - 1, -1, -1):
        a, b = a_seq[k], b_seq[k]
        kk = np.linalg.solve(rm + b.T @ s @ b, b.T @ s @ a)
        gains[k] = kk
        s = qm + a.T @ s @ (a - b @ kk)
        s = 0.5 * (s + s.T)
    return TrackingGains(ts=ts, x_ref=x_ref, u_ref=u_ref, K=gains)


class SwingupController:
    """Track the plan with time-varying LQR, then hand over to a balance controller.

    Parameters
    ----------
    gains
        From :func:`tvlqr`.
    balance
        The controller that takes over at the end of the plan (same ``ts``).
    x_goal
        The upright equilibrium at the plan's end.
    u_limit
        Clamp of the tracking torques (N·m).
    """

    def __init__(
        self,
        gains: TrackingGains,
        balance: Controller,
        x_goal: ArrayLike,
        *,
        u_limit: float = 2.0,
    ) -> None:
        if abs(float(balance.ts) - gains.ts) > 1e-12:
            raise InputError(
                f"the balance controller runs at ts = {balance.ts!r} s, the tracking at "
                f"{gains.ts!r} s: they must agree"
            )
        self.gains = gains
        self.balance = balance
        self.ts = gains.ts
        self.x_goal = np.asarray(x_goal, dtype=float)
        self.u_limit = float(u_limit)
        self.name = f"swingup+{controller_name(balance)}"
        self.switched_at: float | None = None

    @property
    def q_ref(self) -> FloatArray:
        """The goal posture (rad)."""
        return self.x_goal[: self.x_goal.size // 2].copy()

    def reset(self) -> None:
        """Start again from the plan's beginning."""
        self.switched_at = None
        self.balance.reset()

    def compute(self, t: float, meas: Measurement) -> FloatArray:
        """Torques (N·m): tracking while the plan lasts, then the balance controller's."""
        k = round(t / self.ts)
        if self.switched_at is None and k < self.gains.K.shape[0]:
            dx = meas.state - self.gains.x_ref[k]
            u = self.gains.u_ref[k] - self.gains.K[k] @ dx
            return np.asarray(np.clip(u, -self.u_limit, self.u_limit))
        if self.switched_at is None:
            self.switched_at = float(t)
            self.balance.reset()
        return np.asarray(self.balance.compute(t, meas))


def swingup_controller(
    balance: Controller,
    robot: ChainRobot | None = None,
    *,
    u_max: float = 1.8,
    Q: ArrayLike = TRACKING_Q,
    R: float = 1.0,
) -> tuple[SwingupController, SwingupPlan]:
    """Plan, design the tracking gains and wrap ``balance``; returns the controller and plan."""
    robot = robot if robot is not None else load_chain_robot("gymnast")
    plan = plan_swingup(robot, u_max=u_max)
    gains = tvlqr(plan, robot, ts=float(balance.ts), Q=Q, R=R)
    return SwingupController(gains, balance, plan.x_goal), plan
