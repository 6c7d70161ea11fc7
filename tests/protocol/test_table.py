"""The AX-12 control table: layout, lookup, defaults and converters."""

from __future__ import annotations

import math

import pytest

from bioloid import units
from bioloid.errors import InputError
from bioloid.protocol.table import (
    REGISTERS,
    TABLE_SIZE,
    Access,
    Area,
    default_image,
    register,
    register_at,
)

# (address, size, access) as printed in the ROBOTIS AX-12A e-manual's control table
EMANUAL = {
    "model_number": (0, 2, "R"),
    "firmware_version": (2, 1, "R"),
    "id": (3, 1, "RW"),
    "baud_rate": (4, 1, "RW"),
    "return_delay_time": (5, 1, "RW"),
    "cw_angle_limit": (6, 2, "RW"),
    "ccw_angle_limit": (8, 2, "RW"),
    "temperature_limit": (11, 1, "RW"),
    "min_voltage_limit": (12, 1, "RW"),
    "max_voltage_limit": (13, 1, "RW"),
    "max_torque": (14, 2, "RW"),
    "status_return_level": (16, 1, "RW"),
    "alarm_led": (17, 1, "RW"),
    "shutdown": (18, 1, "RW"),
    "torque_enable": (24, 1, "RW"),
    "led": (25, 1, "RW"),
    "cw_compliance_margin": (26, 1, "RW"),
    "ccw_compliance_margin": (27, 1, "RW"),
    "cw_compliance_slope": (28, 1, "RW"),
    "ccw_compliance_slope": (29, 1, "RW"),
    "goal_position": (30, 2, "RW"),
    "moving_speed": (32, 2, "RW"),
    "torque_limit": (34, 2, "RW"),
    "present_position": (36, 2, "R"),
    "present_speed": (38, 2, "R"),
    "present_load": (40, 2, "R"),
    "present_voltage": (42, 1, "R"),
    "present_temperature": (43, 1, "R"),
    "registered": (44, 1, "R"),
    "moving": (46, 1, "R"),
    "lock": (47, 1, "RW"),
    "punch": (48, 2, "RW"),
}


def test_every_register_matches_the_emanual() -> None:
    assert {r.name: (r.address, r.size, r.access.value) for r in REGISTERS} == EMANUAL


def test_registers_do_not_overlap_and_reserved_bytes_are_free() -> None:
    covered = [a for r in REGISTERS for a in range(r.address, r.address + r.size)]
    assert len(covered) == len(set(covered))
    assert sorted(set(range(TABLE_SIZE)) - set(covered)) == [10, 19, 20, 21, 22, 23, 45]
    assert all(register_at(a) is None for a in (10, 19, 45))
    assert register_at(31) is register("goal_position")


def test_eeprom_is_below_24_ram_above() -> None:
    for r in REGISTERS:
        assert (r.area is Area.EEPROM) == (r.address < 24), r.name


@pytest.mark.parametrize(
    "key", ["goal_position", "Goal Position", "GOAL-POSITION", " goal  position ", 30, "30"]
)
def test_lookup_by_name_or_address(key: str | int) -> None:
    assert register(key).address == 30


def test_lookup_errors_name_the_value() -> None:
    with pytest.raises(InputError, match="unknown AX-12 register 'goal_pos'"):
        register("goal_pos")
    with pytest.raises(InputError, match="address 31 does not start"):
        register(31)


def test_factory_image() -> None:
    img = default_image()
    word = lambda a: img[a] | img[a + 1] << 8  # noqa: E731
    assert word(0) == 12 and img[3] == 1 and img[4] == 1 and img[5] == 250
    assert word(8) == 1023 and word(14) == 1023 and word(34) == 1023  # Torque Limit = Max Torque
    assert img[16] == 2 and img[17] == 36 and img[18] == 36 and word(48) == 32
    assert units.baud_from_register(img[4]) == 1_000_000


def test_converters_agree_with_units() -> None:
    pos = register("present_position").converter
    assert pos.to_si(512) == 0.0
    assert math.isclose(pos.to_si(1023), math.radians(150), rel_tol=1e-3)
    assert pos.from_si(pos.to_si(700)) == 700
    sp = register("present_speed").converter
    assert math.isclose(sp.to_si(1023), 1023 * 0.111 * 2 * math.pi / 60)
    assert sp.to_si(0x400 | 100) == -sp.to_si(100)  # bit 10 = CW = negative
    assert register("return_delay_time").converter.to_si(250) == pytest.approx(500e-6)
    assert register("baud_rate").converter.from_si(57600) == 34
    assert register("present_voltage").converter.to_si(96) == pytest.approx(9.6)
    with pytest.raises(InputError, match="above the AX-12 maximum"):
        register("moving_speed").converter.from_si(20.0)


def test_check_names_register_and_range() -> None:
    with pytest.raises(InputError, match=r"goal_position must be an integer in 0..1023, got 2000"):
        register("goal_position").check(2000)
    assert register("lock").access is Access.RW
