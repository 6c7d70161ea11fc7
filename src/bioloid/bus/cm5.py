"""The thesis's own link: the CM-5 relay between the PC (RS-232) and the AX-12 bus.

The exchange (our reading of Fig. 2.10, Appendix B and eq. 2.1; the thesis's listings are
OCR-damaged, so this fixes the details):

``positions`` (Fig. 2.10 for N servos, eq. 2.1)
    PC → CM-5, 2 bytes: a little-endian word ``w``. ``w = 0xFFFF`` only polls. Otherwise
    bits 0-9 are a goal position (ticks) and bits 10-14 a slot in the relay's id list
    (slot 0 = the first servo: ``lo, hi`` of a goal for servo 1 is exactly Fig. 2.10's
    request). The CM-5 writes that goal, reads every servo's Present Position and answers
    ``FF FF`` (the "+1 value used for resynchronization") and then ``lo, hi`` per servo:
    ``(N + 1) × 2`` bytes. Position high bytes are at most 0x03 (0x07 marks a servo that did
    not answer), so ``FF FF`` never occurs inside the data.
``telemetry`` (Appendix B, one servo)
    PC → CM-5, 2 bytes: the Moving Speed word for the first servo (``0xFFFF`` polls). The
    CM-5 answers ``FF FF`` then position (2), speed (2), load (2), voltage, 0, temperature, 0:
    12 bytes. (The listing's per-pair handshake bytes are folded into the one request.)

RS-232 is full duplex: the PC's 2-byte request travels while the CM-5 is still sending the
previous answer, so a PC that keeps one request ahead is limited only by the answer bytes,
``baud / ((N + 1) × 2 × 10)`` = 144 Hz for 19 servos at 57600 baud (eq. 2.1). The CM-5's own
1 Mbps traffic with the servos is not charged (eq. 2.1 ignores it too).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from bioloid import units
from bioloid.bus.transport import Transport
from bioloid.bus.virtual import Reply, VirtualBus
from bioloid.errors import BusTimeoutError, InputError, ProtocolError
from bioloid.protocol.packet import Instruction, InstructionPacket

CM5Exchange = Literal["positions", "telemetry"]
SYNC = b"\xff\xff"
POLL = 0xFFFF
MISSING = b"\xff\x07"


def reply_size(exchange: CM5Exchange, n_servos: int) -> int:
    """Bytes the CM-5 sends back per request."""
    if exchange == "positions":
        return 2 * (n_servos + 1)
    if exchange == "telemetry":
        return 12
    raise InputError(f"CM-5 exchange must be 'positions' or 'telemetry', got {exchange!r}")


def read_data(bus: VirtualBus, ident: int, address: int, length: int) -> bytes | None:
    """What the CM-5 reads on its Dynamixel bus: ``length`` bytes at ``address`` of servo
    ``ident`` (``None``: no whole answer)."""
    for r in bus.handle_bytes(ident, Instruction.READ, bytes([address, length])):
        if len(r.data) == 6 + length:
            return r.data[5:-1]
    return None


def encode_request(goal: int | None = None, slot: int = 0) -> bytes:
    """The PC's 2-byte request: a goal (ticks) for ``slot``, or a poll (``goal=None``)."""
    if goal is None:
        return POLL.to_bytes(2, "little")
    if not 0 <= goal <= 1023:
        raise InputError(f"goal position must be 0..1023 ticks, got {goal!r}")
    if not 0 <= slot <= 31:
        raise InputError(f"CM-5 slot must be 0..31, got {slot!r}")
    return (goal | slot << 10).to_bytes(2, "little")


class CM5Endpoint:
    """The CM-5 relay in front of a :class:`VirtualBus` (served by ``bus serve --mode cm5``).

    Parameters
    ----------
    bus
        The servos.
    ids
        The servos the relay serves, in slot order.
    exchange
        ``"positions"`` or ``"telemetry"`` (see the module docstring).
    """

    def __init__(
        self, bus: VirtualBus, ids: Sequence[int], exchange: CM5Exchange = "positions"
    ) -> None:
        reply_size(exchange, len(ids))
        if not ids:
            raise InputError("the CM-5 relay needs at least one servo id")
        self.bus = bus
        self.ids = list(ids)
        self.exchange: CM5Exchange = exchange
        self._buf = bytearray()

    def _read(self, ident: int, address: int, length: int) -> bytes | None:
        return read_data(self.bus, ident, address, length)

    def _request(self, word: int) -> bytes:
        if self.exchange == "positions":
            if word != POLL:
                slot, goal = word >> 10, word & 0x3FF
                if slot < len(self.ids):
                    self.bus.handle(
                        InstructionPacket.write(self.ids[slot], 30, goal.to_bytes(2, "little"))
                    )
            out = bytearray(SYNC)
            for ident in self.ids:
                out += self._read(ident, 36, 2) or MISSING
            return bytes(out)
        ident = self.ids[0]
        if word != POLL:
            self.bus.handle(
                InstructionPacket.write(ident, 32, (word & 0x7FF).to_bytes(2, "little"))
            )
        data = self._read(ident, 36, 8)
        if data is None:
            return SYNC + b"\xff\x07" * 3 + b"\x00" * 4
        return SYNC + data[:6] + bytes([data[6], 0, data[7], 0])

    def feed(self, data: bytes) -> list[Reply]:
        """Request bytes from the PC; one answer per complete 2-byte request."""
        self._buf += data
        out = []
        while len(self._buf) >= 2:
            word = self._buf[0] | self._buf[1] << 8
            del self._buf[:2]
            out.append(Reply(self._request(word), 0.0))
        return out

    def expire(self) -> list[Reply]:
        """The line went idle: a lone byte is dropped (the next request starts afresh)."""
        self._buf.clear()
        return []


@dataclass(frozen=True)
class CM5Sample:
    """One answer of the relay (positions exchange: one value per servo, in rad)."""

    positions: tuple[float, ...]
    speed: float | None = None
    load: float | None = None
    voltage: float | None = None
    temperature: float | None = None


class CM5Client:
    """The PC side of the CM-5 relay.

    Parameters
    ----------
    transport
        The RS-232 port (57600 baud on the thesis's robot).
    n_servos
        Servos the relay answers for (positions exchange).
    exchange
        ``"positions"`` or ``"telemetry"``.
    baud, latency
        For the timeout: the answer's line time plus ``latency``.
    """

    def __init__(
        self,
        transport: Transport,
        n_servos: int,
        exchange: CM5Exchange = "positions",
        baud: float = 57600,
        latency: float = 0.25,
    ) -> None:
        self.transport = transport
        self.exchange: CM5Exchange = exchange
        self.n_servos = n_servos
        self.size = reply_size(exchange, n_servos if exchange == "positions" else 1)
        self.timeout = units.line_time_s(self.size + 2, baud) * 2 + latency
        self._buf = bytearray()
        self.resyncs = 0

    def send(self, goal: int | None = None, slot: int = 0) -> None:
        """Send one request (a goal in ticks for ``slot``, or a poll)."""
        if self.exchange == "telemetry" and goal is not None and not 0 <= goal <= 2047:
            raise InputError(f"moving speed must be 0..2047, got {goal!r}")
        if self.exchange == "telemetry" and goal is not None:
            self.transport.write(goal.to_bytes(2, "little"))
        else:
            self.transport.write(encode_request(goal, slot))

    def receive(self) -> CM5Sample:
        """Wait for one answer, resynchronising on ``FF FF``."""
        deadline = time.monotonic() + self.timeout
        while True:
            start = self._buf.find(SYNC)
            if start > 0:
                del self._buf[:start]
                self.resyncs += 1
            if start == 0 and len(self._buf) >= self.size:
                frame = bytes(self._buf[: self.size])
                del self._buf[: self.size]
                return self._decode(frame)
            left = deadline - time.monotonic()
            if left <= 0:
                ms = 1000 * self.timeout
                raise BusTimeoutError(f"no complete CM-5 answer ({self.size} B) in {ms:.1f} ms")
            need = self.size - len(self._buf) if start == 0 else self.size
            self._buf += self.transport.read(max(1, need), left)

    def _decode(self, frame: bytes) -> CM5Sample:
        body = frame[2:]
        words = [body[k] | body[k + 1] << 8 for k in range(0, len(body), 2)]
        if self.exchange == "positions":
            if any(w > 1023 for w in words):
                bad = [i for i, w in enumerate(words) if w > 1023]
                raise ProtocolError(f"CM-5 relay: servo slot(s) {bad} did not answer")
            return CM5Sample(tuple(units.ticks_to_rad(w) for w in words))
        if words[0] > 1023:
            raise ProtocolError("CM-5 relay: the servo did not answer")
        return CM5Sample(
            positions=(units.ticks_to_rad(words[0]),),
            speed=units.speed_to_rads(words[1]),
            load=units.load_to_fraction(words[2]),
            voltage=units.raw_to_volts(body[6]),
            temperature=float(body[8]),
        )

    def transact(self, goal: int | None = None, slot: int = 0) -> CM5Sample:
        """One request and its answer."""
        self.send(goal, slot)
        return self.receive()
