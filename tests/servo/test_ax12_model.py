"""The AX-12 model: eq. 3.5 in wheel mode, position loop, dead zone, voltage, torque, ticks."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal
from numpy.testing import assert_allclose

from bioloid.errors import InputError
from bioloid.servo import ServoModel
from bioloid.servo.ax12 import AX12Model, _EigenZOH, position_model_continuous
from bioloid.servo.interface import ServoCommand
from bioloid.servo.parameters import load_parameters
from bioloid.units import RAD_PER_TICK, RADS_PER_SPEED_UNIT

TS = 0.01
P = load_parameters()


def wheel(frac: float, **kw: float) -> ServoCommand:
    return ServoCommand(torque_enabled=True, wheel_mode=True, moving_speed=frac, **kw)  # type: ignore[arg-type]


def run_wheel(model: AX12Model, fracs: np.ndarray, **kw: float) -> np.ndarray:
    """Positions read before each command, as the thesis's 10 ms loop reads them."""
    theta = [model.true_position]
    for f in fracs:
        model.step(TS, wheel(float(f), **kw))
        theta.append(model.true_position)
    return np.asarray(theta)


def test_is_a_servo_model() -> None:
    assert isinstance(AX12Model(), ServoModel)


@pytest.mark.parametrize("deadzone", [0.0, 0.10])
def test_wheel_mode_velocity_follows_eq_3_5(deadzone: float) -> None:
    rng = np.random.default_rng(1)
    fracs = 0.4 * np.sign(rng.standard_normal(400))  # binary input never sits in the dead zone
    theta = run_wheel(AX12Model(deadzone=deadzone), fracs)
    vel = np.diff(theta) / TS  # eq. 3.4
    ref = fracs * 1023 * RADS_PER_SPEED_UNIT
    expected = scipy.signal.lfilter([0.0, 0.06217], [1.0, -1.469, 0.5544], ref)
    # the velocity over step k is the estimate eq. 3.4 makes at sample k + 1
    assert_allclose(vel[:-1], expected[1:], atol=1e-9)


def test_steady_wheel_speed_is_dc_gain_and_scales_with_voltage() -> None:
    frac = 0.5
    ref = frac * 1023 * RADS_PER_SPEED_UNIT
    for volts in (10.0, 8.0):
        m = AX12Model()
        for _ in range(300):
            s = m.step(TS, wheel(frac, supply_voltage=volts))
        assert m.state.voltage == volts
        expected = P.tf_dc_gain * ref * volts / 10.0
        assert s.velocity == pytest.approx(expected, abs=RADS_PER_SPEED_UNIT)


def test_stiction_dead_zone_stops_small_commands() -> None:
    m = AX12Model(deadzone=0.10)
    theta = run_wheel(m, np.full(100, 0.09))
    assert np.all(theta == 0.0)
    theta = run_wheel(m, np.full(100, 0.11))
    assert theta[-1] > 0.1


def test_holding_a_load_follows_eq_3_3_slope() -> None:
    # open loop: a load slows the shaft; the command that holds torque T still is T / slope
    units = 300
    hold = P.torque_speed.slope * units
    m = AX12Model(deadzone=0.0)
    for _ in range(500):
        s = m.step(TS, wheel(units / 1023), external_torque=-hold)
    assert abs(s.velocity) <= RADS_PER_SPEED_UNIT
    assert s.load == pytest.approx(hold / P.max_torque, rel=1e-3)


def test_open_loop_speed_drops_under_load() -> None:
    free, loaded = AX12Model(deadzone=0.0), AX12Model(deadzone=0.0)
    for _ in range(300):
        a = free.step(TS, wheel(0.6))
        b = loaded.step(TS, wheel(0.6), external_torque=-0.2)
    assert b.velocity < a.velocity - 1.0


def test_motor_torque_is_limited() -> None:
    m = AX12Model(deadzone=0.0)
    for _ in range(300):
        s = m.step(TS, wheel(1.0, torque_limit=0.5), external_torque=-5.0)
        assert abs(s.load) <= 0.5 + 1e-12
    assert s.velocity < 0  # 5 N·m back-drives a servo limited to 0.5 N·m


@pytest.mark.parametrize("goal_tick", [300, 420, 600, 700])
def test_joint_mode_reaches_goal_within_compliance(goal_tick: int) -> None:
    cmd = ServoCommand(
        torque_enabled=True,
        goal_position=(goal_tick - 512) * RAD_PER_TICK,
        cw_margin=RAD_PER_TICK,
        ccw_margin=RAD_PER_TICK,
        cw_slope=32 * RAD_PER_TICK,
        ccw_slope=32 * RAD_PER_TICK,
        punch=32 / 1023,
    )
    m = AX12Model()  # the wheel-mode dead zone does not stop the position loop
    for _ in range(200):
        s = m.step(TS, cmd)
    # within the compliance margin (1 tick), read to the nearest tick
    assert abs(round(s.position / RAD_PER_TICK) + 512 - goal_tick) <= 1
    assert abs(m.true_position - cmd.goal_position) <= 1.5 * RAD_PER_TICK
    assert not s.moving
    assert s.position / RAD_PER_TICK == pytest.approx(round(s.position / RAD_PER_TICK), abs=1e-9)


def test_joint_mode_moving_speed_caps_speed() -> None:
    cap = 1.5
    cmd = ServoCommand(torque_enabled=True, goal_position=2.0, moving_speed=cap)
    m = AX12Model()
    speeds = [m.step(TS, cmd).velocity for _ in range(100)]
    assert max(speeds) == pytest.approx(cap, abs=2 * RADS_PER_SPEED_UNIT)


def test_sensed_position_is_quantised_and_limited() -> None:
    m = AX12Model(position=0.1234)
    assert m.state.position == pytest.approx(round(0.1234 / RAD_PER_TICK) * RAD_PER_TICK)
    m.reset(math.radians(170))
    assert m.state.position == pytest.approx(511 * RAD_PER_TICK)
    assert m.state.temperature == P.temperature


def test_step_size_does_not_change_the_motion() -> None:
    a, b = AX12Model(deadzone=0.0), AX12Model(deadzone=0.0)
    for f in (0.3, -0.5, 0.7, 0.2):
        a.step(TS, wheel(f))
        b.step(TS / 4, wheel(f))
        b.step(TS / 4, wheel(f))
        b.step(TS / 2, wheel(f))
    assert b.true_position == pytest.approx(a.true_position, rel=1e-9)


def test_torque_off_stays_put_and_bad_dt_rejected() -> None:
    m = AX12Model(position=0.2)
    for _ in range(50):
        m.step(TS, ServoCommand(torque_enabled=False, wheel_mode=True, moving_speed=1.0))
    assert m.true_position == pytest.approx(0.2, abs=1e-12)
    with pytest.raises(InputError, match="dt"):
        m.step(0.0, ServoCommand())
    with pytest.raises(InputError, match="deadzone"):
        AX12Model(deadzone=2.0)


@pytest.mark.parametrize("dt", [1e-4, 0.0037, 0.01, 0.25])
def test_eigen_zoh_equals_the_matrix_exponential(dt: float) -> None:
    cont = position_model_continuous()
    ad, bd = cont.discretize(dt)
    ad2, bd2 = _EigenZOH(cont)(dt)
    assert_allclose(np.array(ad2), ad, rtol=1e-9, atol=1e-12)
    assert_allclose(np.array(bd2), bd[:, 0], rtol=1e-9, atol=1e-12)
