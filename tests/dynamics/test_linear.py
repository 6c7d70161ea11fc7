"""Linearisation, discretisation and LQR against numeric Jacobians and python-control."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.signal

from bioloid.control.lqr import dlqr, lqr
from bioloid.dynamics import (
    ChainParameters,
    PlanarChain,
    equilibrium_input,
    handstand,
    linearize,
    numeric_jacobian,
)
from bioloid.errors import InputError, ModelError
from bioloid.robots import load_chain_robot


def random_chain(n: int, rng: np.random.Generator, *, offsets: bool = False) -> PlanarChain:
    return PlanarChain(
        ChainParameters(
            length=rng.uniform(0.1, 0.4, n),
            com_along=rng.uniform(0.05, 0.2, n),
            com_across=rng.uniform(-0.03, 0.03, n) if offsets else np.zeros(n),
            mass=rng.uniform(0.2, 1.5, n),
            inertia=rng.uniform(1e-3, 1e-2, n),
            friction=rng.uniform(0, 0.5, n),
            actuated=np.arange(n) > 0,
        )
    )


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8])
def test_analytic_equals_numeric_jacobian_at_handstand(n: int, rng: np.random.Generator) -> None:
    chain = random_chain(n, rng)
    lm = linearize(chain)
    a_num, b_num = numeric_jacobian(chain, lm.q_eq, lm.u_eq)
    np.testing.assert_allclose(lm.A, a_num, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(lm.B, b_num, rtol=1e-6, atol=1e-6)


def test_linearise_about_a_bent_equilibrium(rng: np.random.Generator) -> None:
    """Any equilibrium: with CoG offsets, q1 is chosen so the passive joint feels no torque."""
    chain = random_chain(3, rng, offsets=True)
    from scipy.optimize import brentq

    q23 = np.array([0.3, -0.2])
    q1 = brentq(lambda a: chain.gravity(np.r_[a, q23])[0], 0.5, 2.5)
    lm = linearize(chain, np.r_[q1, q23])
    np.testing.assert_allclose(lm.u_eq, chain.gravity(np.r_[q1, q23])[1:])
    a_num, b_num = numeric_jacobian(chain, lm.q_eq, lm.u_eq)
    np.testing.assert_allclose(lm.A, a_num, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(lm.B, b_num, rtol=1e-6, atol=1e-6)


def test_not_an_equilibrium_is_refused() -> None:
    chain = PlanarChain(load_chain_robot("gymnast").view("controller"))
    with pytest.raises(ModelError, match="not an equilibrium"):
        equilibrium_input(chain, [1.0, 0.0, 0.0])


def test_zoh_matches_python_control_and_scipy() -> None:
    lm = linearize(PlanarChain(load_chain_robot("gymnast").view("controller")))
    for ts in (0.005, 0.01, 0.02):
        d = lm.discretize(ts)
        ref = control.c2d(lm.to_statespace(), ts, method="zoh")
        np.testing.assert_allclose(d.A, ref.A, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(d.B, ref.B, rtol=1e-10, atol=1e-12)
        ad, _bd, *_ = scipy.signal.cont2discrete((lm.A, lm.B, lm.C, lm.D), ts, method="zoh")
        np.testing.assert_allclose(d.A, ad, rtol=1e-10, atol=1e-12)
    ss = lm.discretize(0.01).to_statespace()
    assert ss.dt == 0.01


def test_zeros_match_python_control() -> None:
    """Appendix E: transmission zeros of each input-output pair."""
    lm = linearize(PlanarChain(load_chain_robot("gymnast").view("controller")))
    for out in range(6):
        for inp in range(2):
            ours = np.sort_complex(lm.zeros(out, inp))
            siso = control.ss(lm.A, lm.B[:, [inp]], lm.C[[out], :], lm.D[[out]][:, [inp]])
            ref = np.sort_complex(control.zeros(siso))
            assert ours.size == ref.size
            np.testing.assert_allclose(ours, ref, rtol=1e-6, atol=1e-6)
    # the non-minimum-phase claim of §5.3: right-half-plane zeros from the shoulder to q1
    assert np.any(lm.zeros(0, 0).real > 1)


def test_lqr_and_dlqr_match_python_control(rng: np.random.Generator) -> None:
    lm = linearize(random_chain(4, rng))
    q = np.diag(rng.uniform(0.5, 5, 8))
    r = np.diag(rng.uniform(0.5, 2, 3))
    ours = lqr(lm.A, lm.B, q, r)
    k, s, e = control.lqr(lm.A, lm.B, q, r)
    np.testing.assert_allclose(ours.K, k, rtol=1e-7)
    np.testing.assert_allclose(ours.S, s, rtol=1e-7)
    np.testing.assert_allclose(
        np.sort_complex(ours.closed_loop_poles), np.sort_complex(e), rtol=1e-7
    )
    d = lm.discretize(0.01)
    ours_d = dlqr(d.A, d.B, q, r, ts=0.01)
    kd, sd, _ = control.dlqr(d.A, d.B, q, r)
    np.testing.assert_allclose(ours_d.K, kd, rtol=1e-7)
    np.testing.assert_allclose(ours_d.S, sd, rtol=1e-7)


def test_dlqr_cost_equals_rollout(rng: np.random.Generator) -> None:
    """Σ xᵀQx + uᵀRu of the closed-loop rollout equals x0ᵀ S x0."""
    lm = linearize(PlanarChain(load_chain_robot("gymnast").view("controller")))
    d = lm.discretize(0.01)
    res = dlqr(d.A, d.B, 100, 1)
    x = x0 = rng.normal(0, 0.05, 6)
    cost = 0.0
    for _ in range(5000):
        u = -res.K @ x
        cost += 100 * x @ x + u @ u
        x = d.A @ x + d.B @ u
    np.testing.assert_allclose(cost, res.cost(x0), rtol=1e-8)


@pytest.mark.parametrize(
    ("q", "r", "match"),
    [
        (-np.eye(6), np.eye(2), "Q must be positive semi-definite"),
        (np.eye(6), -np.eye(2), "R must be positive definite"),
        (np.eye(5), np.eye(2), "Q must be 6x6"),
        (np.ones((6, 6)) + np.triu(np.ones((6, 6))), np.eye(2), "Q must be symmetric"),
    ],
)
def test_bad_weights(q: np.ndarray, r: np.ndarray, match: str) -> None:
    lm = linearize(PlanarChain(load_chain_robot("gymnast").view("controller")))
    with pytest.raises(InputError, match=match):
        lqr(lm.A, lm.B, q, r)


@pytest.mark.parametrize("ts", [0.0, -0.01, float("nan")])
def test_bad_sample_time(ts: float) -> None:
    lm = linearize(PlanarChain(load_chain_robot("gymnast").view("controller")))
    with pytest.raises(InputError, match="sample time Ts must be a positive"):
        lm.discretize(ts)


def test_handstand_posture() -> None:
    np.testing.assert_array_equal(handstand(4), [np.pi / 2, 0, 0, 0])
