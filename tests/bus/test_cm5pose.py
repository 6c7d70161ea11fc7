"""The CM-5's pose exchange: its frames as bytes, their budget (eq. 2.1's counting), resync."""

from __future__ import annotations

import numpy as np
import pytest

from bioloid.bus import MemoryTransport, budget
from bioloid.bus.cm5pose import (
    BAD_REQUEST,
    LIMP,
    POLL,
    SYNC,
    CM5PoseClient,
    decode_pose_reply,
    encode_control_request,
    encode_pose_reply,
    encode_pose_request,
    pose_reply_size,
    pose_request_size,
)
from bioloid.errors import BusTimeoutError, ChecksumError, InputError, ProtocolError
from bioloid.protocol.packet import InstructionPacket, StatusPacket

N = 18


def _reply(rng: np.random.Generator) -> bytes:
    pos = rng.integers(0, 1024, N).tolist()
    roll, pitch = (int(v) | (0x400 if rng.random() < 0.5 else 0) for v in rng.integers(0, 279, 2))
    return encode_pose_reply(0, pos, roll, pitch, rng.integers(-512, 512, 3).tolist())


def test_frame_sizes_and_the_budget_are_counted_from_the_encoder() -> None:
    goals = [512] * N
    req = encode_pose_request(goals)
    req_s = encode_pose_request(goals, slopes=[32] * N)
    ans = encode_pose_reply(0, goals, 0, 0, [0, 0, 0])
    assert (len(req), len(req_s), len(ans)) == (40, 58, 50)
    assert (pose_request_size(N), pose_request_size(N, True), pose_reply_size(N)) == (40, 58, 50)
    assert len(encode_control_request(POLL)) == len(encode_control_request(LIMP)) == 4
    # eq. 2.1: 10 bits a byte, full duplex, one request ahead: the longer frame per cycle
    b = budget("cm5-pose", 57600, N)
    assert b.bytes_per_cycle == len(ans)
    assert b.rate == pytest.approx(57600 / (10 * len(ans)), rel=1e-12) == 115.2
    # a loop that waits for each answer pays both frames
    wait = budget("cm5-pose", 57600, N, overlap=False)
    assert wait.bytes_per_cycle == len(req) + len(ans)
    assert wait.rate == pytest.approx(64.0, rel=1e-12)
    # slopes in every request: the request becomes the longer frame
    assert budget("cm5-pose", 57600, N, slopes=True).bytes_per_cycle == len(req_s)
    assert budget("cm5-pose", 57600, N, slopes=True, overlap=False).rate > 50
    # against the thesis's relay, 18 exchanges for the same 18 goals: 8.4 Hz
    assert budget("cm5", 57600, N).rate / N < 8.5


def test_pc_on_the_1mbps_bus_pose_budget_equals_the_packets() -> None:
    sync = InstructionPacket.sync_write(30, 2, {i: b"\x00\x02" for i in range(1, N + 1)})
    reads = N * (
        len(InstructionPacket.read(1, 36, 2).encode()) + len(StatusPacket(1, 0, b"..").encode())
    )
    imu = len(InstructionPacket.read(100, 26, 14).encode()) + len(
        StatusPacket(100, 0, bytes(14)).encode()
    )
    wire = len(sync.encode()) + reads + imu
    b = budget("pose", 1_000_000, N)
    assert b.bytes_per_cycle == wire == 378
    assert b.rate == pytest.approx(1e6 / (10 * wire))
    factory = budget("pose", 1_000_000, N, return_delay=500e-6)
    assert 1 / factory.rate == pytest.approx(10 * wire / 1e6 + (N + 1) * 500e-6)


def test_sync_occurs_only_at_the_start_of_a_frame() -> None:
    rng = np.random.default_rng(0)
    extremes = [
        encode_pose_request([1023] * N, slopes=[254] * N),
        encode_pose_request([0] * N, torque=False),
        encode_pose_reply(0x07, [0x7FF] * N, 0x7FF, 0x7FF, [0x7FF] * 3),
        encode_pose_reply(0, [1023] * N, 0x400 | 278, 278, [-512, 511, -1]),
    ]
    frames = extremes + [_reply(rng) for _ in range(500)]
    frames += [
        encode_pose_request(
            rng.integers(0, 1024, N).tolist(), slopes=rng.integers(1, 255, N).tolist()
        )
        for _ in range(500)
    ]
    for f in frames:
        assert f[:2] == SYNC and f.find(SYNC, 1) == -1, f.hex(" ")


def test_reply_round_trip_and_its_errors() -> None:
    frame = encode_pose_reply(0, list(range(100, 100 + N)), 0x400 | 7, 12, [-300, 256, 511])
    r = decode_pose_reply(frame, N)
    assert r.positions == tuple(range(100, 100 + N))
    assert r.gyro_counts == (-7, 12) and r.accel == (-300, 256, 511)
    bad = bytearray(frame)
    bad[10] ^= 0x01
    with pytest.raises(ChecksumError, match="corrupt CM-5 pose answer"):
        decode_pose_reply(bytes(bad), N)
    with pytest.raises(ProtocolError, match="request arrived corrupt"):
        decode_pose_reply(encode_pose_reply(BAD_REQUEST, [0] * N, 0, 0, [0] * 3), N)
    missing = encode_pose_reply(1, [5, 0x7FF, *([5] * (N - 2))], 0, 0, [0] * 3)
    with pytest.raises(ProtocolError, match=r"slot\(s\) \[1\] did not answer"):
        decode_pose_reply(missing, N)
    with pytest.raises(InputError, match=r"goal 3 must be 0\.\.1023 ticks, got 1024"):
        encode_pose_request([0, 0, 0, 1024] + [0] * (N - 4))
    with pytest.raises(InputError, match=r"slope 0 must be 1\.\.254 ticks, got 255"):
        encode_pose_request([0] * N, slopes=[255] + [1] * (N - 1))


class _Replay:
    """An endpoint that answers every write with the bytes it is given (noise, frames)."""

    def __init__(self, chunks: list[bytes]) -> None:
        self.chunks = chunks

    def feed(self, data: bytes) -> list[object]:
        return []

    def expire(self) -> list[object]:
        return []


def test_client_resyncs_over_noise_and_a_corrupt_answer() -> None:
    rng = np.random.default_rng(1)
    good = _reply(rng)
    corrupt = bytearray(_reply(rng))
    corrupt[7] ^= 0x10
    tr = MemoryTransport(_Replay([]))  # type: ignore[arg-type]
    tr.inject(b"\x12\xff\x00" + bytes(corrupt[:20]) + b"\xff" + bytes(corrupt) + good)
    client = CM5PoseClient(tr, N, latency=0.0)
    assert client.receive() == decode_pose_reply(good, N)
    assert client.resyncs >= 2
    with pytest.raises(BusTimeoutError, match=r"no complete CM-5 pose answer \(50 B\)"):
        client.receive()
