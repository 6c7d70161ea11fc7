"""Idle time costs nothing: the bus clock kept by ticks, settled servos skipped in closed
form, and a bounded catch-up after the clock jumps (the wall clock is replaced here, so
25 minutes pass in no time)."""

from __future__ import annotations

import math
from collections.abc import Iterator

import pytest

import bioloid.bus.virtual as virtual
from bioloid.bus import Bus, DynamixelEndpoint, MemoryTransport, VirtualAX12, VirtualBus
from bioloid.servo.ax12 import AX12Model
from bioloid.servo.interface import ServoCommand, ServoState
from bioloid.servo.simple import SimpleServo


class Clock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> Iterator[Clock]:
    c = Clock()
    monkeypatch.setattr(virtual, "wall_time", c)
    yield c


def _counting(cls: type) -> type:
    class Counting(cls):  # type: ignore[misc, valid-type]
        steps = 0

        def step(
            self, dt: float, command: ServoCommand, external_torque: float = 0.0
        ) -> ServoState:
            type(self).steps += 1
            return super().step(dt, command, external_torque)  # type: ignore[no-any-return]

    return Counting


def _bus(model: object, clock: str = "wall") -> tuple[VirtualBus, Bus]:
    vb = VirtualBus([VirtualAX12(1, model)], clock=clock)  # type: ignore[arg-type]
    return vb, Bus(MemoryTransport(DynamixelEndpoint(vb)), retries=0)


def _registers(bus: Bus) -> bytes:
    return bus.read_bytes(1, 36, 11)  # position, speed, load, voltage, temperature, ..., moving


@pytest.mark.parametrize("cls", [SimpleServo, AX12Model])
def test_a_settled_servo_costs_one_check_after_25_minutes_idle(clock: Clock, cls: type) -> None:
    model_cls = _counting(cls)
    vb, bus = _bus(model_cls())
    bus.write_raw(1, "torque_enable", 1)
    bus.write_raw(1, "goal_position", 700)
    for _ in range(200):  # 20 s of the server's 0.1 s ticks: the servo reaches its goal
        clock.t += 0.1
        vb.sync()
    settled = _registers(bus)
    position = int.from_bytes(settled[:2], "little")
    assert abs(position - 700) <= 1 and settled[10] == 0  # at its goal, not moving
    before = model_cls.steps
    clock.t += 25 * 60.0
    assert _registers(bus) == settled  # what 25 more minutes at rest give: nothing changes
    assert model_cls.steps - before == 1  # one trial step told the servo had settled


@pytest.mark.parametrize("cls", [SimpleServo, AX12Model])
def test_a_clock_jump_is_integrated_for_max_catch_up_at_most(clock: Clock, cls: type) -> None:
    model_cls = _counting(cls)
    vb, bus = _bus(model_cls())
    ref_vb, ref = _bus(cls(), clock="lockstep")
    for b in (bus, ref):
        b.write_raw(1, "torque_enable", 1)
        b.write_raw(1, "goal_position", 1000)  # far: still moving after the catch-up
    before = model_cls.steps
    clock.t += 25 * 60.0  # the process did not run for 25 minutes
    got = _registers(bus)
    n = math.ceil(virtual.MAX_CATCH_UP / 0.005)
    assert model_cls.steps - before <= n + n // virtual.SETTLE_CHECK + 1
    ref_vb.advance(virtual.MAX_CATCH_UP)
    assert got == _registers(ref)  # exactly the first MAX_CATCH_UP seconds of the motion
    assert got[10] == 1  # and it goes on from there
    vb.max_catch_up = 30.0
    clock.t += 25 * 60.0
    assert abs(bus.read_raw(1, "present_position") - 1000) <= 1


@pytest.mark.parametrize("cls", [SimpleServo, AX12Model])
def test_ticks_integrate_as_one_span(clock: Clock, cls: type) -> None:
    vb, bus = _bus(cls())
    ref_vb, ref = _bus(cls(), clock="lockstep")
    for b in (bus, ref):
        b.write_raw(1, "torque_enable", 1)
        b.write_raw(1, "goal_position", 300)
    for _ in range(3):
        clock.t += 0.1
        vb.sync()
    ref_vb.advance(0.3)
    assert _registers(bus) == _registers(ref)


def test_a_lockstep_advance_is_not_capped() -> None:
    vb, bus = _bus(SimpleServo(), clock="lockstep")
    bus.write_raw(1, "torque_enable", 1)
    bus.write_raw(1, "moving_speed", 10)  # 0.116 rad/s: 400 ticks take about 18 s
    bus.write_raw(1, "goal_position", 912)
    vb.advance(30.0)
    assert abs(bus.read_raw(1, "present_position") - 912) <= 1
