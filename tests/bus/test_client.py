"""The client: timeouts from the baud rate, bounded retries, typed errors, resync on noise."""

from __future__ import annotations

import pytest

from bioloid.bus import Bus, DynamixelEndpoint, MemoryTransport, VirtualAX12, VirtualBus
from bioloid.bus.client import MAX_RETURN_DELAY
from bioloid.errors import BusTimeoutError, ChecksumError, InputError, ServoError
from bioloid.protocol import InstructionPacket, StatusPacket
from bioloid.servo.simple import SimpleServo

#: times real I/O or the wall clock: `make test` runs it alone, after the parallel pass
pytestmark = pytest.mark.serial


class Flaky:
    """An endpoint that swallows the first ``drop`` packets, or corrupts their answers."""

    def __init__(self, inner: DynamixelEndpoint, drop: int = 0, corrupt: int = 0) -> None:
        self.inner, self.drop, self.corrupt = inner, drop, corrupt

    def feed(self, data: bytes) -> list[object]:
        out = self.inner.feed(data)
        if self.drop:
            self.drop -= 1
            return []
        if self.corrupt and out:
            self.corrupt -= 1
            r = out[0]
            bad = bytearray(r.data)  # type: ignore[attr-defined]
            bad[-1] ^= 0xFF
            return [type(r)(bytes(bad), 0.0)]  # type: ignore[attr-defined]
        return list(out)

    def expire(self) -> list[object]:
        return list(self.inner.expire())


def make(drop: int = 0, corrupt: int = 0, retries: int = 2) -> tuple[Bus, Flaky]:
    vb = VirtualBus([VirtualAX12(1, SimpleServo())], clock="lockstep")
    ep = Flaky(DynamixelEndpoint(vb), drop, corrupt)
    return Bus(MemoryTransport(ep), retries=retries), ep


def test_timeout_follows_the_baud_rate() -> None:
    fast = Bus(MemoryTransport(DynamixelEndpoint(VirtualBus())), baud=1_000_000, latency=0.0)
    slow = Bus(MemoryTransport(DynamixelEndpoint(VirtualBus())), baud=57600, latency=0.0)
    # READ of 2 bytes: 8 bytes out, 8 back, 10 bits each
    assert fast.timeout_for(8, 8) == pytest.approx(160e-6 + MAX_RETURN_DELAY)
    assert slow.timeout_for(8, 8) == pytest.approx(160 / 57600 + MAX_RETURN_DELAY)


def test_retries_are_bounded_and_counted() -> None:
    bus, _ = make(drop=2, retries=2)
    assert bus.read_raw(1, "model_number") == 12
    assert bus.stats.retries == 2 and bus.stats.timeouts == 2
    bus, _ = make(drop=3, retries=2)
    with pytest.raises(BusTimeoutError, match="3 tries"):
        bus.ping(1)
    assert bus.stats.transactions == 3


def test_corrupt_answers_are_retried_then_raised() -> None:
    bus, _ = make(corrupt=1, retries=1)
    assert bus.ping(1) == 0
    bus, _ = make(corrupt=5, retries=1)
    with pytest.raises(ChecksumError):
        bus.ping(1)


def test_servo_errors_are_not_retried_and_carry_the_bits() -> None:
    bus, _ = make()
    with pytest.raises(ServoError) as ei:
        bus.write_bytes(1, 30, (2000).to_bytes(2, "little"))
    assert ei.value.error == 0x08 and ei.value.servo_id == 1
    assert bus.stats.retries == 0


def test_noise_before_the_answer_is_skipped() -> None:
    vb = VirtualBus([VirtualAX12(1, SimpleServo())], clock="lockstep")
    tr = MemoryTransport(DynamixelEndpoint(vb))

    class Noisy:
        def write(self, data: bytes) -> None:
            tr.write(data)
            tr._rx[:0] = b"\x00\xff\x13\xff" + StatusPacket(7, 0).encode()  # junk + another id

        def read(self, n: int, timeout: float) -> bytes:
            return tr.read(n, timeout)

        def reset_input_buffer(self) -> None:
            tr.reset_input_buffer()

        def close(self) -> None:
            tr.close()

    bus = Bus(Noisy(), retries=0)
    assert bus.read_raw(1, "present_position") == 512


def test_si_and_raw_writes_are_checked_before_sending() -> None:
    bus, _ = make()
    with pytest.raises(InputError, match="outside the AX-12 range"):
        bus.write(1, "goal_position", 3.0)
    with pytest.raises(InputError, match="read-only"):
        bus.write_raw(1, "present_position", 10)
    with pytest.raises(InputError, match="servo id"):
        bus.ping(300)
    with pytest.raises(InputError, match="broadcast packet gets no answer"):
        bus.transact(InstructionPacket.ping(0xFE))
    bus.write(1, "goal_position", 0.5)
    assert bus.read(1, "goal_position") == pytest.approx(0.5, abs=0.003)


def test_broadcast_write_reaches_every_servo_and_gets_no_answer() -> None:
    vb = VirtualBus([VirtualAX12(i, SimpleServo()) for i in (1, 2, 3)], clock="lockstep")
    tr = MemoryTransport(DynamixelEndpoint(vb))
    bus = Bus(tr)
    bus.broadcast_write("led", 1, raw=True)
    assert tr.read(100, 0.0) == b""
    assert [bus.read_raw(i, "led") for i in (1, 2, 3)] == [1, 1, 1]


def test_public_api_resolves() -> None:
    import bioloid.bus
    import bioloid.protocol

    for mod in (bioloid.bus, bioloid.protocol):
        assert all(hasattr(mod, name) for name in mod.__all__)
