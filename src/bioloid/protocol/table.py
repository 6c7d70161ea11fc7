"""The AX-12 / AX-12A control table as data, one line a register.

Sources: the ROBOTIS e-manual page of the AX-12A (current), the AX-12 User's Manual of
2006-06-14, the DynamixelSDK. Where they differ we follow the **e-manual** (the servo sold
today) and record the 2006 value in ``note``: Temperature Limit 70 °C (2006: 85), Max
Voltage Limit 140 (2006: 190), Alarm LED and Shutdown 36 (2006: 4), compliance margin 1
(both manuals), punch 32 (range 0-1023, e-manual). Reserved addresses (10, 19-23, 45) are
not registers: reading them gives 0, writing them is a range error.

Converters turn raw register values into SI and back; they live in :mod:`bioloid.units`.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass

from bioloid import units
from bioloid.errors import InputError


class Access(enum.Enum):
    """Read-only or read-write."""

    R = "R"
    RW = "RW"


class Area(enum.Enum):
    """EEPROM keeps its value over power-off; RAM is reset at power-on."""

    EEPROM = "EEPROM"
    RAM = "RAM"


@dataclass(frozen=True)
class Converter:
    """A unit converter: ``to_si(raw)`` and ``from_si(value)``, with the SI unit's name."""

    name: str
    unit: str
    to_si: Callable[[int], float]
    from_si: Callable[[float], int]


def _identity_to(raw: int) -> float:
    return float(raw)


def _identity_from(value: float) -> int:
    if not math.isfinite(value) or value != round(value):
        raise InputError(f"value must be an integer, got {value!r}")
    return int(value)


def _speed_limit_to(raw: int) -> float:
    return (raw & units.MAGNITUDE_MASK) * units.RADS_PER_SPEED_UNIT


def _speed_limit_from(value: float) -> int:
    if not math.isfinite(value) or value < 0:
        raise InputError(f"moving speed must be a non-negative rad/s, got {value!r}")
    raw = round(value / units.RADS_PER_SPEED_UNIT)
    if raw > units.MAGNITUDE_MASK:
        raise InputError(
            f"moving speed {value:.3f} rad/s is above the AX-12 maximum "
            f"{units.MAGNITUDE_MASK * units.RADS_PER_SPEED_UNIT:.3f} rad/s"
        )
    return int(raw)


def _fraction_to(raw: int) -> float:
    return raw / units.MAGNITUDE_MASK


def _fraction_from(value: float) -> int:
    if not math.isfinite(value) or not 0.0 <= value <= 1.0:
        raise InputError(f"torque fraction must be in [0, 1], got {value!r}")
    return round(value * units.MAGNITUDE_MASK)


def _margin_to(raw: int) -> float:
    return raw * units.RAD_PER_TICK


def _margin_from(value: float) -> int:
    if not math.isfinite(value) or value < 0:
        raise InputError(f"compliance margin must be a non-negative angle (rad), got {value!r}")
    return round(value / units.RAD_PER_TICK)


def _delay_to(raw: int) -> float:
    return units.return_delay_s(raw)


def _delay_from(value: float) -> int:
    return units.return_delay_raw(value)


def _volt_from(value: float) -> int:
    if not math.isfinite(value):
        raise InputError(f"voltage must be finite, got {value!r}")
    return units.volts_to_raw(value)


RAW = Converter("raw", "", _identity_to, _identity_from)
POSITION = Converter("position", "rad", units.ticks_to_rad, units.rad_to_ticks)
SPEED_LIMIT = Converter("speed_limit", "rad/s", _speed_limit_to, _speed_limit_from)
SPEED = Converter("speed", "rad/s", units.speed_to_rads, units.rads_to_speed)
LOAD = Converter("load", "fraction", units.load_to_fraction, units.fraction_to_load)
TORQUE = Converter("torque", "fraction", _fraction_to, _fraction_from)
VOLTAGE = Converter("voltage", "V", units.raw_to_volts, _volt_from)
TEMPERATURE = Converter("temperature", "degC", _identity_to, _identity_from)
DELAY = Converter("delay", "s", _delay_to, _delay_from)
BAUD = Converter("baud", "bit/s", units.baud_from_register, units.baud_to_register)
MARGIN = Converter("margin", "rad", _margin_to, _margin_from)


@dataclass(frozen=True)
class Register:
    """One control-table entry.

    Attributes
    ----------
    name
        snake_case name (``goal_position``); :func:`register` also accepts the manual's
        spelling (``"Goal Position"``).
    address, size
        First byte and number of bytes (1 or 2, little-endian).
    access
        :class:`Access`.
    default
        Factory value (``None`` where the servo measures or copies it).
    min, max
        Valid raw range for a write.
    area
        :class:`Area`.
    converter
        Raw ↔ SI.
    note
        Where the sources differ, what the other one says.
    """

    name: str
    address: int
    size: int
    access: Access
    default: int | None
    min: int
    max: int
    area: Area
    converter: Converter = RAW
    note: str = ""

    @property
    def title(self) -> str:
        """The manual's spelling, e.g. ``"Goal Position"``."""
        return " ".join(
            w.upper() if w in {"id", "led", "cw", "ccw"} else w.capitalize()
            for w in self.name.split("_")
        )

    @property
    def writable(self) -> bool:
        """True for read-write registers."""
        return self.access is Access.RW

    def check(self, raw: int) -> int:
        """Return ``raw`` if it is a valid value for this register, else raise InputError."""
        if not isinstance(raw, int) or isinstance(raw, bool) or not self.min <= raw <= self.max:
            raise InputError(
                f"{self.name} must be an integer in {self.min}..{self.max}, got {raw!r}"
            )
        return raw


_E, _R = Area.EEPROM, Area.RAM
_RO, _RW = Access.R, Access.RW

REGISTERS: tuple[Register, ...] = (
    Register("model_number", 0, 2, _RO, 12, 0, 0xFFFF, _E),
    Register(
        "firmware_version",
        2,
        1,
        _RO,
        24,
        0,
        255,
        _E,
        note="firmware of the virtual servo; real units vary",
    ),
    Register("id", 3, 1, _RW, 1, 0, 253, _E),
    Register("baud_rate", 4, 1, _RW, 1, 0, 254, _E, BAUD),
    Register("return_delay_time", 5, 1, _RW, 250, 0, 254, _E, DELAY),
    Register("cw_angle_limit", 6, 2, _RW, 0, 0, 1023, _E, POSITION),
    Register("ccw_angle_limit", 8, 2, _RW, 1023, 0, 1023, _E, POSITION),
    Register("temperature_limit", 11, 1, _RW, 70, 0, 150, _E, TEMPERATURE, note="2006 manual: 85"),
    Register("min_voltage_limit", 12, 1, _RW, 60, 50, 250, _E, VOLTAGE),
    Register("max_voltage_limit", 13, 1, _RW, 140, 50, 250, _E, VOLTAGE, note="2006 manual: 190"),
    Register("max_torque", 14, 2, _RW, 1023, 0, 1023, _E, TORQUE),
    Register("status_return_level", 16, 1, _RW, 2, 0, 2, _E),
    Register("alarm_led", 17, 1, _RW, 36, 0, 127, _E, note="2006 manual: 4"),
    Register("shutdown", 18, 1, _RW, 36, 0, 127, _E, note="2006 manual: 4"),
    Register("torque_enable", 24, 1, _RW, 0, 0, 1, _R),
    Register("led", 25, 1, _RW, 0, 0, 1, _R),
    Register("cw_compliance_margin", 26, 1, _RW, 1, 0, 255, _R, MARGIN, note="2006 manual: 0"),
    Register("ccw_compliance_margin", 27, 1, _RW, 1, 0, 255, _R, MARGIN, note="2006 manual: 0"),
    Register("cw_compliance_slope", 28, 1, _RW, 32, 0, 254, _R),
    Register("ccw_compliance_slope", 29, 1, _RW, 32, 0, 254, _R),
    Register("goal_position", 30, 2, _RW, None, 0, 1023, _R, POSITION),
    Register(
        "moving_speed",
        32,
        2,
        _RW,
        0,
        0,
        2047,
        _R,
        SPEED_LIMIT,
        note="joint mode: 0-1023, 0 = maximum; wheel mode: 0-2047, bit 10 = CW",
    ),
    Register(
        "torque_limit",
        34,
        2,
        _RW,
        None,
        0,
        1023,
        _R,
        TORQUE,
        note="copied from max_torque at power-on",
    ),
    Register("present_position", 36, 2, _RO, None, 0, 1023, _R, POSITION),
    Register("present_speed", 38, 2, _RO, None, 0, 2047, _R, SPEED),
    Register("present_load", 40, 2, _RO, None, 0, 2047, _R, LOAD),
    Register("present_voltage", 42, 1, _RO, None, 0, 255, _R, VOLTAGE),
    Register("present_temperature", 43, 1, _RO, None, 0, 255, _R, TEMPERATURE),
    Register("registered", 44, 1, _RO, 0, 0, 1, _R),
    Register("moving", 46, 1, _RO, 0, 0, 1, _R),
    Register("lock", 47, 1, _RW, 0, 0, 1, _R),
    Register("punch", 48, 2, _RW, 32, 0, 1023, _R, TORQUE),
)
"""Every AX-12 register, by address."""

TABLE_SIZE = 50
"""Bytes of the control table (addresses 0-49)."""
EEPROM_SIZE = 24
"""EEPROM occupies addresses 0-23."""
LOCK_WRITABLE = range(24, 36)
"""With Lock = 1 only these addresses may be written."""

_BY_NAME = {r.name: r for r in REGISTERS}
_BY_ADDRESS = {r.address: r for r in REGISTERS}
_COVER: dict[int, Register] = {r.address + k: r for r in REGISTERS for k in range(r.size)}


def _normalise(name: str) -> str:
    return "_".join(name.strip().lower().replace("-", " ").replace("_", " ").split())


def register(key: str | int) -> Register:
    """Look a register up by name (``goal_position``, ``"Goal Position"``) or start address.

    Raises
    ------
    InputError
        Unknown name or an address that does not start a register.
    """
    if isinstance(key, int) and not isinstance(key, bool):
        try:
            return _BY_ADDRESS[key]
        except KeyError:
            raise InputError(
                f"address {key} does not start an AX-12 register "
                f"(valid: {', '.join(str(a) for a in sorted(_BY_ADDRESS))})"
            ) from None
    text = str(key)
    if text.strip().isdigit():
        return register(int(text))
    try:
        return _BY_NAME[_normalise(text)]
    except KeyError:
        raise InputError(
            f"unknown AX-12 register {text!r} (expected one of: {', '.join(_BY_NAME)})"
        ) from None


def register_at(address: int) -> Register | None:
    """The register covering byte ``address`` (None for reserved bytes)."""
    return _COVER.get(address)


def default_image() -> bytearray:
    """The factory control table (50 bytes; present values 0, torque limit = max torque)."""
    img = bytearray(TABLE_SIZE)
    for r in REGISTERS:
        value = r.default
        if r.name == "torque_limit":
            value = _BY_NAME["max_torque"].default
        if value is None:
            continue
        img[r.address : r.address + r.size] = value.to_bytes(r.size, "little")
    return img
