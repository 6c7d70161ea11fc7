"""Dynamixel Protocol 1.0 as bytes: packets, a streaming parser, the AX-12 control table."""

from __future__ import annotations

from bioloid.protocol.errors import ErrorBit, describe_error
from bioloid.protocol.packet import (
    BROADCAST_ID,
    MAX_ID,
    Instruction,
    InstructionPacket,
    StatusPacket,
    checksum,
)
from bioloid.protocol.parser import Frame, PacketParser
from bioloid.protocol.table import REGISTERS, Access, Area, Register, register

__all__ = [
    "BROADCAST_ID",
    "MAX_ID",
    "REGISTERS",
    "Access",
    "Area",
    "ErrorBit",
    "Frame",
    "Instruction",
    "InstructionPacket",
    "PacketParser",
    "Register",
    "StatusPacket",
    "checksum",
    "describe_error",
    "register",
]
