"""Status-packet error bits of Dynamixel Protocol 1.0 (thesis Table 2.1)."""

from __future__ import annotations

import enum

from bioloid.errors import ERROR_BIT_NAMES, describe_error

__all__ = ["ERROR_BIT_NAMES", "ErrorBit", "describe_error"]


class ErrorBit(enum.IntFlag):
    """Bits of the error byte of a status packet."""

    INPUT_VOLTAGE = 0x01
    ANGLE_LIMIT = 0x02
    OVERHEATING = 0x04
    RANGE = 0x08
    CHECKSUM = 0x10
    OVERLOAD = 0x20
    INSTRUCTION = 0x40


assert tuple(b.name for b in ErrorBit) == ERROR_BIT_NAMES  # one table, two spellings
