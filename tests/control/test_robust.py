"""The issue-7 balance controller: its parts against the thesis, the servo model and physics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.control.lqr import dlqr
from bioloid.control.registry import make_controller
from bioloid.control.robust import RobustBalance, plant_family, robust_controller, spectral_radius
from bioloid.dynamics import PlanarChain, linearize
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot
from bioloid.servo.ax12 import JointActuator
from bioloid.simulation.scenarios import get_scenario, run_scenario

# eq. 6.8 (Ts = 0.01, Q = 100·I6, R = I2), with the ERRATA's sign of entry (2, 2)
K_6_8 = np.array(
    [
        [-75.7584, -32.1872, -11.4543, -13.0048, -6.2134, -2.3442],
        [-62.057, -26.9283, -9.0351, -10.6539, -5.1619, -1.8225],
    ]
)


def test_without_its_additions_the_core_is_the_thesis_dlqr() -> None:
    c = RobustBalance(
        load_chain_robot("gymnast"),
        ts=0.01,
        Q=100.0,
        R=1.0,
        posture=(0.0, 0.0),
        friction=False,
        kalman=False,
        deadzone=0.0,
    )
    assert_allclose(c.K, K_6_8, rtol=2e-4, atol=2e-3)


def test_deadzone_compensation_inverts_the_servo_dead_zone() -> None:
    c = robust_controller(deadzone=0.10)
    servo = JointActuator(servos=2, deadzone=0.10)
    u = np.linspace(-1.5, 1.5, 61)
    u = u[np.abs(u) >= c.smoothing]
    delivered = servo(np.array([c.compensate([v, v])[0] for v in u]))
    # within the servo's command rounding (one speed unit on two servos)
    assert_allclose(delivered, u, atol=servo.resolution)
    # without compensation the dead zone eats 10 % of 1023 units on each servo
    expected = np.sign(u) * np.maximum(0.0, np.abs(u) - c.tau_dz[0])
    assert_allclose(servo(u), expected, atol=servo.resolution)


def test_saturation_is_what_the_servos_can_deliver() -> None:
    c = robust_controller(deadzone=0.10)
    servo = JointActuator(servos=2, deadzone=0.10)
    assert_allclose(c.u_max, servo.joint_max_torque)
    assert c.u_max[0] < 2.0  # the dead zone takes its share of the 1023 units


def test_the_lqr_gain_spectral_radius_is_that_of_its_design() -> None:
    robot = load_chain_robot("gymnast")
    chain = PlanarChain(robot.view("controller", friction=True))
    m = linearize(chain).discretize(0.01)
    d = dlqr(m.A, m.B, 100.0, 10.0, 0.01)
    fam = plant_family(robot, friction=(0.3,), draws=0, cog_offset=0.0)
    assert_allclose(spectral_radius(fam, d.K), np.abs(d.closed_loop_poles).max(), rtol=1e-9)


def test_the_registry_builds_it() -> None:
    c = make_controller("robust", None, ts=0.01, compensation="table")
    assert isinstance(c, RobustBalance)
    assert c.ts == 0.01


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"posture": (0.1,)}, "posture must have 2"),
        ({"deadzone": 1.5}, "deadzone must be a fraction"),
        ({"gain": "magic"}, "gain must be 'lqr' or 'minimax'"),
        ({"model": "ideal"}, "model must be 'controller' or 'real'"),
        ({"smoothing": 0.0}, "smoothing must be a positive"),
    ],
)
def test_bad_options_are_refused(options: dict[str, object], match: str) -> None:
    with pytest.raises(InputError, match=match):
        robust_controller(**options)  # type: ignore[arg-type]


@pytest.mark.slow
def test_with_every_non_ideality_it_balances_30_s_where_the_dlqr_falls() -> None:
    sc = get_scenario("all-nonidealities")
    assert sc.duration == 30.0 and sc.deadzone == 0.10 and sc.friction and sc.encoder and sc.gyro
    base = run_scenario(sc, plant_step=2e-3).outcome
    ours = run_scenario(sc.replace(controller="robust"), plant_step=2e-3)
    assert not base.balanced and base.fell_at is not None and base.fell_at < 6.0
    assert ours.outcome.balanced, ours.outcome.reason
    # physics: balanced means the real CoG ends over the bar and the torques stay in range
    assert abs(ours.outcome.final_cog_angle) < math.radians(2.0)
    assert max(ours.outcome.peak_torque) <= 2.0
