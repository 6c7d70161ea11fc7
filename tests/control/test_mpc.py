"""ConstrainedLQR: the DLQR without active limits, a QP solution within them otherwise."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import minimize

from bioloid.control.lqr import dlqr
from bioloid.control.mpc import ConstrainedLQR
from bioloid.dynamics import PlanarChain, linearize, upright_equilibrium
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot


def _gymnast() -> tuple[np.ndarray, np.ndarray]:
    chain = PlanarChain(load_chain_robot("gymnast").view("real", friction=True))
    lin = linearize(chain, upright_equilibrium(chain, (0.0, 0.0))).discretize(0.01)
    return lin.A, lin.B


def _mpc(horizon: int = 20, hip_low: float = -0.15, soft: float = 0.0) -> ConstrainedLQR:
    a, b = _gymnast()
    return ConstrainedLQR(
        a,
        b,
        100 * np.eye(6),
        10 * np.eye(2),
        horizon=horizon,
        u_lower=[-2.0, -2.0],
        u_upper=[2.0, 2.0],
        states=[1, 2],
        x_lower=[-0.6, hip_low],
        x_upper=[0.6, 0.8],
        soft=soft,
    )


def test_without_active_limits_it_is_the_dlqr() -> None:
    a, b = _gymnast()
    mpc = _mpc()
    assert_allclose(mpc.K, dlqr(a, b, 100 * np.eye(6), 10, 0.01).K, rtol=1e-9)
    x = np.r_[1e-4, -2e-4, 1e-4, 0.0, 1e-3, 0.0]
    assert_allclose(mpc(x), -mpc.K @ x, atol=1e-15)
    assert mpc.solves == 0


def _reference_qp(x0: np.ndarray, n: int, hip_low: float, soft: float = 0.0) -> np.ndarray:
    """The MPC problem written out and solved by SciPy's SLSQP on z = (u₀…u_{n−1}, s).

    The predicted path is X = X₀ + G·U, its columns rolled out from unit inputs (not the
    controller's condensed matrices); with ``soft`` > 0 one slack per constrained joint
    widens its bounds and costs ρ·(2s + s²). Exact gradients, and the cost scaled to order
    one, keep SLSQP on the optimum.
    """
    import scipy.linalg

    a, b = _gymnast()
    q, r = 100 * np.eye(6), 10 * np.eye(2)
    p = scipy.linalg.solve_discrete_are(a, b, q, r)
    ns = 2 if soft > 0 else 0

    def rollout(u_flat: np.ndarray, x: np.ndarray) -> np.ndarray:
        xs = []
        for u in u_flat.reshape(n, 2):
            x = a @ x + b @ u
            xs.append(x)
        return np.concatenate(xs)

    free = rollout(np.zeros(2 * n), x0)
    g = np.column_stack([rollout(e, np.zeros(6)) for e in np.eye(2 * n)])
    w = scipy.linalg.block_diag(*([q] * (n - 1) + [p]))
    scale = 1.0 / (1.0 + float(free @ w @ free))

    def cost(z: np.ndarray) -> tuple[float, np.ndarray]:
        u, sl = z[: 2 * n], z[2 * n :]
        x = free + g @ u
        value = x @ w @ x + 10 * u @ u + soft * np.sum(2 * sl + sl**2)
        grad = np.r_[2 * g.T @ w @ x + 20 * u, soft * (2 + 2 * sl)]
        return scale * float(value), scale * grad

    rows: list[tuple[np.ndarray, np.ndarray]] = []  # rows·z + c >= 0
    for joint, (lo, hi) in ((1, (-0.6, 0.6)), (2, (hip_low, 0.8))):
        pick = g[joint::6]
        col = np.zeros((n, ns))
        if ns:
            col[:, joint - 1] = 1.0
        rows.append((np.hstack([pick, col]), free[joint::6] - lo))
        rows.append((np.hstack([-pick, col]), hi - free[joint::6]))
    cons = [
        {"type": "ineq", "fun": lambda z, m=m, c=c: m @ z + c, "jac": lambda z, m=m: m}
        for m, c in rows
    ]
    ref = minimize(
        cost,
        np.r_[np.zeros(2 * n), np.ones(ns)],  # a feasible start
        jac=True,
        method="SLSQP",
        bounds=[(-2.0, 2.0)] * (2 * n) + [(0.0, None)] * ns,
        constraints=cons,
        options={"maxiter": 1000, "ftol": 1e-15},
    )
    assert ref.success, ref.message
    return np.asarray(ref.x)


def test_with_active_limits_it_solves_the_qp_of_an_independent_solver() -> None:
    n = 15
    mpc = _mpc(horizon=n, hip_low=-0.02)
    x0 = np.r_[0.02, 0.0, 0.0, 0.0, 0.0, 0.0]  # the DLQR would throw the hips back
    u_mpc = mpc(x0)
    assert mpc.solves == 1 and mpc.fallbacks == 0
    assert_allclose(u_mpc, _reference_qp(x0, n, -0.02)[:2], atol=2e-3)
    # and the DLQR's own first move differs: the limit was active
    assert np.abs(-mpc.K @ x0 - u_mpc).max() > 0.01


def test_soft_limits_give_the_hard_solution_where_that_is_feasible() -> None:
    """The slack's linear price makes the penalty exact: with the hip limit active and the
    hard QP feasible, ρ = 10⁸ gives the hard QP's move (slack 0)."""
    x0 = np.r_[0.02, 0.0, 0.0, 0.0, 0.0, 0.0]
    hard, soft = _mpc(horizon=15, hip_low=-0.02), _mpc(horizon=15, hip_low=-0.02, soft=1e8)
    u_hard, u_soft = hard(x0), soft(x0)
    assert hard.solves == soft.solves == 1 and hard.fallbacks == soft.fallbacks == 0
    assert np.abs(-hard.K @ x0 - u_hard).max() > 0.01  # the limit is active
    assert_allclose(u_soft, u_hard, atol=1e-6)


def test_soft_limits_keep_the_qp_feasible_where_the_hard_one_is_not() -> None:
    """Hips at −0.01 rad moving back at 12 rad/s cannot stop before −0.02: the hard QP
    fails (clipped DLQR), the soft one solves the penalised problem of SLSQP."""
    n, x0 = 15, np.r_[0.0, 0.0, -0.01, 0.0, 0.0, -12.0]
    hard = _mpc(horizon=n, hip_low=-0.02)
    hard(x0)
    assert hard.fallbacks == 1
    soft = _mpc(horizon=n, hip_low=-0.02, soft=1e3)
    u = soft(x0)
    assert soft.solves == 1 and soft.fallbacks == 0
    ref = _reference_qp(x0, n, -0.02, soft=1e3)
    assert ref[2 * n + 1] > 0.01  # the hip limit is broken: its slack is in use
    assert_allclose(u, ref[:2], atol=1e-5)


def test_bad_limits_are_refused() -> None:
    a, b = _gymnast()
    kw = dict(u_lower=[-2, -2], u_upper=[2, 2], states=[2], x_lower=[0.1], x_upper=[0.1])
    with pytest.raises(InputError, match="state bounds need lower < upper"):
        ConstrainedLQR(a, b, np.eye(6), np.eye(2), horizon=5, **kw)  # type: ignore[arg-type]
    ok = {**kw, "x_upper": [0.2]}  # feasible bounds: only the price is wrong
    with pytest.raises(InputError, match="soft must be a finite price >= 0, got -1"):
        ConstrainedLQR(a, b, np.eye(6), np.eye(2), horizon=5, **ok, soft=-1)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="horizon must be a positive"):
        ConstrainedLQR(
            a,
            b,
            np.eye(6),
            np.eye(2),
            horizon=0,
            u_lower=[-2, -2],
            u_upper=[2, 2],
            states=[2],
            x_lower=[0.0],
            x_upper=[0.1],
        )


def test_a_failed_qp_prints_nothing_on_standard_output(capfd: pytest.CaptureFixture[str]) -> None:
    """qpOASES prints "Premature homotopy termination because QP is infeasible" on file
    descriptor 1 once a process has made a second solver, whatever its printLevel; through
    a `--json` command that would corrupt the report. The failure is counted instead."""
    from bioloid.control.registry import make_controller

    robot = load_chain_robot("gymnast")
    rng = np.random.default_rng(0)
    for _ in range(2):  # the second solver is the one that prints
        ctrl = make_controller("robust", robot, ts=0.01, mpc_horizon=40)
        mpc = ctrl._mpc
        assert mpc is not None
        for scale in (0.5, 1.0):
            for _ in range(8):
                u = mpc(rng.normal(0.0, scale, 6))
                assert u.shape == (2,) and np.all(np.isfinite(u))
                assert np.all(u >= mpc.u_lower - 1e-9) and np.all(u <= mpc.u_upper + 1e-9)
    assert mpc.fallbacks > 0  # infeasible QPs happened: the case that printed
    out = capfd.readouterr().out
    assert out == "", out[:200]
