"""The compiled dual active-set QP (control/qp.py) against qpOASES (casadi's ``conic``, the
solver the MPC called before) on the MPC's own QPs, and against closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.control.mpc import ConstrainedLQR
from bioloid.control.qp import INFEASIBLE, OPTIMAL, inverse_cholesky, solve_qp
from bioloid.errors import InputError
from tests.control.test_mpc import _mpc


def _solve(j0, g, a, lba, uba, lbz, ubz, warm=None):  # type: ignore[no-untyped-def]
    n = g.size
    jm, rr = np.zeros((n, n)), np.zeros((n, n))
    active = np.zeros(n, dtype=np.int64)
    info = np.zeros(4, dtype=np.int64)
    if warm is not None:
        jm, rr, active, info = warm
    z = np.empty(n)
    st = solve_qp(j0, g, a, lba, uba, lbz, ubz, z, 10_000, jm, rr, active, info, 0)
    return st, z, (jm, rr, active, info)


def _qpoases(m: dict, g, lba, uba):  # type: ignore[no-untyped-def]
    import casadi as ca

    qp = ca.conic(
        "ref",
        "qpoases",
        {"h": ca.DM(m["H"]).sparsity(), "a": ca.DM(m["A"]).sparsity()},
        {"error_on_fail": False, "printLevel": "none"},
    )
    sol = qp(
        h=ca.DM(m["H"]), g=ca.DM(g), a=ca.DM(m["A"]), lba=ca.DM(lba), uba=ca.DM(uba),
        lbx=ca.DM(m["lbz"]), ubx=ca.DM(m["ubz"]),
    )  # fmt: skip
    return bool(qp.stats()["success"]), np.asarray(sol["x"], dtype=float).reshape(-1)


def _states(mpc: ConstrainedLQR, count: int) -> list[np.ndarray]:
    """Leans and hip motions whose DLQR path breaks a limit (so the QP is solved)."""
    rng = np.random.default_rng(3)
    out = []
    while len(out) < count:
        x = rng.normal(0, [0.03, 0.1, 0.1, 0.2, 0.5, 0.5])
        u_path, x_path = mpc._cl_inputs @ x, mpc._cl_states @ x
        if np.any(u_path < mpc._ulo) or np.any(u_path > mpc._uhi) or np.any(
            x_path < mpc._xlo) or np.any(x_path > mpc._xhi):  # fmt: skip
            out.append(x)
    return out


@pytest.mark.parametrize("soft", [0.0, 1e8])
def test_the_mpc_qps_have_qpoases_solution(soft: float) -> None:
    mpc = _mpc(horizon=20, soft=soft)
    m = mpc.qp_matrices()
    solved = 0
    warm = None
    for x in _states(mpc, 25):
        g, lba, uba = mpc.qp_vectors(x)
        ok_ref, z_ref = _qpoases(m, g, lba, uba)
        st, z, _ = _solve(m["J0"], g, m["A"], lba, uba, m["lbz"], m["ubz"])
        st_w, z_w, warm = _solve(m["J0"], g, m["A"], lba, uba, m["lbz"], m["ubz"], warm)
        assert (st == OPTIMAL) == ok_ref == (st_w == OPTIMAL), x
        if st == OPTIMAL:
            solved += 1
            # the decision (the first input) as qpOASES's; warm start or cold, the same
            assert_allclose(z[:2], z_ref[:2], atol=1e-6)
            assert_allclose(z_w[:2], z[:2], atol=1e-6)
            az = m["A"] @ z
            assert np.all(az >= lba - 1e-9) and np.all(az <= uba + 1e-9)
            assert np.all(z >= m["lbz"] - 1e-12) and np.all(z <= m["ubz"] + 1e-12)
            cost = 0.5 * z @ m["H"] @ z + g @ z
            cost_ref = 0.5 * z_ref @ m["H"] @ z_ref + g @ z_ref
            assert cost <= cost_ref + 1e-9 * abs(cost_ref) + 1e-9
        else:  # a hard limit no input can keep: the warm start's guess is dropped
            assert warm[3][2] == 0
    assert solved >= 10
    if soft > 0:  # soft limits: always feasible
        assert solved == 25


def test_closed_forms_and_infeasibility() -> None:
    h = np.array([[2.0, 0.0], [0.0, 4.0]])
    j0 = inverse_cholesky(h)
    assert_allclose(j0 @ j0.T, np.linalg.inv(h), atol=1e-15)
    g = np.array([-2.0, -4.0])  # unconstrained minimum (1, 1)
    a = np.array([[1.0, 1.0]])
    inf = np.array([np.inf, np.inf])
    st, z, _ = _solve(j0, g, a, np.array([-np.inf]), np.array([1.0]), -inf, inf)
    # min (x−1)² + 2(y−1)² on x + y ≤ 1: 2(x−1) = 4(y−1), so x = 1/3, y = 2/3
    assert st == OPTIMAL
    assert_allclose(z, [1 / 3, 2 / 3], atol=1e-14)
    st, z, _ = _solve(j0, g, a, np.array([-np.inf]), np.array([1.0]), -inf, np.array([0.25, 9]))
    assert st == OPTIMAL
    assert_allclose(z, [0.25, 0.75], atol=1e-14)
    st, _, _ = _solve(j0, g, a, np.array([3.0]), np.array([np.inf]), -inf, np.array([1.0, 1.0]))
    assert st == INFEASIBLE


def test_h_must_be_positive_definite() -> None:
    with pytest.raises(InputError, match="positive definite"):
        inverse_cholesky(np.array([[1.0, 0.0], [0.0, -1.0]]))
    with pytest.raises(InputError, match="symmetric"):
        inverse_cholesky(np.array([[1.0, 2.0], [0.0, 1.0]]))
