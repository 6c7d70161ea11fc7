"""ConstrainedLQR: the DLQR without active limits, a QP solution within them otherwise."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import minimize

from bioloid.control.lqr import dlqr
from bioloid.control.mpc import ConstrainedLQR
from bioloid.control.swingup import upright_equilibrium
from bioloid.dynamics import PlanarChain, linearize
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot


def _gymnast() -> tuple[np.ndarray, np.ndarray]:
    chain = PlanarChain(load_chain_robot("gymnast").view("real", friction=True))
    lin = linearize(chain, upright_equilibrium(chain, (0.0, 0.0))).discretize(0.01)
    return lin.A, lin.B


def _mpc(horizon: int = 20, hip_low: float = -0.15) -> ConstrainedLQR:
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
    )


def test_without_active_limits_it_is_the_dlqr() -> None:
    a, b = _gymnast()
    mpc = _mpc()
    assert_allclose(mpc.K, dlqr(a, b, 100 * np.eye(6), 10, 0.01).K, rtol=1e-9)
    x = np.r_[1e-4, -2e-4, 1e-4, 0.0, 1e-3, 0.0]
    assert_allclose(mpc(x), -mpc.K @ x, atol=1e-15)
    assert mpc.solves == 0


def test_with_active_limits_it_solves_the_qp_of_an_independent_solver() -> None:
    a, b = _gymnast()
    q, r, n = 100 * np.eye(6), 10 * np.eye(2), 15
    mpc = _mpc(horizon=n, hip_low=-0.02)
    x0 = np.r_[0.02, 0.0, 0.0, 0.0, 0.0, 0.0]  # the DLQR would throw the hips back
    u_mpc = mpc(x0)
    assert mpc.solves == 1 and mpc.fallbacks == 0
    # the same problem, written out and solved by SciPy's SLSQP on the stacked inputs
    import scipy.linalg

    p = scipy.linalg.solve_discrete_are(a, b, q, r)

    def rollout(u_flat: np.ndarray) -> np.ndarray:
        x, xs = x0, []
        for u in u_flat.reshape(n, 2):
            x = a @ x + b @ u
            xs.append(x)
        return np.array(xs)

    def cost(u_flat: np.ndarray) -> float:
        xs = rollout(u_flat)
        us = u_flat.reshape(n, 2)
        stage = sum(float(xk @ q @ xk) for xk in xs[:-1]) + sum(float(uk @ r @ uk) for uk in us)
        return stage + float(xs[-1] @ p @ xs[-1])

    cons = [
        {"type": "ineq", "fun": lambda u: rollout(u)[:, 2] + 0.02},
        {"type": "ineq", "fun": lambda u: 0.8 - rollout(u)[:, 2]},
        {"type": "ineq", "fun": lambda u: rollout(u)[:, 1] + 0.6},
        {"type": "ineq", "fun": lambda u: 0.6 - rollout(u)[:, 1]},
    ]
    ref = minimize(
        cost,
        np.zeros(2 * n),
        method="SLSQP",
        bounds=[(-2.0, 2.0)] * (2 * n),
        constraints=cons,
        options={"maxiter": 500, "ftol": 1e-12},
    )
    assert ref.success
    assert_allclose(u_mpc, ref.x[:2], atol=2e-3)
    # and the DLQR's own first move differs: the limit was active
    assert np.abs(-mpc.K @ x0 - u_mpc).max() > 0.01


def test_bad_limits_are_refused() -> None:
    a, b = _gymnast()
    kw = dict(u_lower=[-2, -2], u_upper=[2, 2], states=[2], x_lower=[0.1], x_upper=[0.1])
    with pytest.raises(InputError, match="state bounds need lower < upper"):
        ConstrainedLQR(a, b, np.eye(6), np.eye(2), horizon=5, **kw)  # type: ignore[arg-type]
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
