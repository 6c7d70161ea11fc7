"""The only place where raw AX-12 units meet SI units.

Everything inside bioloid is SI (rad, rad/s, N·m, V, °C); raw servo ticks exist only at the
protocol edge, and are converted here.

Conventions (ROBOTIS e-manual, AX-12A; pypot and dynamixel-workbench agree):

* position: 0-1023 ticks over 300°, 512 ticks is the centre (0 rad); 300/1023 ° a tick
  (≈ 0.2933°, the thesis's 0.293°).
* speed: ≈ 0.111 rpm a unit, 0-1023 magnitude with bit 10 as direction (1 = CW = negative).
* load: 0-1023 magnitude (≈ 0.1 % of the maximum torque a unit), bit 10 direction.
* voltage: 0.1 V a unit; temperature: 1 °C a unit.

Sign convention: counter-clockwise (increasing ticks) is positive.

:data:`FloatArray`, the array type of those SI values, is defined here once for the package.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from bioloid.errors import InputError

FloatArray = NDArray[np.float64]
"""A NumPy array of float64 (the SI values the package computes with)."""

POSITION_RANGE_DEG = 300.0
POSITION_MAX_TICK = 1023
POSITION_CENTER_TICK = 512
RAD_PER_TICK = math.radians(POSITION_RANGE_DEG) / POSITION_MAX_TICK
"""One position tick in radians (≈ 5.12e-3 rad, 0.2933°)."""

RPM_PER_SPEED_UNIT = 0.111
RADS_PER_SPEED_UNIT = RPM_PER_SPEED_UNIT * 2.0 * math.pi / 60.0
"""One speed unit in rad/s (≈ 0.01162 rad/s)."""

DIRECTION_BIT = 0x400
MAGNITUDE_MASK = 0x3FF
VOLT_PER_UNIT = 0.1
LOAD_FRACTION_PER_UNIT = 1.0 / 1023.0


def _check_int(name: str, value: int, lo: int, hi: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
        raise InputError(f"{name} must be an integer in {lo}..{hi}, got {value!r}")
    return value


def ticks_to_rad(ticks: int) -> float:
    """Convert a position in ticks (0-1023) to radians about the centre (512 = 0 rad)."""
    _check_int("position ticks", ticks, 0, POSITION_MAX_TICK)
    return (ticks - POSITION_CENTER_TICK) * RAD_PER_TICK


def rad_to_ticks(angle: float) -> int:
    """Convert an angle about the centre in radians to the nearest position tick (0-1023).

    Raises
    ------
    InputError
        If the angle lies outside the servo's ±150° range (by more than half a tick).
    """
    if not math.isfinite(angle):
        raise InputError(f"angle must be finite, got {angle!r}")
    ticks = round(angle / RAD_PER_TICK) + POSITION_CENTER_TICK
    if not 0 <= ticks <= POSITION_MAX_TICK:
        raise InputError(
            f"angle {angle:.4f} rad is outside the AX-12 range "
            f"[{ticks_to_rad(0):.4f}, {ticks_to_rad(POSITION_MAX_TICK):.4f}] rad"
        )
    return int(ticks)


def decode_signed(raw: int) -> int:
    """Decode a 11-bit sign-magnitude value (bit 10 = direction, 1 = CW = negative)."""
    _check_int("raw value", raw, 0, 0x7FF)
    mag = raw & MAGNITUDE_MASK
    return -mag if raw & DIRECTION_BIT else mag


def encode_signed(value: int) -> int:
    """Encode a signed magnitude (-1023..1023) as 11-bit sign-magnitude (bit 10 = negative)."""
    _check_int("signed value", value, -MAGNITUDE_MASK, MAGNITUDE_MASK)
    return (-value) | DIRECTION_BIT if value < 0 else value


def speed_to_rads(raw: int) -> float:
    """Convert a Present Speed register value (sign-magnitude) to rad/s."""
    return decode_signed(raw) * RADS_PER_SPEED_UNIT


def rads_to_speed(omega: float) -> int:
    """Convert rad/s to a sign-magnitude speed value, saturating at 1023 units."""
    if not math.isfinite(omega):
        raise InputError(f"angular speed must be finite, got {omega!r}")
    units = max(-MAGNITUDE_MASK, min(MAGNITUDE_MASK, round(omega / RADS_PER_SPEED_UNIT)))
    return encode_signed(int(units))


def load_to_fraction(raw: int) -> float:
    """Convert a Present Load value (sign-magnitude) to a signed fraction of maximum torque."""
    return decode_signed(raw) * LOAD_FRACTION_PER_UNIT


def fraction_to_load(fraction: float) -> int:
    """Convert a signed fraction of maximum torque (-1..1) to a sign-magnitude load value."""
    if not math.isfinite(fraction) or abs(fraction) > 1.0:
        raise InputError(f"load fraction must be in [-1, 1], got {fraction!r}")
    return encode_signed(round(fraction / LOAD_FRACTION_PER_UNIT))


def volts_to_raw(volts: float) -> int:
    """Convert volts to the 0.1 V register unit (0-255)."""
    raw = round(volts / VOLT_PER_UNIT)
    return _check_int("voltage (0.1 V units)", raw, 0, 255)


def raw_to_volts(raw: int) -> float:
    """Convert a 0.1 V register value to volts."""
    return _check_int("voltage register", raw, 0, 255) * VOLT_PER_UNIT


def baud_from_register(value: int) -> float:
    """Bits per second for a Baud Rate register value: 2,000,000 / (value + 1)."""
    _check_int("baud register", value, 0, 254)
    return 2_000_000.0 / (value + 1)


RETURN_DELAY_S_PER_UNIT = 2e-6
"""Return Delay Time (5): 2 µs a unit."""


def return_delay_s(raw: int) -> float:
    """Return Delay Time register value (0-254) in seconds (2 µs a unit)."""
    return _check_int("return delay register", raw, 0, 254) * RETURN_DELAY_S_PER_UNIT


def return_delay_raw(seconds: float) -> int:
    """Seconds to the nearest Return Delay Time register value (0-254)."""
    if not math.isfinite(seconds):
        raise InputError(f"return delay must be finite, got {seconds!r}")
    return _check_int("return delay (2 µs units)", round(seconds / RETURN_DELAY_S_PER_UNIT), 0, 254)


def baud_to_register(bps: float) -> int:
    """The Baud Rate register value (0-254) nearest to ``bps`` (2,000,000 / (value + 1)).

    Raises
    ------
    InputError
        If the nearest register value is more than 3 % off ``bps`` (the UART's tolerance).
    """
    if not math.isfinite(bps) or bps <= 0:
        raise InputError(f"baud rate must be a positive number, got {bps!r}")
    value = min(254, max(0, round(2_000_000.0 / bps - 1)))
    actual = baud_from_register(value)
    if abs(actual - bps) / bps > 0.03:
        raise InputError(
            f"baud rate {bps:g} cannot be set on an AX-12 (nearest is {actual:g} bit/s)"
        )
    return value


def line_time_s(n_bytes: int, baud: float, bits_per_byte: int = 10) -> float:
    """Seconds that ``n_bytes`` take on a UART line at ``baud`` (8N1: 10 bits a byte)."""
    if baud <= 0:
        raise InputError(f"baud rate must be positive, got {baud!r}")
    return n_bytes * bits_per_byte / baud
