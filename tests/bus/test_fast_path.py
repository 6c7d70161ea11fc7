"""The endpoint's fast path (whole packets dispatched from the bytes, a READ answered by
``VirtualAX12.read_reply``) answers exactly what the parser and the packet objects answer,
on random streams of requests, noise, corrupt packets and arbitrary chunking."""

from __future__ import annotations

import random

import pytest

from bioloid.bus import DynamixelEndpoint, Reply, VirtualAX12, VirtualBus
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
