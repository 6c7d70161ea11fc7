"""AX12Bank: the same control law as AX12Model, vectorised; the motor's torque-speed line."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.errors import InputError
from bioloid.servo.ax12 import AX12Model, position_model_continuous
from bioloid.servo.bank import AX12Bank, gear_friction, motor_damping, reflected_inertia
from bioloid.servo.interface import ServoCommand
from bioloid.servo.parameters import load_parameters
from bioloid.units import RAD_PER_TICK, RADS_PER_SPEED_UNIT

P = load_parameters()


def random_command(rng: np.random.Generator) -> ServoCommand:
    return ServoCommand(
        torque_enabled=bool(rng.random() < 0.9),
        wheel_mode=bool(rng.random() < 0.2),
        goal_position=float(rng.uniform(-2.5, 2.5)),
        moving_speed=float(
            rng.uniform(-1, 1) if rng.random() < 0.2 else rng.uniform(0, 6) * (rng.random() < 0.5)
        ),
        torque_limit=float(rng.uniform(0.1, 1.0)),
        cw_margin=float(rng.integers(0, 4) * RAD_PER_TICK),
        ccw_margin=float(rng.integers(0, 4) * RAD_PER_TICK),
        cw_slope=float(2 ** rng.integers(1, 8) * RAD_PER_TICK),
        ccw_slope=float(2 ** rng.integers(1, 8) * RAD_PER_TICK),
        punch=float(rng.integers(0, 100) / 1023),
        cw_limit=float(rng.uniform(-2.6, -1.0)),
        ccw_limit=float(rng.uniform(1.0, 2.6)),
    )


def test_same_control_law_as_the_servo_model() -> None:
    rng = np.random.default_rng(7)
    n = 300
    bank = AX12Bank(n)
    theta = rng.integers(-500, 500, size=n) * RAD_PER_TICK  # on ticks: the encoder is exact
    expect = []
    for i in range(n):
        cmd = random_command(rng)
        bank.set_command(i, cmd)
        assert bank.command(i) == cmd
        servo = AX12Model(position=float(theta[i]))
        expect.append(servo.output_fraction(cmd))
    assert_allclose(bank.output_fraction(theta), expect, atol=1e-12)


def test_motor_torque_speed_line() -> None:
    bank = AX12Bank(3)
    bank.torque_enabled[:] = True
    bank.wheel_mode[:] = True
    bank.moving_speed[:] = [0.5, 0.5, -1.0]
    slope = P.torque_speed.slope
    no_load = 0.5 * 1023 * P.tf_dc_gain * RADS_PER_SPEED_UNIT  # eq. 3.5's steady speed
    tau = bank.torques(np.zeros(3), [0.0, no_load, 0.0])
    # stalled: slope·u; at eq. 3.5's no-load speed: nothing; full reverse: the 1 N·m limit
    assert_allclose(tau, [slope * 0.5 * 1023, 0.0, -P.max_torque], atol=1e-12)
    # the line's slope in ω is the back-EMF damping
    d = bank.torques(np.zeros(3), [0.1, 0.1, 0.0]) - bank.torques(np.zeros(3), [0.0, 0.0, 0.0])
    assert_allclose(d[:2], -0.1 * motor_damping(), rtol=1e-12)
    bank.torque_limit[:] = 0.2
    assert np.all(np.abs(bank.torques(np.zeros(3), np.zeros(3))) <= 0.2 * P.max_torque + 1e-15)
    bank.torque_enabled[:] = False
    assert_allclose(bank.torques(np.zeros(3), [3.0, -3.0, 1.0]), 0.0)


def test_position_loop_holds_and_pushes_back() -> None:
    bank = AX12Bank(1)
    bank.torque_enabled[:] = True
    bank.goal_position[:] = 0.0
    margin, slope = P.margin_ticks, P.slope_ticks
    # inside the compliance margin (encoder rounding included): no torque
    assert bank.torques([margin * RAD_PER_TICK], [0.0])[0] == 0.0
    assert bank.torques([0.4 * RAD_PER_TICK], [0.0])[0] == 0.0
    # just out of it: punch, pushing back towards the goal
    t1 = bank.torques([(margin + 1) * RAD_PER_TICK], [0.0])[0]
    punch = P.punch_units / 1023 + (1 - P.punch_units / 1023) / slope
    assert t1 == pytest.approx(-P.torque_speed.slope * 1023 * punch)
    # past the slope: full output
    assert bank.torques([(margin + slope + 5) * RAD_PER_TICK], [0.0])[0] == -P.max_torque
    # a Moving Speed caps the output at the fraction whose no-load speed it is
    bank.moving_speed[:] = 1.0
    frac = bank.output_fraction([-1.0])[0]
    assert frac * 1023 * P.tf_dc_gain * RADS_PER_SPEED_UNIT == pytest.approx(1.0)


def test_joint_constants_from_the_servo_data() -> None:
    lam = np.linalg.eigvals(position_model_continuous().a)
    moving = lam[np.abs(lam) > 1e-9]
    # a first-order motor J/b with the mean response time of eq. 3.5's two poles
    assert reflected_inertia() / motor_damping() == pytest.approx(float(np.sum(-1 / moving).real))
    assert 1e-3 < reflected_inertia() < 1e-2
    assert motor_damping() == pytest.approx(
        P.torque_speed.slope / (P.tf_dc_gain * RADS_PER_SPEED_UNIT)
    )
    assert gear_friction() == pytest.approx(0.061, abs=5e-4)  # eq. 3.3's intercept (fitted)
    assert math.isfinite(motor_damping())


def test_bad_arguments() -> None:
    with pytest.raises(InputError, match="n must be a positive number of servos"):
        AX12Bank(0)
    with pytest.raises(InputError, match="deadzone must be a number"):
        AX12Bank(2, deadzone=1.5)
    with pytest.raises(InputError, match=r"servo index must be 0\.\.1"):
        AX12Bank(2).set_command(2, ServoCommand())
