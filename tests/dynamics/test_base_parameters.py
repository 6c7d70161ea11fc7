"""The chain's dynamics are linear in its base parameters: round trip, regressors, identities."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.dynamics import ChainParameters, PlanarChain, upright_equilibrium
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot


def _random_chain(n: int, seed: int) -> PlanarChain:
    rng = np.random.default_rng(seed)
    actuated = np.ones(n, dtype=bool)
    actuated[0] = False
    return PlanarChain(
        ChainParameters(
            length=rng.uniform(0.1, 0.3, n),
            com_along=rng.uniform(0.03, 0.15, n),
            com_across=rng.uniform(-0.03, 0.03, n),
            mass=rng.uniform(0.2, 1.0, n),
            inertia=rng.uniform(1e-4, 3e-3, n),
            friction=np.r_[rng.uniform(0, 0.5), np.zeros(n - 1)],
            actuated=actuated,
        )
    )


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_a_chain_rebuilt_from_its_base_parameters_moves_the_same(n: int) -> None:
    chain = _random_chain(n, seed=n)
    theta = chain.base_parameters()
    assert theta.size == chain.n_base == 3 * n + n * (n - 1)
    # a template with other masses and lengths: only theta carries the dynamics
    other = _random_chain(n, seed=100 + n).params
    rebuilt = PlanarChain.from_base_parameters(other, theta, friction=chain.params.friction)
    rng = np.random.default_rng(0)
    q, qd, qdd = (rng.normal(size=(40, n)) for _ in range(3))
    assert_allclose(
        rebuilt.inverse_dynamics(q, qd, qdd), chain.inverse_dynamics(q, qd, qdd), atol=1e-12
    )
    assert_allclose(rebuilt.gravity(q), chain.gravity(q), atol=1e-12)
    assert_allclose(rebuilt.base_parameters(), theta, atol=1e-15)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_the_regressor_times_theta_is_the_inverse_dynamics(n: int) -> None:
    chain = _random_chain(n, seed=7 * n)
    rng = np.random.default_rng(1)
    q, qd, qdd = (rng.normal(size=(25, n)) for _ in range(3))
    y = chain.regressor(q, qd, qdd)
    assert y.shape == (25, n, chain.n_base)
    friction = qd * chain.params.friction
    assert_allclose(
        y @ chain.base_parameters() + friction, chain.inverse_dynamics(q, qd, qdd), atol=1e-12
    )


def test_momentum_change_equals_the_impulse_on_a_simulated_swing() -> None:
    """Lagrange in integral form: Δ(M·q̇) − ∫(∂T/∂q − ∂U/∂q) dt + D·Δq = ∫τ dt."""
    chain = PlanarChain(load_chain_robot("gymnast").view("real", friction=True))
    h, steps = 1e-3, 1500
    u = np.array([0.3, -0.2])
    x = np.r_[-1.2, 0.4, 0.5, 0.0, 0.0, 0.0]
    xs = [x]
    for _ in range(steps):  # RK4 with constant torques
        k1 = chain.state_derivative(x, u)
        k2 = chain.state_derivative(x + h / 2 * k1, u)
        k3 = chain.state_derivative(x + h / 2 * k2, u)
        k4 = chain.state_derivative(x + h * k3, u)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xs.append(x)
    traj = np.array(xs)
    q, qd = traj[:, :3], traj[:, 3:]
    yp, yf = chain.momentum_regressor(q, qd)
    theta = chain.base_parameters()
    force = yf @ theta
    integral = ((force[1:] + force[:-1]) / 2 * h).sum(axis=0)
    lhs = (yp[-1] - yp[0]) @ theta - integral + chain.params.friction * (q[-1] - q[0])
    assert_allclose(lhs, np.r_[0.0, u * steps * h], atol=2e-6)


def test_the_upright_equilibrium_needs_only_the_dynamics() -> None:
    chain = PlanarChain(load_chain_robot("gymnast").view("real", friction=True))
    rebuilt = PlanarChain.from_base_parameters(
        load_chain_robot("gymnast").view("controller"), chain.base_parameters()
    )
    q = upright_equilibrium(chain, (0.0, 0.1))
    assert_allclose(upright_equilibrium(rebuilt, (0.0, 0.1)), q, atol=1e-12)
    # the CoG is over the bar there (the real view knows where the CoGs are)
    assert abs(float(chain.com(q)[0])) < 1e-12


def test_bad_base_parameters_are_refused() -> None:
    params = load_chain_robot("gymnast").view("controller")
    with pytest.raises(InputError, match="theta must have 15 finite base parameters"):
        PlanarChain.from_base_parameters(params, np.ones(14))
    with pytest.raises(InputError, match="theta must have 15"):
        PlanarChain.from_base_parameters(params, np.r_[np.ones(14), np.nan])
