"""Status-packet error bits of Dynamixel Protocol 1.0 (thesis Table 2.1)."""

from __future__ import annotations

import enum


class ErrorBit(enum.IntFlag):
    """Bits of the error byte of a status packet."""

    INPUT_VOLTAGE = 0x01
    ANGLE_LIMIT = 0x02
    OVERHEATING = 0x04
    RANGE = 0x08
    CHECKSUM = 0x10
    OVERLOAD = 0x20
    INSTRUCTION = 0x40


def describe_error(error: int) -> str:
    """Return the names of the bits set in ``error``, e.g. ``"RANGE|ANGLE_LIMIT"``.

    Parameters
    ----------
    error
        The raw error byte (0-255).

    Returns
    -------
    str
        ``"none"`` when no bit is set; bit 7 (never set by a servo) is shown as ``0x80``.
    """
    names = [bit.name for bit in ErrorBit if error & bit.value and bit.name]
    if error & 0x80:
        names.append("0x80")
    return "|".join(names) if names else "none"
