"""The closed loop: LQR theory on rollouts, determinism, ZOH, sensors, failures as outcomes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.control.base import Controller, Measurement
from bioloid.control.controllers import StateFeedback, dlqr_controller, lqr_controller
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot
from bioloid.simulation.actuators import IdealActuator, ServoActuator
from bioloid.simulation.loop import simulate
from bioloid.simulation.plants import PlanarPlant
from bioloid.simulation.sensors import SensorConfig, Sensors
from bioloid.units import RAD_PER_TICK

HAND = np.array([math.pi / 2, 0.0, 0.0])
LEAN = HAND + np.array([0.05, 0.0, 0.0])
X0 = np.array([0.002, -0.001, 0.001, 0.0, 0.0, 0.0])  # small: the linear regime


def _model_plant() -> PlanarPlant:
    """The controller's own model as plant (CoGs on the axes, no friction)."""
    return PlanarPlant(com="axis", friction=False, h=1e-3)


def test_continuous_lqr_rollout_cost_equals_riccati() -> None:
    """∫ xᵀQx + uᵀRu dt = x0ᵀ·S·x0 (Q = I, R = I) on the model plant, to 1e-2."""
    ctrl = lqr_controller(ts=1e-3, compensation="none")
    res = simulate(
        _model_plant(),
        ctrl,
        duration=8.0,
        q0=HAND + X0[:3],
        qd0=X0[3:],
        actuator=IdealActuator([50.0, 50.0]),
    )
    tr = res.trajectory
    x = np.column_stack([tr.q - HAND, tr.qd])
    integrand = (x**2).sum(axis=1) + (tr.u_cmd**2).sum(axis=1)
    cost = float(np.sum(integrand[:-1]) * 1e-3)  # ZOH: u constant over each step
    assert ctrl.design is not None
    assert cost == pytest.approx(ctrl.design.cost(X0), rel=1e-2)
    assert res.outcome.balanced and res.outcome.final_error < 1e-5


def test_dlqr_rollout_cost_equals_discrete_riccati() -> None:
    """Σ xᵀQx + uᵀRu = x0ᵀ·S·x0 for DLQR on the model plant (exact ZOH model)."""
    ctrl = dlqr_controller(ts=0.01, compensation="none")
    res = simulate(
        _model_plant(),
        ctrl,
        duration=10.0,
        q0=HAND + X0[:3],
        qd0=X0[3:],
        actuator=IdealActuator([50.0, 50.0]),
    )
    tr = res.trajectory
    x = np.column_stack([tr.q - HAND, tr.qd])
    cost = float((100 * (x**2).sum(axis=1) + (tr.u_cmd**2).sum(axis=1))[:-1].sum())
    assert ctrl.design is not None
    assert cost == pytest.approx(ctrl.design.cost(X0), rel=1e-3)
    assert_allclose(np.diff(tr.t), 0.01, atol=1e-12)


def test_zero_order_hold_and_sampling() -> None:
    ctrl = dlqr_controller(ts=0.02)
    res = simulate(PlanarPlant(friction=False), ctrl, duration=1.0, q0=LEAN)
    tr = res.trajectory
    assert len(tr) == 51 and tr.t[-1] == pytest.approx(1.0)
    with pytest.raises(InputError, match="multiple"):
        simulate(PlanarPlant(h=3e-3), ctrl, duration=1.0, q0=HAND)


def test_simulate_is_a_pure_function_of_its_inputs() -> None:
    noisy = SensorConfig(encoder=True, gyro=True, gyro_noise=0.05)
    plant = PlanarPlant(friction=False)
    ctrl = dlqr_controller(compensation="table")
    a = simulate(plant, ctrl, duration=1.0, q0=LEAN, sensors=noisy, seed=3)
    b = simulate(plant, ctrl, duration=1.0, q0=LEAN, sensors=noisy, seed=3)
    c = simulate(plant, ctrl, duration=1.0, q0=LEAN, sensors=noisy, seed=4)
    assert np.array_equal(a.trajectory.q, b.trajectory.q)
    assert np.array_equal(a.trajectory.u, b.trajectory.u)
    assert not np.array_equal(a.trajectory.u, c.trajectory.u)


class _Constant:
    def __init__(self, value: float, ts: float = 0.01) -> None:
        self.ts = ts
        self.value = value

    def reset(self) -> None:
        pass

    def compute(self, t: float, meas: Measurement) -> np.ndarray:
        return np.full(2, self.value)


def test_an_uncontrolled_robot_falls_with_an_outcome_not_an_exception() -> None:
    ctrl: Controller = _Constant(0.0)
    res = simulate(PlanarPlant(), ctrl, duration=5.0, q0=LEAN, check_limits=False)
    o = res.outcome
    assert not o.balanced and o.fell_at is not None and 0.2 < o.fell_at < 5.0
    assert "fell" in o.reason and "CoG" in o.reason
    assert abs(o.final_cog_angle) > math.radians(30)
    assert res.trajectory.t[-1] == pytest.approx(o.fell_at)


def test_a_joint_past_its_limit_ends_the_run() -> None:
    res = simulate(PlanarPlant(), _Constant(-2.0), duration=5.0, q0=HAND)
    assert not res.outcome.balanced
    assert "past its limit" in res.outcome.reason


def test_non_finite_controller_output_ends_the_run() -> None:
    res = simulate(PlanarPlant(), _Constant(float("nan")), duration=1.0, q0=HAND)
    assert not res.outcome.balanced and "not finite" in res.outcome.reason
    assert res.outcome.fell_at == 0.0


def test_sensors_quantise_as_chapter_4_says() -> None:
    robot = load_chain_robot("gymnast")
    s = Sensors(
        SensorConfig(encoder=True, gyro=True),
        np.array([False, True, True]),
        gyro_link=1,
        gyro_resolution=robot.gyro_resolution,
    )
    q = np.array([1.6123, 0.01234, -0.0345])
    qd = np.array([0.31, -0.05, 0.2])
    m = s.measure(0.0, q, qd)
    ticks = m.q / RAD_PER_TICK
    assert_allclose(ticks, np.round(ticks), atol=1e-9)
    assert np.all(np.abs(m.q - q) <= RAD_PER_TICK / 2 + 1e-12)
    assert m.gyro is not None
    steps = m.gyro / math.radians(10.0)
    assert steps == pytest.approx(round(steps)) and abs(m.gyro - 0.26) <= math.radians(5)
    assert m.qd[0] == pytest.approx(m.gyro - m.qd[1])
    ideal = Sensors(SensorConfig(), np.array([False, True, True])).measure(0.0, q, qd)
    assert_allclose(ideal.q, q)
    assert_allclose(ideal.qd, qd)


def test_servo_actuator_dead_zone_and_saturation() -> None:
    robot = load_chain_robot("gymnast")
    act = ServoActuator(robot, deadzone=0.1)
    assert_allclose(act([0.1, -0.1]), [0.0, 0.0])
    out = act([5.0, -5.0])
    assert_allclose(out, [act.limit[0], -act.limit[1]])
    assert act.limit[0] < 2.0
    ideal = ServoActuator(robot)
    assert_allclose(ideal([0.5, -3.0]), [0.5, -2.0], atol=ideal.joints[0].resolution)


def test_bad_arguments_are_input_errors() -> None:
    ctrl = dlqr_controller()
    with pytest.raises(InputError, match="duration"):
        simulate(PlanarPlant(), ctrl, duration=-1.0, q0=HAND)
    with pytest.raises(InputError, match="shorter than the sample time"):
        simulate(PlanarPlant(), ctrl, duration=0.001, q0=HAND)
    with pytest.raises(InputError, match="ts must be"):
        StateFeedback(np.zeros((2, 6)), np.zeros(6), 0.0)
    with pytest.raises(InputError, match="sensor"):
        SensorConfig(gyro_noise=-1.0)
