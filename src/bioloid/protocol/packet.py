"""Dynamixel Protocol 1.0 packets as immutable values (thesis §2.2.1, Table 2.1).

Instruction packet: ``FF FF ID LEN INST P1..Pn CHK``; status packet: ``FF FF ID LEN ERR
P1..Pn CHK``; ``LEN = n + 2`` and ``CHK = ~(ID + LEN + INST/ERR + ΣP) & 0xFF``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from bioloid.errors import ChecksumError, ProtocolError

HEADER = b"\xff\xff"
BROADCAST_ID = 0xFE
"""Broadcast id: every servo obeys, none answers (except PING)."""
MAX_ID = 0xFD
"""The highest id a servo may have (253)."""
MAX_PARAMS = 253
"""LEN is one byte and counts the parameters plus 2."""


class Instruction(enum.IntEnum):
    """The Protocol 1.0 instructions an AX-12 obeys (BULK_READ 0x92 is MX-only)."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    RESET = 0x06
    SYNC_WRITE = 0x83


def checksum(body: bytes | bytearray) -> int:
    """The Protocol 1.0 checksum of ``ID LEN INST/ERR P1..Pn`` (the bytes after the header).

    Examples
    --------
    >>> hex(checksum(bytes([0x01, 0x05, 0x03, 0x0C, 0x64, 0xAA])))
    '0xdc'
    """
    return (~sum(body)) & 0xFF


def _check_byte(name: str, value: int, hi: int = 0xFF) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= hi:
        raise ProtocolError(f"{name} must be an integer in 0..{hi}, got {value!r}")


def _params(ident: tuple[str, int], code: tuple[str, int], params: bytes) -> bytes:
    """Check a packet's id and code byte (each ``(name, value)``); its parameters as bytes."""
    _check_byte(ident[0], ident[1], 0xFE)
    _check_byte(*code)
    params = bytes(params)
    if len(params) > MAX_PARAMS:
        raise ProtocolError(f"at most {MAX_PARAMS} parameters, got {len(params)}")
    return params


def _encode(ident: int, code: int, params: bytes) -> bytes:
    body = bytes([ident, len(params) + 2, code]) + params
    return HEADER + body + bytes([checksum(body)])


def _decode(data: bytes, what: str) -> tuple[int, int, bytes]:
    data = bytes(data)
    if len(data) < 6:
        raise ProtocolError(
            f"a {what} packet has at least 6 bytes, got {len(data)}: {data.hex(' ')}"
        )
    if data[:2] != HEADER:
        raise ProtocolError(f"a {what} packet starts with FF FF, got {data[:2].hex(' ')}")
    ident, length = data[2], data[3]
    if ident == 0xFF:
        raise ProtocolError(f"id 0xFF is not a valid {what} packet id")
    if length < 2 or len(data) != length + 4:
        raise ProtocolError(
            f"{what} packet length byte {length} does not match its {len(data)} bytes"
        )
    if checksum(data[2:-1]) != data[-1]:
        raise ChecksumError(
            f"{what} packet checksum 0x{data[-1]:02X} != 0x{checksum(data[2:-1]):02X}: "
            f"{data.hex(' ')}"
        )
    return ident, data[4], data[5:-1]


@dataclass(frozen=True)
class InstructionPacket:
    """An instruction from the controller to one servo (or to all: id 0xFE).

    Attributes
    ----------
    id
        Servo id, 0-253, or 254 (broadcast).
    instruction
        The instruction code (see :class:`Instruction`; other codes are carried as is, and a
        servo answers them with the instruction error bit).
    params
        The parameter bytes.
    """

    id: int
    instruction: int
    params: bytes = b""

    def __post_init__(self) -> None:
        params = _params(("packet id", self.id), ("instruction", self.instruction), self.params)
        object.__setattr__(self, "params", params)

    def encode(self) -> bytes:
        """The packet's bytes on the wire."""
        return _encode(self.id, self.instruction, self.params)

    @classmethod
    def decode(cls, data: bytes) -> InstructionPacket:
        """Parse exactly one instruction packet.

        Raises
        ------
        ProtocolError
            Malformed bytes; :class:`~bioloid.errors.ChecksumError` for a bad checksum.
        """
        ident, code, params = _decode(data, "instruction")
        return cls(ident, code, params)

    # constructors of the AX-12's instructions
    @classmethod
    def ping(cls, ident: int) -> InstructionPacket:
        """PING ``ident``."""
        return cls(ident, Instruction.PING)

    @classmethod
    def read(cls, ident: int, address: int, length: int) -> InstructionPacket:
        """READ ``length`` bytes from ``address``."""
        _check_byte("address", address)
        _check_byte("read length", length)
        return cls(ident, Instruction.READ, bytes([address, length]))

    @classmethod
    def write(cls, ident: int, address: int, data: bytes) -> InstructionPacket:
        """WRITE ``data`` starting at ``address``."""
        _check_byte("address", address)
        return cls(ident, Instruction.WRITE, bytes([address]) + bytes(data))

    @classmethod
    def reg_write(cls, ident: int, address: int, data: bytes) -> InstructionPacket:
        """REG_WRITE: hold ``data`` for ``address`` until ACTION."""
        _check_byte("address", address)
        return cls(ident, Instruction.REG_WRITE, bytes([address]) + bytes(data))

    @classmethod
    def action(cls, ident: int = BROADCAST_ID) -> InstructionPacket:
        """ACTION: apply the registered writes."""
        return cls(ident, Instruction.ACTION)

    @classmethod
    def reset(cls, ident: int) -> InstructionPacket:
        """RESET: factory defaults (the id becomes 1)."""
        return cls(ident, Instruction.RESET)

    @classmethod
    def sync_write(cls, address: int, length: int, data: dict[int, bytes]) -> InstructionPacket:
        """SYNC_WRITE ``length`` bytes at ``address`` to several servos (broadcast, no reply).

        Parameters
        ----------
        address, length
            The start address and the number of bytes per servo.
        data
            ``{id: bytes}``, each value exactly ``length`` bytes.
        """
        _check_byte("address", address)
        _check_byte("length", length)
        params = bytearray([address, length])
        for ident, chunk in data.items():
            _check_byte("servo id", ident, MAX_ID)
            if len(chunk) != length:
                raise ProtocolError(
                    f"sync write to id {ident}: {len(chunk)} bytes, expected {length}"
                )
            params += bytes([ident]) + bytes(chunk)
        return cls(BROADCAST_ID, Instruction.SYNC_WRITE, bytes(params))


@dataclass(frozen=True)
class StatusPacket:
    """A servo's answer: its id, the error byte (:class:`~bioloid.protocol.errors.ErrorBit`)
    and the parameters (the data read, if any)."""

    id: int
    error: int = 0
    params: bytes = b""

    def __post_init__(self) -> None:
        params = _params(("status id", self.id), ("error byte", self.error), self.params)
        object.__setattr__(self, "params", params)

    def encode(self) -> bytes:
        """The packet's bytes on the wire."""
        return _encode(self.id, self.error, self.params)

    @classmethod
    def decode(cls, data: bytes) -> StatusPacket:
        """Parse exactly one status packet (see :meth:`InstructionPacket.decode`)."""
        ident, err, params = _decode(data, "status")
        return cls(ident, err, params)
