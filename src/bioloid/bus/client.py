"""The Protocol 1.0 client: ping, scan, read, write, sync write, reg write, action, reset.

Timeouts come from the baud rate: the instruction and the status packet take 10 bits a
byte on the line, plus the longest return delay (254 × 2 µs) and a latency allowance for
the USB adapter and the OS. Timeouts and corrupt answers are retried a bounded number of
times; an answer with error bits raises :class:`~bioloid.errors.ServoError` at once.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from bioloid import units
from bioloid.bus.transport import SerialTransport, Transport
from bioloid.errors import BusTimeoutError, ChecksumError, InputError, ProtocolError, ServoError
from bioloid.protocol.errors import ErrorBit
from bioloid.protocol.packet import BROADCAST_ID, MAX_ID, InstructionPacket, StatusPacket
from bioloid.protocol.parser import PacketParser
from bioloid.protocol.table import Register, register

MAX_RETURN_DELAY = 254 * units.RETURN_DELAY_S_PER_UNIT
"""The longest Return Delay Time an AX-12 can be set to (0.508 ms)."""


@dataclass(frozen=True)
class ScanResult:
    """A servo found by :meth:`Bus.scan`."""

    id: int
    model_number: int
    firmware_version: int
    error: int


@dataclass(frozen=True)
class BusStats:
    """Counters of a :class:`Bus`."""

    transactions: int
    retries: int
    timeouts: int
    tx_bytes: int
    rx_bytes: int


@functools.lru_cache(maxsize=256)
def _named(name: str) -> Register:
    return register(name)


def _reg(reg: str | int | Register) -> Register:
    """The register ``reg`` names (names are looked up once)."""
    if isinstance(reg, Register):
        return reg
    if isinstance(reg, str):
        return _named(reg)
    return register(reg)


def _check_id(ident: int, broadcast: bool = False) -> int:
    hi = BROADCAST_ID if broadcast else MAX_ID
    if not isinstance(ident, int) or isinstance(ident, bool) or not 0 <= ident <= hi:
        what = "0..253 or 254 (broadcast)" if broadcast else "0..253"
        raise InputError(f"servo id must be an integer in {what}, got {ident!r}")
    return ident


class Bus:
    """A Dynamixel Protocol 1.0 bus over a :class:`~bioloid.bus.transport.Transport`.

    Parameters
    ----------
    transport
        Where the bytes go (see :meth:`open` for a port by name).
    baud
        The line speed, for the timeouts (bit/s).
    retries
        How many times a transaction is repeated after a timeout or a corrupt answer.
    latency
        Allowance (s) added to every timeout for the adapter and the OS.

    Examples
    --------
    >>> from bioloid.bus import Bus, MemoryTransport, DynamixelEndpoint, VirtualBus, VirtualAX12
    >>> from bioloid.servo.simple import SimpleServo
    >>> bus = Bus(MemoryTransport(DynamixelEndpoint(VirtualBus([VirtualAX12(1, SimpleServo())]))))
    >>> bus.read_raw(1, "model_number")
    12
    """

    def __init__(
        self,
        transport: Transport,
        baud: float = 1_000_000,
        retries: int = 2,
        latency: float = 0.05,
    ) -> None:
        if not baud > 0:
            raise InputError(f"baud rate must be positive, got {baud!r}")
        if not isinstance(retries, int) or retries < 0:
            raise InputError(f"retries must be a non-negative integer, got {retries!r}")
        if not latency >= 0:
            raise InputError(f"latency must be non-negative, got {latency!r}")
        self.transport = transport
        self.baud = float(baud)
        self.retries = retries
        self.latency = latency
        self._parser = PacketParser()
        self._reads: dict[tuple[int, int, int], bytes] = {}  # READ packets' bytes
        self._n = self._retries = self._timeouts = self._tx = self._rx = 0

    @classmethod
    def open(cls, port: str, baud: int = 1_000_000, **kwargs: float) -> Bus:
        """A bus on a serial port, pty path or ``socket://host:port`` URL."""
        return cls(SerialTransport(port, baud), baud=baud, **kwargs)  # type: ignore[arg-type]

    def close(self) -> None:
        """Close the transport."""
        self.transport.close()

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def stats(self) -> BusStats:
        """Transactions, retries, timeouts and bytes so far."""
        return BusStats(self._n, self._retries, self._timeouts, self._tx, self._rx)

    def timeout_for(self, tx_bytes: int, rx_bytes: int) -> float:
        """The timeout (s) of a transaction of ``tx_bytes`` out and ``rx_bytes`` back."""
        return units.line_time_s(tx_bytes + rx_bytes, self.baud) + MAX_RETURN_DELAY + self.latency

    # ------------------------------------------------------------------ core
    def send(self, packet: InstructionPacket) -> None:
        """Send a packet that gets no answer (broadcast, SYNC_WRITE)."""
        data = packet.encode()
        self.transport.reset_input_buffer()
        self.transport.write(data)
        self._tx += len(data)
        self._n += 1

    def _receive(
        self, ident: int, n_params: int, timeout: float, deadline: float, chunk: bytes
    ) -> StatusPacket:
        """The answer of servo ``ident``, from ``chunk`` (already read) and what follows.

        Noise, other ids' answers and partial packets go through the parser, within
        ``deadline`` (monotonic s).
        """
        want = 6 + n_params
        while True:
            for frame in self._parser.feed(chunk):
                if not frame.valid:
                    raise ChecksumError(f"corrupt status packet from the bus: {frame.raw.hex(' ')}")
                if frame.id == ident:
                    return frame.status()
            if not chunk and time.monotonic() >= deadline:
                raise BusTimeoutError(
                    f"no status packet from servo {ident} within {1000 * timeout:.1f} ms"
                )
            left = deadline - time.monotonic()
            chunk = self.transport.read(max(1, want - self._parser.pending), max(0.0, left))
            self._rx += len(chunk)

    def _exchange(
        self, data: bytes, ident: int, n_params: int, check: bool, tries: int, limit: float
    ) -> tuple[int, bytes]:
        """Send ``data`` to ``ident`` (retrying) and return its answer's error byte and
        parameters; see :meth:`transact`.

        The usual answer, exactly one status packet of ``ident`` with ``n_params`` bytes and
        a good checksum, is read in one transport read and taken from the bytes; anything
        else goes on through the parser (:meth:`_receive`), which finds the same packet.
        """
        want = 6 + n_params
        head = bytes((0xFF, 0xFF, ident, n_params + 2)) if n_params <= 253 else None
        transport, parser = self.transport, self._parser
        last: Exception | None = None
        for attempt in range(tries):
            if attempt:
                self._retries += 1
            transport.reset_input_buffer()
            transport.write(data)
            self._tx += len(data)
            self._n += 1
            if parser.pending:
                parser.reset()
            deadline = time.monotonic() + limit
            chunk = transport.read(want, limit)
            self._rx += len(chunk)
            if (
                len(chunk) == want
                and chunk[:4] == head
                and ~sum(chunk[2:-1]) & 0xFF == chunk[-1]
                and not chunk[4]
            ):
                return 0, bytes(chunk[5:-1])
            try:
                status = self._receive(ident, n_params, limit, deadline, chunk)
            except BusTimeoutError as exc:
                self._timeouts += 1
                last = exc
                continue
            except ChecksumError as exc:
                last = exc
                continue
            if len(status.params) != n_params and not status.error:
                last = ProtocolError(
                    f"servo {ident} answered {len(status.params)} bytes, expected {n_params}"
                )
                continue
            if check and status.error:
                raise ServoError(ident, status.error)
            return status.error, status.params
        assert last is not None
        if isinstance(last, BusTimeoutError) and tries > 1:
            raise BusTimeoutError(f"{last} ({tries} tries)")
        raise last

    def transact(
        self,
        packet: InstructionPacket,
        n_params: int = 0,
        *,
        check: bool = True,
        retries: int | None = None,
        timeout: float | None = None,
    ) -> StatusPacket:
        """Send ``packet`` and return the servo's answer.

        Parameters
        ----------
        packet
            The instruction (not broadcast: use :meth:`send`).
        n_params
            Parameter bytes expected in the answer (the READ length).
        check
            Raise :class:`ServoError` if the answer has error bits set.
        retries, timeout
            Override the bus's retries and the computed timeout.

        Raises
        ------
        BusTimeoutError
            No answer after all retries.
        ChecksumError
            Corrupt answers after all retries.
        ServoError
            The answer carries error bits (``check=True``).
        """
        if packet.id == BROADCAST_ID:
            raise InputError("a broadcast packet gets no answer: use Bus.send")
        data = packet.encode()
        tries = 1 + (self.retries if retries is None else retries)
        limit = self.timeout_for(len(data), 6 + n_params) if timeout is None else timeout
        error, params = self._exchange(data, packet.id, n_params, check, tries, limit)
        return StatusPacket(packet.id, error, params)

    # ------------------------------------------------------------------ instructions
    def ping(self, ident: int, *, retries: int | None = None, timeout: float | None = None) -> int:
        """PING ``ident``; returns the error byte of its answer (0 when all is well).

        Raises
        ------
        BusTimeoutError
            Nobody answered.
        """
        _check_id(ident)
        st = self.transact(
            InstructionPacket.ping(ident), check=False, retries=retries, timeout=timeout
        )
        return st.error

    def scan(
        self, ids: Iterable[int] = range(MAX_ID + 1), timeout: float | None = None
    ) -> list[ScanResult]:
        """PING each id once; return the servos that answered, with model and firmware."""
        found = []
        for ident in ids:
            _check_id(ident)
            try:
                err = self.ping(ident, retries=0, timeout=timeout)
            except BusTimeoutError:
                continue
            info = self.read_bytes(ident, 0, 3)
            found.append(ScanResult(ident, info[0] | info[1] << 8, info[2], err))
        return found

    def read_bytes(self, ident: int, address: int, length: int) -> bytes:
        """READ ``length`` raw bytes from ``address``."""
        key = (ident, address, length)
        data = self._reads.get(key)
        if data is None:
            _check_id(ident)
            data = InstructionPacket.read(ident, address, length).encode()
            if len(self._reads) < 4096:
                self._reads[key] = data  # the same few reads, over and over
        limit = self.timeout_for(len(data), 6 + length)
        return self._exchange(data, ident, length, True, 1 + self.retries, limit)[1]

    def write_bytes(self, ident: int, address: int, data: bytes) -> int:
        """WRITE raw bytes at ``address``; returns the answer's error byte (0)."""
        _check_id(ident)
        return self.transact(InstructionPacket.write(ident, address, data)).error

    def read_raw(self, ident: int, reg: str | int | Register) -> int:
        """A register's raw value."""
        r = _reg(reg)
        return int.from_bytes(self.read_bytes(ident, r.address, r.size), "little")

    def read(self, ident: int, reg: str | int | Register) -> float:
        """A register's value in SI (the table's converter: rad, rad/s, V, °C, fraction, s)."""
        r = _reg(reg)
        return r.converter.to_si(self.read_raw(ident, r))

    def _encode(self, r: Register, value: float, raw: bool) -> bytes:
        if not r.writable:
            raise InputError(f"register {r.name} is read-only")
        if raw:
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            ticks = r.check(value)  # type: ignore[arg-type]
        else:
            ticks = r.check(r.converter.from_si(value))
        return ticks.to_bytes(r.size, "little")

    def write_raw(self, ident: int, reg: str | int | Register, value: int) -> None:
        """Write a raw register value (checked against the table's range first)."""
        r = _reg(reg)
        self.write_bytes(ident, r.address, self._encode(r, value, True))

    def write(self, ident: int, reg: str | int | Register, value: float) -> None:
        """Write a register's value given in SI (converted by the table's converter)."""
        r = _reg(reg)
        self.write_bytes(ident, r.address, self._encode(r, value, False))

    def broadcast_write(
        self, reg: str | int | Register, value: float, *, raw: bool = False
    ) -> None:
        """WRITE a register of every servo at once (broadcast id, no answer)."""
        r = _reg(reg)
        self.send(InstructionPacket.write(BROADCAST_ID, r.address, self._encode(r, value, raw)))

    def reg_write(
        self, ident: int, reg: str | int | Register, value: float, *, raw: bool = False
    ) -> None:
        """REG_WRITE: the servo holds the value until :meth:`action`."""
        r = _reg(reg)
        _check_id(ident, broadcast=True)
        pkt = InstructionPacket.reg_write(ident, r.address, self._encode(r, value, raw))
        if ident == BROADCAST_ID:
            self.send(pkt)
        else:
            self.transact(pkt)

    def action(self, ident: int = BROADCAST_ID) -> None:
        """ACTION: the registered writes take effect (broadcast by default: no answer)."""
        _check_id(ident, broadcast=True)
        if ident == BROADCAST_ID:
            self.send(InstructionPacket.action())
        else:
            self.transact(InstructionPacket.action(ident))

    def reset(self, ident: int) -> None:
        """RESET ``ident`` to factory defaults (its id becomes 1)."""
        _check_id(ident)
        self.transact(InstructionPacket.reset(ident))

    def sync_write(
        self, reg: str | int | Register, values: Mapping[int, float], *, raw: bool = False
    ) -> None:
        """SYNC_WRITE one register of several servos in one packet (no answer).

        Parameters
        ----------
        reg
            The register (name, address or :class:`Register`).
        values
            ``{id: value}``, SI unless ``raw``.
        """
        r = _reg(reg)
        data = {_check_id(i): self._encode(r, v, raw) for i, v in values.items()}
        if not data:
            raise InputError("sync_write needs at least one servo")
        self.send(InstructionPacket.sync_write(r.address, r.size, data))

    def sync_write_bytes(self, address: int, length: int, data: Mapping[int, bytes]) -> None:
        """SYNC_WRITE raw bytes: ``length`` bytes at ``address`` for each ``{id: bytes}``."""
        self.send(InstructionPacket.sync_write(address, length, dict(data)))


__all__ = ["MAX_RETURN_DELAY", "Bus", "BusStats", "ErrorBit", "ScanResult"]
