"""The endpoint's fast path (whole packets dispatched from the bytes, a READ answered by
``VirtualAX12.read_reply``) answers exactly what the parser and the packet objects answer,
on random streams of requests, noise, corrupt packets and arbitrary chunking; and the
client's READ, which takes the usual answer from the bytes, returns or raises what its
parser path does."""

from __future__ import annotations

import random
import time
from collections.abc import Callable

import pytest

from bioloid.bus import Bus, DynamixelEndpoint, Reply, VirtualAX12, VirtualBus
from bioloid.errors import BusTimeoutError, ChecksumError, ProtocolError, ServoError
from bioloid.protocol.packet import InstructionPacket
from bioloid.protocol.parser import PacketParser
from bioloid.servo.simple import SimpleServo


class _Reference:
    """The endpoint as it was: every byte through the parser, every frame through
    ``VirtualBus.handle_frame`` (packet objects, ``VirtualAX12.handle``)."""

    def __init__(self, bus: VirtualBus) -> None:
        self.bus = bus
        self.parser = PacketParser()

    def feed(self, data: bytes) -> list[Reply]:
        out: list[Reply] = []
        for frame in self.parser.feed(data):
            out += self.bus.handle_frame(frame)
        return out


def _bus() -> VirtualBus:
    servos = [VirtualAX12(i, SimpleServo()) for i in (1, 2, 3)]
    servos[2].mem[16] = 0  # status return level 0: reads unanswered
    servos.append(VirtualAX12(2, SimpleServo()))  # two servos on id 2: both answer
    return VirtualBus(servos, clock="lockstep")


def _packet(rng: random.Random) -> bytes:
    ident = rng.choice([0, 1, 2, 3, 4, 0xFE])
    code = rng.choice([1, 2, 2, 2, 3, 4, 5, 0x83, 0x10])
    if rng.random() < 0.01:  # RESET makes the id 1: rare and never broadcast, or soon
        code, ident = 6, rng.choice([2, 3])  # every servo is id 1
    if code == 2:
        n = rng.choice([0, 1, 2, 2, 3])
        params = bytes(rng.randrange(0, 60) for _ in range(n))
    elif code == 3 and ident != 0xFE and rng.random() < 0.05:
        params = bytes([3, rng.choice([1, 3, 4])])  # an id changes: the index must follow
    elif code == 3:
        params = bytes([rng.choice([5, 25, 30, 36]), rng.randrange(256), rng.randrange(4)])
    else:
        params = bytes(rng.randrange(256) for _ in range(rng.randrange(3)))
    body = bytes([ident, len(params) + 2, code]) + params
    chk = ~sum(body) & 0xFF
    if rng.random() < 0.1:
        chk ^= 1 << rng.randrange(8)  # a corrupt packet
    return b"\xff\xff" + body + bytes([chk])


@pytest.mark.parametrize("seed", range(6))
def test_the_fast_path_answers_what_the_parser_path_answers(seed: int) -> None:
    rng = random.Random(seed)
    items: list[bytes] = []
    for _ in range(600):
        r = rng.random()
        if r < 0.05:
            items.append(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 4))))  # noise
        elif r < 0.07:
            items.append(b"\xff")
        else:
            items.append(_packet(rng))
    fast_bus, ref_bus = _bus(), _bus()
    fast, ref = DynamixelEndpoint(fast_bus), _Reference(ref_bus)
    got: list[Reply] = []
    want: list[Reply] = []
    stream = b"".join(items)
    i = k = 0
    while k < len(items):
        if rng.random() < 0.7:  # whole items (a packet a chunk, as a controller writes)
            m = rng.choice([1, 1, 1, 2, 5])
            chunk = b"".join(items[k : k + m])
            k += m
            i += len(chunk)
        else:  # or a cut anywhere
            n = rng.choice([1, 2, 7, 9, 16, 64])
            chunk = stream[i : i + n]
            i += len(chunk)
            while k < len(items) and sum(map(len, items[: k + 1])) <= i:
                k += 1
            if sum(map(len, items[:k])) < i:  # the cut ended inside item k: finish it
                rest = stream[i : sum(map(len, items[: k + 1]))]
                chunk += rest
                i += len(rest)
                k += 1
        got += fast.feed(chunk)
        want += ref.feed(chunk)
        if rng.random() < 0.2:  # the line goes idle: partial packets given up
            got += fast.expire()
            while ref.parser.pending:
                before = ref.parser.pending
                for frame in ref.parser.expire():
                    want += ref_bus.handle_frame(frame)
                if ref.parser.pending >= before:
                    break
    assert got == want and len(want) > 50
    for a, b in zip(fast_bus.devices, ref_bus.devices, strict=True):
        assert isinstance(a, VirtualAX12) and isinstance(b, VirtualAX12)
        assert a.mem == b.mem  # the same writes took effect


# ----------------------------------------------------------------------------- the client
class _Script:
    """A transport whose answer to each write is the next byte string of a script (read
    back in whatever pieces are asked for; a short read is a timeout, with no waiting)."""

    def __init__(self, answers: list[bytes]) -> None:
        self.answers = list(answers)
        self.rx = bytearray()

    def write(self, data: bytes) -> None:
        self.rx += self.answers.pop(0) if self.answers else b""

    def read(self, n: int, timeout: float) -> bytes:
        out = bytes(self.rx[:n])
        del self.rx[:n]
        return out

    def reset_input_buffer(self) -> None:
        self.rx.clear()

    def close(self) -> None:
        pass


def _reference_read(tr: _Script, ident: int, n: int, tries: int, limit: float) -> object:
    """The client's READ as it was: every answer byte through the parser."""
    parser = PacketParser()
    data = InstructionPacket.read(ident, 36, n).encode()
    last: Exception | None = None
    for _ in range(tries):
        tr.reset_input_buffer()
        tr.write(data)
        parser.reset()
        deadline = time.monotonic() + limit
        status = None
        try:
            while status is None:
                chunk = tr.read(max(1, 6 + n - parser.pending), 0.0)
                for frame in parser.feed(chunk):
                    if not frame.valid:
                        raise ChecksumError(
                            f"corrupt status packet from the bus: {frame.raw.hex(' ')}"
                        )
                    if frame.id == ident:
                        status = frame.status()
                        break
                if status is None and not chunk and time.monotonic() >= deadline:
                    raise BusTimeoutError(
                        f"no status packet from servo {ident} within {1000 * limit:.1f} ms"
                    )
        except (BusTimeoutError, ChecksumError) as exc:
            last = exc
            continue
        if len(status.params) != n and not status.error:
            last = ProtocolError(f"servo {ident} answered {len(status.params)} bytes, expected {n}")
            continue
        if status.error:
            raise ServoError(ident, status.error)
        return status.params
    assert last is not None
    if isinstance(last, BusTimeoutError) and tries > 1:
        raise BusTimeoutError(f"{last} ({tries} tries)")
    raise last


def _answer(rng: random.Random, ident: int, n: int) -> bytes:
    """A servo's answer, or something else on the line: noise, another id, a corrupt or
    short packet, an error byte, the wrong length, nothing."""
    kind = rng.choice(["ok"] * 6 + ["error", "other", "noise", "corrupt", "short", "len", "none"])
    err = rng.choice([0x08, 0x20, 0x40]) if kind == "error" else 0
    params = bytes(rng.randrange(256) for _ in range(n + (kind == "len") * rng.choice([-1, 1])))
    who = rng.choice([ident + 1, 0]) if kind == "other" else ident
    body = bytes([who, len(params) + 2, err]) + params
    pkt = b"\xff\xff" + body + bytes([~sum(body) & 0xFF])
    if kind == "corrupt":
        pkt = pkt[:-1] + bytes([pkt[-1] ^ 0x10])
    if kind == "short":
        pkt = pkt[: rng.randrange(1, len(pkt))]
    if kind == "none":
        pkt = b""
    if kind == "noise":
        pkt = bytes(rng.choice([0x00, 0xFF, 0x13]) for _ in range(rng.randrange(1, 4))) + pkt
    if kind == "other":  # another servo's answer, then (sometimes) the one asked for
        good = bytes([ident, n + 2, 0]) + bytes(n)
        pkt += (b"\xff\xff" + good + bytes([~sum(good) & 0xFF])) * rng.randrange(2)
    return pkt


def _outcome(fn: Callable[..., bytes], *args: object) -> object:
    """What ``fn(*args)`` returns, or the type and message of what it raises."""
    try:
        return fn(*args)
    except Exception as exc:
        return type(exc), str(exc)


@pytest.mark.parametrize("seed", range(2))
def test_the_clients_read_answers_what_the_parser_path_answers(seed: int) -> None:
    """``Bus.read_bytes`` takes the usual answer from the bytes; on every other answer
    (noise, another id, corrupt, short, error bits, wrong length, none, with retries) it
    returns or raises exactly what the parser alone gives."""
    rng = random.Random(seed)
    outcomes = set()
    for _ in range(120):
        ident, n = rng.choice([1, 7, 200]), rng.choice([1, 2, 4])
        retries = rng.choice([0, 1, 2])
        script = [_answer(rng, ident, n) for _ in range(retries + 1)]
        bus = Bus(_Script(script), retries=retries, latency=0.0)
        limit = bus.timeout_for(8, 6 + n)
        got = _outcome(bus.read_bytes, ident, 36, n)
        want = _outcome(_reference_read, _Script(script), ident, n, retries + 1, limit)
        assert got == want
        outcomes.add(type(got) if isinstance(got, bytes) else got[0])
    assert len(outcomes) >= 4  # answers, and timeouts, corrupt, servo and protocol errors
