"""The compiled RK4 kernels: today's planar plant to the last bit, MuJoCo to 1e-6, any n.

The kernels are compiled once per process (and cached on disk by Numba); every test here
shares that compilation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.dynamics import ChainParameters, PlanarChain
from bioloid.dynamics.compiled import PARALLEL_BATCH, ChainCoefficients, derivative, rk4
from bioloid.errors import InputError
from bioloid.simulation.plants import MujocoPlant, PlanarPlant


def _random_chain(n: int, rng: np.random.Generator) -> PlanarChain:
    return PlanarChain(
        ChainParameters(
            length=rng.uniform(0.1, 0.3, n),
            com_along=rng.uniform(0.05, 0.15, n),
            com_across=rng.uniform(-0.02, 0.02, n),
            mass=rng.uniform(0.2, 1.0, n),
            inertia=rng.uniform(1e-3, 5e-3, n),
            friction=rng.uniform(0.0, 0.3, n),
            actuated=np.arange(n) > 0,
        )
    )


@pytest.mark.parametrize(("com", "friction"), [("real", True), ("axis", False)])
def test_ten_seconds_equal_the_planar_plant_to_1e_12_rad(
    com: str, friction: bool, rng: np.random.Generator
) -> None:
    """10 s under random torques held 10 ms, from a swing (not a rest): the same trajectory
    as PlanarPlant.step (its Python floats) to 1e-12 rad and rad/s at every period."""
    plant = PlanarPlant(com=com, friction=friction, h=1e-3)  # type: ignore[arg-type]
    coef = ChainCoefficients.from_chains([plant.chain])
    x0 = np.array([math.pi / 2 + 0.3, 0.2, -0.1, 0.5, -1.0, 0.3])
    plant.reset(x0[:3], x0[3:])
    x = x0[None].copy()
    worst = 0.0
    for _ in range(1000):
        u = rng.uniform(-2.5, 2.5, 2)
        plant.step(u, 0.01)
        tau = plant.chain.T @ np.clip(u, -plant.torque_limit, plant.torque_limit)
        x = rk4(coef, x, tau[None], plant.h, 10)
        worst = max(worst, float(np.abs(x[0] - np.r_[plant.q, plant.qd]).max()))
    assert plant.t == pytest.approx(10.0)
    assert worst < 1e-12
    assert np.ptp(x[0, :3]) > 0.1  # it moved: a real trajectory, not a rest


def test_free_swing_agrees_with_mujoco_to_1e_6_rad() -> None:
    """tests/simulation/test_plants.py's acceptance test, on the compiled kernel."""
    q0 = [math.pi / 2 + 0.3, 0.2, -0.1]
    planar = PlanarPlant(com="axis", h=2e-4)
    mj = MujocoPlant(com="axis", h=2e-4, limits=False)
    mj.reset(q0)
    coef = ChainCoefficients.from_chains([planar.chain])
    x = np.array([[*q0, 0.0, 0.0, 0.0]])
    worst = 0.0
    for _ in range(20):
        x = rk4(coef, x, np.zeros((1, 3)), 2e-4, 500)
        mj.step([0.0, 0.0], 0.1)
        worst = max(worst, float(np.abs(x[0, :3] - mj.q).max()))
    assert worst < 1e-6
    assert abs(x[0, 0] - q0[0]) > 1.0  # it swung past the horizontal


@pytest.mark.parametrize("n", [1, 2, 5, 8])
def test_any_n_is_rk4_on_the_chain_equations(n: int, rng: np.random.Generator) -> None:
    """For n links the kernel's derivative is PlanarChain.state_derivative, and one step is
    RK4 on it (NumPy's batched linear algebra, an independent evaluation)."""
    chains = [_random_chain(n, rng) for _ in range(4)]
    coef = ChainCoefficients.from_chains(chains)
    x = np.concatenate([rng.uniform(-2, 2, (4, n)), rng.uniform(-4, 4, (4, n))], axis=1)
    tau = rng.uniform(-1, 1, (4, n))
    tau[:, 0] = 0.0  # joint 1 is passive: the chain takes T·u, u the actuated joints' torques
    h = 1e-3
    got_f = derivative(coef, x, tau)
    got = rk4(coef, x, tau, h, 1)
    for i, ch in enumerate(chains):
        u = tau[i][ch.params.actuated]
        assert_allclose(ch.joint_torques(u), tau[i], rtol=0, atol=0)
        f = ch.state_derivative
        assert_allclose(got_f[i], f(x[i], u), rtol=1e-10, atol=1e-10)
        k1 = f(x[i], u)
        k2 = f(x[i] + 0.5 * h * k1, u)
        k3 = f(x[i] + 0.5 * h * k2, u)
        k4 = f(x[i] + h * k3, u)
        assert_allclose(got[i], x[i] + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("n", [2, 5])
def test_derivative_matches_chain_with_any_torque(n: int, rng: np.random.Generator) -> None:
    """Joint torques on every joint (the kernel's τ), against M⁻¹(τ − bias) from NumPy."""
    chains = [_random_chain(n, rng) for _ in range(3)]
    coef = ChainCoefficients.from_chains(chains)
    x = np.concatenate([rng.uniform(-2, 2, (3, n)), rng.uniform(-4, 4, (3, n))], axis=1)
    tau = rng.uniform(-1, 1, (3, n))
    got = derivative(coef, x, tau)
    for i, ch in enumerate(chains):
        m = ch.mass_matrix(x[i, :n])
        qdd = np.linalg.solve(m, tau[i] - ch.bias(x[i, :n], x[i, n:]))
        assert_allclose(got[i], np.r_[x[i, n:], qdd], rtol=1e-10, atol=1e-10)


def test_batch_samples_are_independent(rng: np.random.Generator) -> None:
    """Each sample runs its own chain; an inactive sample is left as it was."""
    chains = [_random_chain(3, rng) for _ in range(3)]
    coef = ChainCoefficients.from_chains(chains)
    x = rng.uniform(-1, 1, (3, 6))
    tau = rng.uniform(-1, 1, (3, 3))
    both = rk4(coef, x, tau, 1e-3, 50, active=[True, False, True])
    assert_allclose(both[1], x[1], rtol=0, atol=0)
    for i in (0, 2):
        alone = rk4(
            ChainCoefficients.from_chains([chains[i]]), x[i : i + 1], tau[i : i + 1], 1e-3, 50
        )
        assert_allclose(both[i], alone[0], rtol=0, atol=0)


@pytest.mark.slow  # compiles the threaded kernel (about 8 s of CPU, once: Numba caches it)
def test_threaded_batch_equals_serial(rng: np.random.Generator) -> None:
    """A batch of PARALLEL_BATCH samples or more runs on threads: the same states."""
    chains = [_random_chain(3, rng) for _ in range(PARALLEL_BATCH)]
    coef = ChainCoefficients.from_chains(chains)
    x = rng.uniform(-1, 1, (PARALLEL_BATCH, 6))
    tau = rng.uniform(-1, 1, (PARALLEL_BATCH, 3))
    threaded = rk4(coef, x, tau, 1e-3, 20)
    for i in range(0, PARALLEL_BATCH, 7):
        alone = rk4(
            ChainCoefficients.from_chains([chains[i]]), x[i : i + 1], tau[i : i + 1], 1e-3, 20
        )
        assert_allclose(threaded[i], alone[0], rtol=0, atol=0)


def test_bad_shapes_are_refused() -> None:
    coef = ChainCoefficients.from_chains([PlanarPlant().chain])
    with pytest.raises(InputError, match=r"states must have shape \(1, 6\)"):
        rk4(coef, np.zeros((1, 4)), np.zeros((1, 3)), 1e-3)
    with pytest.raises(InputError, match="tau must have shape"):
        rk4(coef, np.zeros((1, 6)), np.zeros((1, 2)), 1e-3)
    with pytest.raises(InputError, match="h must be a positive"):
        rk4(coef, np.zeros((1, 6)), np.zeros((1, 3)), 0.0)
    with pytest.raises(InputError, match="same n"):
        ChainCoefficients.from_chains(
            [PlanarPlant().chain, _random_chain(2, np.random.default_rng(0))]
        )
