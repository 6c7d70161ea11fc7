"""The virtual gymnast behind the bus (bioloid.bus.physics): registers are the simulated joints,
wheel-mode commands are eq. 3.3 torques, the KRG3 board reports the torso rate, the clocks."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from bioloid import units
from bioloid.bus import Bus, MemoryTransport, VirtualBus
from bioloid.bus.physics import BOARD_MODEL_NUMBER, GymnastWorld, PhysicsEndpoint
from bioloid.errors import BusTimeoutError, InputError, ServoError
from bioloid.robots import load_chain_robot
from bioloid.servo.ax12 import JointActuator
from bioloid.simulation.plants import PlanarPlant

#: times real I/O or the wall clock: `make test` runs it alone, after the parallel pass
pytestmark = pytest.mark.serial

ROBOT = load_chain_robot("gymnast")
TICK_DEG = 300.0 / 1023  # AX-12 position step
IDS = [(1, 2), (11, 12)]


def world(
    q0: tuple[float, ...] = (math.pi / 2 + 0.08, 0.0, 0.0),
    qd0: tuple[float, ...] = (0.0, 0.0, 0.0),
    deadzone: float = 0.0,
    **kw: object,
) -> GymnastWorld:
    one = JointActuator(servos=1, deadzone=deadzone)
    return GymnastWorld(
        PlanarPlant(ROBOT, friction=False),
        IDS,
        lambda u: float(one.output([u])),
        q0=q0,
        qd0=qd0,
        rate_step=ROBOT.gyro_resolution,
        **kw,  # type: ignore[arg-type]
    )


def bus_for(w: GymnastWorld, clock: str = "lockstep", period: float = 0.01) -> Bus:
    vb = VirtualBus(w.devices(), clock=clock)  # type: ignore[arg-type]
    return Bus(MemoryTransport(PhysicsEndpoint(vb, w, period)), retries=0, latency=0.0)


def test_board_answers_like_a_servo_with_its_own_table() -> None:
    bus = bus_for(world())
    assert bus.ping(100) == 0
    assert bus.read_raw(100, "model_number") == BOARD_MODEL_NUMBER
    assert bus.read_bytes(100, 2, 2) == bytes([1, 100])  # firmware 1, id 100
    with pytest.raises(ServoError, match="RANGE"):
        bus.read_bytes(100, 38, 4)  # past the 40-byte table
    with pytest.raises(ServoError, match="RANGE"):
        bus.write_bytes(100, 38, b"\x00\x00")  # the rate is read-only
    bus.write_raw(100, "id", 101)
    assert bus.ping(101) == 0
    bus.write_raw(101, "status_return_level", 0)  # then only PING answers
    with pytest.raises(BusTimeoutError):
        bus.read_bytes(101, 36, 4)


@pytest.mark.parametrize(("qd0", "counts"), [((0.3, -0.1, 0.2), 1), ((-1.0, 0.2, 0.0), -5)])
def test_gyro_reports_torso_rate_in_10_deg_s_counts(
    qd0: tuple[float, float, float], counts: int
) -> None:
    bus = bus_for(world(qd0=qd0))
    raw = bus.read_bytes(100, 36, 4)
    rate = units.decode_signed(int.from_bytes(raw[2:4], "little"))
    torso_deg_s = math.degrees(qd0[0] + qd0[1])  # the torso: arms + shoulders
    assert rate == counts == round(torso_deg_s / 10.0)
    hands = int.from_bytes(raw[0:2], "little", signed=True)
    assert hands == round((90.0 + math.degrees(0.08)) / TICK_DEG) == 323


def test_servo_registers_are_the_joints_mirrored_servos_read_minus_q() -> None:
    q0 = (math.pi / 2, math.radians(20.0), math.radians(-10.0))
    bus = bus_for(world(q0=q0, qd0=(0.0, 0.5, -0.25), directions={2: -1}))
    assert bus.read_raw(1, "present_position") == 512 + round(20.0 / TICK_DEG)
    assert bus.read_raw(2, "present_position") == 512 - round(20.0 / TICK_DEG)
    assert bus.read_raw(11, "present_position") == 512 - round(10.0 / TICK_DEG)
    rpm = 0.5 * 60 / (2 * math.pi)
    assert units.decode_signed(bus.read_raw(1, "present_speed")) == round(rpm / 0.111)
    assert units.decode_signed(bus.read_raw(12, "present_speed")) == -round(rpm / 2 / 0.111)


def _wheel(bus: Bus, speeds: dict[int, int], torque_limit: int = 1023) -> None:
    for i in speeds:
        bus.write_raw(i, "cw_angle_limit", 0)
        bus.write_raw(i, "ccw_angle_limit", 0)
        bus.write_raw(i, "torque_limit", torque_limit)
        bus.write_raw(i, "torque_enable", 1)
        bus.write_raw(i, "moving_speed", units.encode_signed(speeds[i]))


def test_wheel_commands_become_eq_3_3_torques() -> None:
    w = world(deadzone=0.10)
    bus = bus_for(w)
    assert np.all(w.torques() == 0.0)  # power-on: torque off
    _wheel(bus, {1: 600, 2: 600, 11: -600, 12: -600})
    # eq. 3.3 as printed: 1.023e-3 N·m a unit; the dead zone 10 % of 1023 units (§6.4)
    per_servo = 1.023e-3 * (600 - 102.3)
    np.testing.assert_allclose(w.torques(), [2 * per_servo, -2 * per_servo], rtol=5e-3)
    bus.write_raw(2, "torque_enable", 0)
    np.testing.assert_allclose(w.torques()[0], per_servo, rtol=5e-3)
    bus.write_raw(11, "ccw_angle_limit", 1023)  # joint mode: no torque from the model
    np.testing.assert_allclose(w.torques()[1], -per_servo, rtol=5e-3)


def test_torque_saturates_at_1_nm_a_servo_and_follows_torque_limit() -> None:
    w = world()
    bus = bus_for(w)
    _wheel(bus, {1: 1023, 2: 1023, 11: -1023, 12: -1023})  # 1.048 N·m each, over 1 N·m
    np.testing.assert_allclose(w.torques(), [2.0, -2.0], rtol=0, atol=1e-12)
    _wheel(bus, {1: 1023, 2: 1023}, torque_limit=512)
    np.testing.assert_allclose(w.torques()[0], 2 * 512 / 1023, rtol=1e-12)
    assert units.load_to_fraction(bus.read_raw(1, "present_load")) == pytest.approx(0.0)
    bus.sync_write("moving_speed", {1: 1023}, raw=True)  # a step: Present Load follows
    assert units.load_to_fraction(bus.read_raw(1, "present_load")) == pytest.approx(
        512 / 1023, abs=1e-3
    )


def test_lockstep_advances_one_period_per_sync_write_and_matches_the_plant() -> None:
    w = world()
    bus = bus_for(w, period=0.02)
    before = bus.read_raw(1, "present_position"), bus.read_bytes(100, 36, 4)
    for _ in range(3):  # reads and writes do not move time
        bus.read_bytes(11, 36, 4)
    assert (
        w.t == 0.0 and (bus.read_raw(1, "present_position"), bus.read_bytes(100, 36, 4)) == before
    )
    for k in range(1, 26):
        bus.sync_write("moving_speed", {1: 0, 2: 0, 11: 0, 12: 0}, raw=True)
        assert w.t == pytest.approx(0.02 * k, abs=1e-12)
    ref = PlanarPlant(ROBOT, friction=False)
    ref.reset([math.pi / 2 + 0.08, 0.0, 0.0])
    ref.step([0.0, 0.0], 0.5)  # torque off all along: the gymnast falls freely
    np.testing.assert_allclose(w.plant.q, ref.q, rtol=0, atol=1e-12)
    assert w.plant.q[0] - (math.pi / 2 + 0.08) > 0.05  # and it did fall towards +q1


def test_realtime_world_is_held_until_the_first_sync_write() -> None:
    w = world()
    bus = bus_for(w, clock="wall")
    p0 = bus.read_bytes(100, 36, 4)
    time.sleep(0.15)
    assert bus.read_bytes(100, 36, 4) == p0 and w.t == 0.0  # held: a person holds it up
    t0 = time.monotonic()  # before the SYNC WRITE: the world's clock starts inside that call
    bus.sync_write("moving_speed", {1: 0}, raw=True)  # let go
    time.sleep(0.15)
    bus.read_bytes(100, 36, 4)
    elapsed = time.monotonic() - t0
    # the physics kept up with the wall clock: it ran at least the sleep, at most the span
    # from before the release to after the last read (to one plant step either way)
    assert 0.15 - w.h <= w.t <= elapsed + w.h
    ref = PlanarPlant(ROBOT, friction=False)
    ref.reset([math.pi / 2 + 0.08, 0.0, 0.0])
    ref.step([0.0, 0.0], round(w.t / ref.h) * ref.h)
    np.testing.assert_allclose(w.plant.q, ref.q, rtol=0, atol=1e-12)


def test_bad_world_input_is_refused() -> None:
    with pytest.raises(InputError, match="must all differ"):
        GymnastWorld(PlanarPlant(ROBOT), [(1, 2), (2, 12)], float, q0=[1.6, 0, 0], rate_step=0.17)
    with pytest.raises(InputError, match=r"\+1 or -1"):
        world(directions={1: 2})
    w = world()
    with pytest.raises(InputError, match="lockstep period"):
        PhysicsEndpoint(VirtualBus(w.devices()), w, 0.0)
