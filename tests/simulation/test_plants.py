"""The two plants: the same equations, so they agree; and physics holds on each."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.dynamics import PlanarChain
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot
from bioloid.simulation.plants import MujocoPlant, PlanarPlant, make_plant


def test_free_swing_planar_and_mujoco_agree_to_1e_6_rad() -> None:
    """The issue's acceptance test: CoGs on the axes, a 2 s free swing, within 1e-6 rad."""
    q0 = [math.pi / 2 + 0.3, 0.2, -0.1]
    planar = PlanarPlant(com="axis", h=2e-4)
    mj = MujocoPlant(com="axis", h=2e-4, limits=False)
    for p in (planar, mj):
        p.reset(q0)
    worst = 0.0
    for _ in range(20):  # compare every 0.1 s along the swing
        planar.step([0.0, 0.0], 0.1)
        mj.step([0.0, 0.0], 0.1)
        worst = max(worst, float(np.abs(planar.q - mj.q).max()))
    assert planar.t == pytest.approx(2.0) and mj.t == pytest.approx(2.0)
    assert worst < 1e-6
    assert_allclose(planar.qd, mj.qd, atol=1e-5)
    # it really swung: the arms went past the horizontal
    assert abs(planar.q[0] - q0[0]) > 1.0


def test_real_cog_and_friction_plants_agree_under_torque() -> None:
    q0 = [math.pi / 2 + 0.05, 0.0, 0.0]
    planar = PlanarPlant(com="real", friction=True, h=1e-3)
    mj = MujocoPlant(com="real", friction=True, h=1e-3, limits=False)
    for p in (planar, mj):
        p.reset(q0, [0.1, 0.0, -0.2])
    for _ in range(50):
        planar.step([0.3, -0.1], 0.01)
        mj.step([0.3, -0.1], 0.01)
    assert_allclose(planar.q, mj.q, atol=1e-8)
    assert planar.torso_rate() == pytest.approx(mj.torso_rate(), abs=1e-7)


@pytest.mark.parametrize(("com", "friction"), [("real", True), ("axis", False)])
def test_one_plant_step_is_rk4_on_the_chain_equations(
    com: str, friction: bool, rng: np.random.Generator
) -> None:
    """The plant's scalar equations (written out for speed) against PlanarChain's NumPy ones."""
    plant = PlanarPlant(com=com, friction=friction, h=1e-3)  # type: ignore[arg-type]
    chain = plant.chain
    h = plant.h
    for _ in range(50):
        x = np.concatenate([rng.uniform(-3, 3, 3), rng.uniform(-6, 6, 3)])
        u = rng.uniform(-2, 2, 2)
        k1 = chain.state_derivative(x, u)
        k2 = chain.state_derivative(x + 0.5 * h * k1, u)
        k3 = chain.state_derivative(x + 0.5 * h * k2, u)
        k4 = chain.state_derivative(x + h * k3, u)
        want = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        plant.reset(x[:3], x[3:])
        plant.step(u, h)
        assert_allclose(np.concatenate([plant.q, plant.qd]), want, rtol=1e-12, atol=1e-12)


def test_planar_plant_conserves_energy_to_fourth_order() -> None:
    """Without friction energy is conserved up to RK4's O(h⁴) error: halving h cuts it ~16×."""
    robot = load_chain_robot("gymnast")
    chain = PlanarChain(robot.view("real", friction=False))
    q0 = np.array([2.2, 0.5, -0.4])
    e0 = float(chain.energy(q0, np.zeros(3)).total)
    drift = []
    for h in (1e-3, 5e-4):
        p = PlanarPlant(robot, com="real", friction=False, h=h)
        p.reset(q0)
        worst = 0.0
        for _ in range(100):
            p.step([0.0, 0.0], 0.01)
            worst = max(worst, abs(float(chain.energy(p.q, p.qd).total) - e0))
        drift.append(worst)
    assert drift[0] < 1e-6  # J, of about 3 J of swing energy
    assert drift[0] / drift[1] > 8.0  # 2⁴ = 16 for a fourth-order method


def test_bar_friction_dissipates_energy_at_the_rate_of_the_damper() -> None:
    robot = load_chain_robot("gymnast")
    chain = PlanarChain(robot.view("real", friction=True))
    p = PlanarPlant(robot, com="real", friction=True, h=1e-3)
    p.reset([0.3, 0.0, 0.0])
    e_prev = float(chain.energy(p.q, p.qd).total)
    lost, predicted = 0.0, 0.0
    for _ in range(200):
        w0 = p.qd[0]
        p.step([0.0, 0.0], 0.005)
        e = float(chain.energy(p.q, p.qd).total)
        lost += e_prev - e
        predicted += 0.3 * 0.5 * (w0**2 + p.qd[0] ** 2) * 0.005  # ∫ b·q̇1² dt (trapezoid)
        e_prev = e
    assert lost > 0
    assert lost == pytest.approx(predicted, rel=2e-3)


def test_torso_rate_is_the_absolute_rate_of_the_torso() -> None:
    p = PlanarPlant()
    p.reset([1.0, 0.0, 0.0], [0.3, -0.1, 0.7])
    assert p.torso_rate() == pytest.approx(0.2)


def test_plants_reject_bad_input() -> None:
    p = make_plant("planar")
    with pytest.raises(InputError, match="multiple"):
        p.step([0.0, 0.0], 0.0015)
    with pytest.raises(InputError, match="2 entries"):
        p.step([0.0], 0.001)
    with pytest.raises(InputError, match="n = 3"):
        p.reset([0.0, 0.0])
    with pytest.raises(InputError, match="plant must be"):
        make_plant("bullet")  # type: ignore[arg-type]


def test_planar_torque_is_clamped_like_the_mujoco_ctrlrange() -> None:
    q0 = [math.pi / 2, 0.0, 0.0]
    a, b = PlanarPlant(h=1e-3), PlanarPlant(h=1e-3)
    mj = MujocoPlant(h=1e-3, limits=False)
    for p in (a, b, mj):
        p.reset(q0)
    a.step([5.0, -5.0], 0.05)
    b.step([2.0, -2.0], 0.05)
    mj.step([5.0, -5.0], 0.05)
    assert_allclose(a.q, b.q, atol=1e-15)
    assert_allclose(a.q, mj.q, atol=1e-9)
