"""Virtual AX-12 servos and the virtual bus they sit on.

A :class:`VirtualAX12` holds the whole control table and obeys Protocol 1.0 as the ROBOTIS
manuals describe; its motion comes from a :class:`~bioloid.servo.interface.ServoModel`.
A :class:`VirtualBus` holds devices by id (servos, and any other device with the
:class:`BusDevice` interface) and a clock: ``"wall"`` (each device is brought up to the wall
clock before it answers) or ``"lockstep"`` (an external caller advances time with
:meth:`VirtualBus.advance`).

:class:`VirtualAX12` lives in :mod:`bioloid.bus.device` and is re-exported here.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

from bioloid.bus.device import OVERLOAD_TIME, SETTLE_CHECK, BadPacketPolicy, VirtualAX12
from bioloid.errors import InputError
from bioloid.protocol.packet import BROADCAST_ID, Instruction, InstructionPacket, StatusPacket
from bioloid.protocol.parser import Frame, PacketParser

ClockMode = Literal["wall", "lockstep"]


@runtime_checkable
class BusDevice(Protocol):
    """Anything that answers Protocol 1.0 instructions on a :class:`VirtualBus`."""

    @property
    def id(self) -> int:
        """The device's current id (it may change when its ID register is written)."""
        ...

    @property
    def return_delay(self) -> float:
        """Seconds between the end of an instruction and the start of the answer."""
        ...

    def handle(self, packet: InstructionPacket) -> StatusPacket | None:
        """Obey ``packet`` (addressed to this id or broadcast); return the answer, if any."""
        ...

    def advance(self, dt: float) -> None:
        """Advance the device's physics by ``dt`` seconds."""
        ...


@dataclass(frozen=True)
class Reply:
    """Bytes a device puts on the line, ``delay`` seconds after the instruction ended."""

    data: bytes
    delay: float = 0.0


MAX_CATCH_UP = 0.25
"""The longest span (s) a ``"wall"`` bus integrates at once (see :class:`VirtualBus`)."""


MIN_STEP = 0.001
"""A READ of a servo brought up less than this long ago (s) is answered from its registers
as they are, without a step (see :class:`VirtualBus`)."""


def wall_time() -> float:
    """The wall clock a ``"wall"`` bus follows (``time.monotonic``; a test may replace it)."""
    return time.monotonic()


class VirtualBus:
    """Devices by id, a clock, and Protocol 1.0 dispatch.

    Parameters
    ----------
    devices
        The devices on the bus (servos, sensors): anything with the :class:`BusDevice` interface.
    clock
        ``"wall"``: before a device answers it is advanced to the wall clock (time starts
        when the bus is made; :meth:`sync` brings every device up to it, and the server
        calls it every 0.1 s, so time is kept continuously); ``"lockstep"``: time moves only
        by :meth:`advance`.
    min_step
        ``"wall"`` only: a READ of a :class:`VirtualAX12` last brought up less than this
        long ago (s) is answered from its registers as they are (a servo read 30,000 times
        a second is stepped at most 1,000 times a second). Every other instruction brings
        its targets up to the clock exactly.
    max_catch_up
        ``"wall"`` only: a device is never integrated over more than this many seconds at
        once. A longer gap means the process did not run (stopped, suspended, a test that
        moves :func:`wall_time`): its first ``max_catch_up`` seconds are integrated, the
        rest is skipped, as a paused simulation resumes where it stopped.
    """

    def __init__(
        self,
        devices: Iterable[BusDevice] = (),
        clock: ClockMode = "wall",
        *,
        max_catch_up: float = MAX_CATCH_UP,
        min_step: float = MIN_STEP,
    ) -> None:
        if clock not in ("wall", "lockstep"):
            raise InputError(f"clock must be 'wall' or 'lockstep', got {clock!r}")
        if not (math.isfinite(max_catch_up) and max_catch_up > 0):
            raise InputError(
                f"max_catch_up must be a positive number of seconds, got {max_catch_up!r}"
            )
        self.clock: ClockMode = clock
        self.max_catch_up = float(max_catch_up)
        if not (math.isfinite(min_step) and 0 <= min_step < max_catch_up):
            raise InputError(f"min_step must be in [0, max_catch_up) seconds, got {min_step!r}")
        self.min_step = float(min_step)
        self._devices: list[BusDevice] = []
        self._t0 = wall_time()
        self._time = 0.0
        self._synced: dict[int, float] = {}
        self._index: dict[int, list[BusDevice]] | None = None
        for d in devices:
            self.add(d)

    @property
    def devices(self) -> tuple[BusDevice, ...]:
        """The devices, in the order they were added."""
        return tuple(self._devices)

    @property
    def time(self) -> float:
        """The bus clock (s)."""
        return self._time

    def add(self, device: BusDevice) -> None:
        """Put a device on the bus."""
        if not isinstance(device, BusDevice):
            raise InputError(f"{device!r} does not have the BusDevice interface")
        self._devices.append(device)
        self._synced[id(device)] = self._time
        self._index = None

    def device(self, ident: int) -> BusDevice | None:
        """The first device that currently has id ``ident`` (None if none)."""
        for d in self._devices:
            if d.id == ident:
                return d
        return None

    def advance(self, dt: float) -> None:
        """Advance every device by ``dt`` seconds (lockstep mode, or to force a step)."""
        if not math.isfinite(dt) or dt < 0:
            raise InputError(f"time step must be a non-negative number, got {dt!r}")
        self._time += dt
        self._bring_up(self._devices, cap=False, least=0.0)

    def sync(self) -> None:
        """``"wall"``: bring every device up to the wall clock now (lockstep: nothing)."""
        self._sync_wall(self._devices)

    def _bring_up(self, devices: Iterable[BusDevice], cap: bool, least: float) -> None:
        now = self._time
        for d in devices:
            key = id(d)
            last = self._synced[key]
            if now - last > least:
                dt = now - last
                d.advance(min(dt, self.max_catch_up) if cap else dt)
                self._synced[key] = now

    def _sync_wall(self, devices: Iterable[BusDevice], least: float = 0.0) -> None:
        if self.clock == "wall":
            self._time = wall_time() - self._t0
            self._bring_up(devices, cap=True, least=least)

    def _targets(self, ident: int) -> list[BusDevice]:
        if ident == BROADCAST_ID:
            return list(self._devices)
        return [d for d in self._devices if d.id == ident]

    def _lookup(self, ident: int) -> list[BusDevice]:
        index = self._index
        if index is None:
            index = {}
            for d in self._devices:
                index.setdefault(d.id, []).append(d)
            self._index = index
        return index.get(ident, [])

    def handle(self, packet: InstructionPacket) -> list[Reply]:
        """Dispatch one instruction; return the answers (in device order)."""
        if packet.instruction not in (Instruction.READ, Instruction.PING):
            self._index = None  # ids may change (ID register, RESET)
        targets = self._targets(packet.id)
        if packet.instruction == Instruction.SYNC_WRITE and packet.id != BROADCAST_ID:
            targets = []
        self._sync_wall(targets)
        out: list[Reply] = []
        for d in targets:
            status = d.handle(packet)
            if status is not None:
                out.append(Reply(status.encode(), d.return_delay))
        return out

    def handle_bytes(self, ident: int, code: int, params: bytes) -> list[Reply]:
        """Dispatch a valid instruction given as its fields: as :meth:`handle`, with a READ
        of one :class:`VirtualAX12` answered without building packet objects."""
        if code == Instruction.READ and ident != BROADCAST_ID:
            found = self._lookup(ident)
            if not found:
                self._sync_wall(found)
                return []
            d = found[0]
            if len(found) == 1 and isinstance(d, VirtualAX12):
                self._sync_wall(found, self.min_step)
                data = d.read_reply(params)
                return [] if data is None else [Reply(data, d.return_delay)]
        return self.handle(InstructionPacket(ident, code, params))

    def handle_frame(self, frame: Frame) -> list[Reply]:
        """Dispatch a parsed frame: valid ones as :meth:`handle`, corrupt ones to the
        addressed device's ``handle_corrupt`` (if it has one)."""
        if frame.valid:
            return self.handle(frame.instruction())
        out: list[Reply] = []
        for d in self._targets(frame.id):
            fn = getattr(d, "handle_corrupt", None)
            if fn is None:
                continue
            status = fn(frame)
            if status is not None:
                out.append(Reply(status.encode(), d.return_delay))
        return out


class DynamixelEndpoint:
    """The byte side of a :class:`VirtualBus`: bytes in, answers out (one per connection)."""

    def __init__(self, bus: VirtualBus) -> None:
        self.bus = bus
        self.parser = PacketParser()

    def feed(self, data: bytes) -> list[Reply]:
        """Bytes from the controller; returns the answers they cause.

        Whole valid packets at the head of ``data`` (the usual case: one request per
        chunk) are dispatched straight from the bytes; anything else (noise, a partial or
        corrupt packet, bytes held from before) goes through the :class:`PacketParser`,
        which finds the same frames.
        """
        out: list[Reply] = []
        i = 0
        if not self.parser.pending:
            n = len(data)
            bus = self.bus
            while i + 6 <= n and data[i] == 0xFF and data[i + 1] == 0xFF:
                ident, length = data[i + 2], data[i + 3]
                end = i + length + 4
                if ident == 0xFF or length < 2 or end > n:
                    break
                if ~sum(data[i + 2 : end - 1]) & 0xFF != data[end - 1]:
                    break
                out += bus.handle_bytes(ident, data[i + 4], data[i + 5 : end - 1])
                i = end
            if i == n:
                return out
        for frame in self.parser.feed(data[i:] if i else data):
            out += self.bus.handle_frame(frame)
        return out

    def expire(self) -> list[Reply]:
        """The line went idle: give up a partial packet."""
        out: list[Reply] = []
        while self.parser.pending:
            before = self.parser.pending
            for frame in self.parser.expire():
                out += self.bus.handle_frame(frame)
            if self.parser.pending >= before:
                break
        return out


__all__ = [
    "MAX_CATCH_UP",
    "MIN_STEP",
    "OVERLOAD_TIME",
    "SETTLE_CHECK",
    "BadPacketPolicy",
    "BusDevice",
    "ClockMode",
    "DynamixelEndpoint",
    "Reply",
    "VirtualAX12",
    "VirtualBus",
    "wall_time",
]
