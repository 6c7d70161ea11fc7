"""The virtual AX-12 obeys the manual: checked through our client on the in-memory bus."""

from __future__ import annotations

import math

import pytest

from bioloid import units
from bioloid.bus import Bus, DynamixelEndpoint, VirtualAX12, VirtualBus
from bioloid.errors import BusTimeoutError, ServoError
from bioloid.protocol import ErrorBit, InstructionPacket, StatusPacket
from bioloid.servo.interface import ServoCommand
from bioloid.servo.simple import SimpleServo

#: times real I/O or the wall clock: `make test` runs it alone, after the parallel pass
pytestmark = pytest.mark.serial


def servo(vbus: VirtualBus, ident: int) -> VirtualAX12:
    dev = vbus.device(ident)
    assert isinstance(dev, VirtualAX12)
    return dev


def raw_answer(vbus: VirtualBus, pkt: InstructionPacket) -> list[StatusPacket]:
    return [StatusPacket.decode(r.data) for r in vbus.handle(pkt)]


def servo_error(fn: object, *args: object) -> int:
    with pytest.raises(ServoError) as ei:
        fn(*args)  # type: ignore[operator]
    return ei.value.error


def test_ping_model_and_firmware(bus: Bus) -> None:
    assert bus.ping(1) == 0
    assert bus.read_raw(1, "model_number") == 12
    assert [s.id for s in bus.scan(range(20))] == [1, 2, 11, 12]


def test_status_return_levels(bus: Bus, vbus: VirtualBus) -> None:
    bus.write_raw(1, "status_return_level", 1)  # this write is still answered
    assert bus.read_raw(1, "status_return_level") == 1  # READ answers at level 1
    with pytest.raises(BusTimeoutError):
        bus.write_raw(1, "led", 1)  # a WRITE is not
    assert servo(vbus, 1).get("led") == 1  # but obeyed
    bus.send(InstructionPacket.write(1, 16, b"\x00"))
    with pytest.raises(BusTimeoutError):
        bus.read_raw(1, "led")
    assert bus.ping(1) == 0  # PING always answers


def test_broadcast_gets_no_answer_except_ping(vbus: VirtualBus) -> None:
    assert raw_answer(vbus, InstructionPacket.write(0xFE, 25, b"\x01")) == []
    assert all(servo(vbus, i).get("led") == 1 for i in (1, 2, 11, 12))
    assert [s.id for s in raw_answer(vbus, InstructionPacket.ping(0xFE))] == [1, 2, 11, 12]


def test_return_delay_is_two_us_a_unit(vbus: VirtualBus) -> None:
    (r,) = vbus.handle(InstructionPacket.ping(1))
    assert r.delay == pytest.approx(500e-6)
    vbus.handle(InstructionPacket.write(1, 5, b"\x0a"))
    (r,) = vbus.handle(InstructionPacket.ping(1))
    assert r.delay == pytest.approx(20e-6)


def test_reg_write_then_action(bus: Bus, vbus: VirtualBus) -> None:
    bus.reg_write(1, "goal_position", 700, raw=True)
    bus.reg_write(2, "goal_position", 300, raw=True)
    assert bus.read_raw(1, "registered") == 1
    assert bus.read_raw(1, "goal_position") == 512  # not yet
    bus.action()
    assert (bus.read_raw(1, "goal_position"), bus.read_raw(2, "goal_position")) == (700, 300)
    assert bus.read_raw(1, "registered") == 0
    # ACTION with nothing registered is an instruction error
    assert servo_error(bus.action, 1) & ErrorBit.INSTRUCTION


def test_reset_restores_factory_values_and_id_1(bus: Bus, vbus: VirtualBus) -> None:
    bus.write_raw(11, "return_delay_time", 0)
    bus.write_raw(11, "cw_angle_limit", 100)
    bus.reset(11)
    s = vbus.devices[2]
    assert isinstance(s, VirtualAX12)
    assert s.id == 1
    assert s.get("return_delay_time") == 250 and s.get("cw_angle_limit") == 0


def test_range_errors(bus: Bus) -> None:
    assert servo_error(bus.write_bytes, 1, 30, (1024).to_bytes(2, "little")) == ErrorBit.RANGE
    assert servo_error(bus.write_bytes, 1, 36, b"\x00\x00") == ErrorBit.RANGE  # read-only
    assert servo_error(bus.write_bytes, 1, 10, b"\x00") == ErrorBit.RANGE  # reserved
    assert servo_error(bus.write_bytes, 1, 49, b"\x00\x00") == ErrorBit.RANGE  # past the table
    assert servo_error(bus.write_bytes, 1, 16, b"\x03") == ErrorBit.RANGE  # level 0..2
    assert servo_error(bus.read_bytes, 1, 48, 4) == ErrorBit.RANGE


def test_angle_limits_and_wheel_mode(bus: Bus, vbus: VirtualBus) -> None:
    bus.write_raw(1, "cw_angle_limit", 200)
    bus.write_raw(1, "ccw_angle_limit", 800)
    assert servo_error(bus.write_raw, 1, "goal_position", 900) == ErrorBit.ANGLE_LIMIT
    assert bus.read_raw(1, "goal_position") == 512  # not applied
    # joint mode: Moving Speed 0..1023 only
    assert servo_error(bus.write_raw, 1, "moving_speed", 1500) == ErrorBit.RANGE
    bus.write_raw(1, "cw_angle_limit", 0)
    bus.write_raw(1, "ccw_angle_limit", 0)  # wheel mode
    s = servo(vbus, 1)
    assert s.wheel_mode
    bus.write_raw(1, "torque_enable", 1)
    bus.write_raw(1, "moving_speed", 0x400 | 512)  # half output, CW
    cmd = s.command()
    assert cmd.wheel_mode and cmd.moving_speed == pytest.approx(-512 / 1023)
    p0 = s.model.state.position
    vbus.advance(0.1)
    assert s.model.state.position < p0  # CW = decreasing angle


def test_lock_allows_only_addresses_24_to_35(bus: Bus) -> None:
    bus.write_raw(1, "lock", 1)
    assert servo_error(bus.write_raw, 1, "return_delay_time", 0) == ErrorBit.RANGE
    assert servo_error(bus.write_raw, 1, "punch", 40) == ErrorBit.RANGE
    assert servo_error(bus.write_raw, 1, "lock", 0) == ErrorBit.RANGE
    bus.write_raw(1, "goal_position", 600)  # 24..35 still writable
    assert bus.read_raw(1, "goal_position") == 600


def test_overheating_sets_bit_alarm_led_and_shutdown(bus: Bus, vbus: VirtualBus) -> None:
    s = servo(vbus, 1)
    bus.write_raw(1, "torque_enable", 1)
    bus.write_raw(1, "temperature_limit", 20)  # below the model's 30 °C
    vbus.advance(0.01)
    assert bus.ping(1) & ErrorBit.OVERHEATING
    assert s.alarm_led  # 36 includes overheating
    st = bus.transact(InstructionPacket.read(1, 34, 2), 2, check=False)
    assert st.params == b"\x00\x00"  # e-manual: shutdown sets Torque Limit to 0
    with pytest.raises(ServoError) as ei:
        bus.read_raw(1, "present_temperature")
    assert ei.value.error == ErrorBit.OVERHEATING and "OVERHEATING" in str(ei.value)


def test_input_voltage_bit_not_in_default_masks(vbus: VirtualBus) -> None:
    s = VirtualAX12(5, SimpleServo(), supply_voltage=5.5)  # below Min Voltage Limit 6.0 V
    vbus.add(s)
    (st,) = raw_answer(vbus, InstructionPacket.ping(5))
    assert st.error == ErrorBit.INPUT_VOLTAGE
    assert not s.alarm_led and s.get("torque_limit") == 1023


def test_checksum_errors_reply_or_drop() -> None:
    reply = VirtualBus([VirtualAX12(1, SimpleServo())], clock="lockstep")
    drop = VirtualBus([VirtualAX12(1, SimpleServo(), bad_packets="drop")], clock="lockstep")
    bad = bytearray(InstructionPacket.ping(1).encode())
    bad[-1] ^= 0x01
    (r,) = DynamixelEndpoint(reply).feed(bytes(bad))
    assert StatusPacket.decode(r.data).error == ErrorBit.CHECKSUM
    assert DynamixelEndpoint(drop).feed(bytes(bad)) == []


def test_unknown_instruction_and_bad_lengths(vbus: VirtualBus) -> None:
    (st,) = raw_answer(vbus, InstructionPacket(1, 0x92, b"\x00"))  # BULK_READ: MX only
    assert st.error == ErrorBit.INSTRUCTION
    (st,) = raw_answer(vbus, InstructionPacket(1, 0x02, b"\x24"))  # READ with one parameter
    assert st.error == ErrorBit.INSTRUCTION


def test_sync_write_moves_several_servos(bus: Bus, vbus: VirtualBus) -> None:
    bus.sync_write("torque_enable", {1: 1, 2: 1, 11: 1}, raw=True)
    bus.sync_write("goal_position", {1: 0.5, 2: -0.5, 11: 0.25})
    vbus.advance(2.0)
    for i, goal in ((1, 0.5), (2, -0.5), (11, 0.25)):
        assert bus.read(i, "present_position") == pytest.approx(goal, abs=2 * units.RAD_PER_TICK)
    assert bus.read(12, "present_position") == 0.0  # not addressed


def test_motion_is_first_order_with_the_model_time_constant(vbus: VirtualBus) -> None:
    s = servo(vbus, 1)
    tau = 0.05
    s.model = SimpleServo(tau=tau, no_load_speed=1e3)  # no speed limit: pure exponential
    vbus.handle(InstructionPacket.write(1, 24, b"\x01"))
    vbus.handle(InstructionPacket.write(1, 30, (812).to_bytes(2, "little")))
    vbus.advance(tau)
    step = 300 * units.RAD_PER_TICK
    assert s.model.state.position == pytest.approx(step * (1 - math.exp(-1)), rel=1e-6)
    assert abs(s.get("present_position") - (512 + 300 * (1 - math.exp(-1)))) <= 0.5
    assert s.get("moving") == 1


def test_moving_speed_limits_the_slew(vbus: VirtualBus) -> None:
    s = servo(vbus, 1)
    vbus.handle(InstructionPacket.write(1, 24, b"\x01"))
    vbus.handle(InstructionPacket.write(1, 32, (100).to_bytes(2, "little")))  # 100 units
    vbus.handle(InstructionPacket.write(1, 30, (1000).to_bytes(2, "little")))
    vbus.advance(0.5)
    assert s.model.state.position == pytest.approx(0.5 * 100 * units.RADS_PER_SPEED_UNIT, rel=1e-9)
    speed = units.speed_to_rads(s.get("present_speed"))
    assert speed == pytest.approx(100 * units.RADS_PER_SPEED_UNIT, abs=units.RADS_PER_SPEED_UNIT)


def test_compliance_margin_is_a_dead_zone() -> None:
    m = SimpleServo()
    cmd = ServoCommand(torque_enabled=True, goal_position=0.01, ccw_margin=0.02, cw_margin=0.02)
    assert m.step(0.1, cmd).position == 0.0
    cmd = ServoCommand(torque_enabled=True, goal_position=0.05, ccw_margin=0.02)
    assert m.step(0.1, cmd).position > 0.0


def test_power_on_keeps_the_shaft_where_it_is() -> None:
    s = VirtualAX12(3, SimpleServo(), position=0.3)
    assert (
        s.get("goal_position") == s.get("present_position") == round(0.3 / units.RAD_PER_TICK) + 512
    )
    assert s.get("torque_limit") == s.get("max_torque")


def test_wall_clock_brings_a_servo_up_to_date() -> None:
    vb = VirtualBus([VirtualAX12(1, SimpleServo())], clock="wall")
    vb.handle(InstructionPacket.write(1, 24, b"\x01"))
    vb.handle(InstructionPacket.write(1, 30, (612).to_bytes(2, "little")))
    t0 = vb.time
    import time

    time.sleep(0.3)
    (r,) = vb.handle(InstructionPacket.read(1, 36, 2))
    assert vb.time - t0 >= 0.3
    assert int.from_bytes(StatusPacket.decode(r.data).params, "little") > 600
