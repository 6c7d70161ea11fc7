"""The pose exchange's packed frame (pose10): 10-bit words as a bit stream, its frames, their
budget (eq. 2.1's counting, from the encoder's lengths), the checksum and bad frames, the CM-5
endpoint and the client on it; a real-time answer on time whatever the CM-5's work took."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest

from bioloid.bus import BusServer, MemoryTransport, SerialTransport, budget
from bioloid.bus.cm5frames import (
    BAD_REQUEST,
    BOARD_MISSING,
    LIMP,
    MISSING_WORD,
    PACKED,
    POLL,
    SERVO_MISSING,
    SYNC,
    checksum,
    decode_pose_reply,
    encode_control_request,
    encode_pose_reply,
    encode_pose_request,
    pack_words,
    packed_size,
    pose_reply_size,
    pose_request_size,
    unpack_words,
)
from bioloid.bus.cm5pose import CM5PoseClient
from bioloid.bus.virtual import Reply
from bioloid.errors import BusTimeoutError, ChecksumError, InputError, ProtocolError
from bioloid.run.humanoid import humanoid_bus

N = 18


def _reference_pack(words: list[int]) -> bytes:
    """An independent packer: each word's 10 bits, least significant first, written into a
    string of bits, cut into bytes (bit 0 of a byte first)."""
    bits = "".join(format(w, "010b")[::-1] for w in words)
    bits += "0" * (-len(bits) % 8)
    return bytes(int(bits[k : k + 8][::-1], 2) for k in range(0, len(bits), 8))


@pytest.mark.parametrize("phase", range(4))
def test_every_10_bit_value_packs_and_unpacks_exactly(phase: int) -> None:
    # 10k mod 8 takes 4 values: each word value at each bit phase of the stream
    words = [0] * phase + list(range(1024))
    data = pack_words(words)
    assert data == _reference_pack(words)
    assert len(data) == packed_size(len(words)) == -(-10 * len(words) // 8)
    assert unpack_words(data, len(words)) == words


def test_packing_rejects_what_does_not_fit() -> None:
    with pytest.raises(InputError, match=r"word 2 must be 0\.\.1023 to pack in 10 bits, got 1024"):
        pack_words([0, 1, 1024])
    with pytest.raises(InputError, match="got -1"):
        pack_words([-1])
    with pytest.raises(ProtocolError, match="18 packed 10-bit words take 23 bytes, got 22"):
        unpack_words(bytes(22), 18)
    spare = bytearray(pack_words([1023] * 18))
    spare[-1] |= 0x10  # 180 bits in 23 bytes: the top 4 bits of the last byte are spare
    with pytest.raises(ProtocolError, match="spare bits set after 18 packed 10-bit words"):
        unpack_words(bytes(spare), 18)


def test_frame_sizes_and_the_budget_are_counted_from_the_encoder() -> None:
    goals = [512] * N
    req = encode_pose_request(goals, packed=True)
    req_s = encode_pose_request(goals, slopes=[32] * N, packed=True)
    ans = encode_pose_reply(0, goals, 0, 0, [0, 0, 0], packed=True)
    poll, limp = (encode_control_request(f, packed=True) for f in (POLL, LIMP))
    assert (len(req), len(req_s), len(ans), len(poll), len(limp)) == (27, 45, 33, 4, 4)
    assert pose_request_size(N, packed=True) == len(req)
    assert pose_request_size(N, True, True) == len(req_s)
    assert pose_reply_size(N, packed=True) == len(ans)
    # eq. 2.1: 10 bits a byte; one request ahead: the longer frame; waiting: both
    ahead = budget("cm5-pose10", 57600, N)
    assert ahead.bytes_per_cycle == len(ans)
    assert ahead.rate == pytest.approx(57600 / (10 * len(ans)), rel=1e-12)
    wait = budget("cm5-pose10", 57600, N, overlap=False)
    assert wait.bytes_per_cycle == len(req) + len(ans) == 60
    assert wait.rate == pytest.approx(96.0, rel=1e-12)
    assert wait.cycle_time == pytest.approx(10 * 60 / 57600)  # a round trip: 10.4 ms
    # so a loop that waits for each answer fits 50 Hz with half the period to spare, which
    # the word frame (90 bytes, 15.6 ms) does not
    assert wait.cycle_time < 0.55 * 0.02 < budget("cm5-pose", 57600, N, overlap=False).cycle_time
    slopes = budget("cm5-pose10", 57600, N, slopes=True, overlap=False)
    assert slopes.bytes_per_cycle == len(req_s) + len(ans)


def _values(rng: np.random.Generator) -> tuple[list[int], int, int, list[int]]:
    pos = rng.integers(0, 1024, N).tolist()
    roll, pitch = (int(v) | (0x400 if rng.random() < 0.5 else 0) for v in rng.integers(0, 279, 2))
    return pos, roll, pitch, rng.integers(-512, 512, 3).tolist()


def test_a_packed_answer_decodes_to_the_word_frames_reply() -> None:
    rng = np.random.default_rng(3)
    cases = [_values(rng) for _ in range(300)]
    cases += [([0] * N, 0x400 | 278, 278, [-512, -512, -512]), ([1023] * N, 0, 0, [511] * 3)]
    for pos, roll, pitch, accel in cases:
        words = decode_pose_reply(encode_pose_reply(0, pos, roll, pitch, accel), N)
        frame = encode_pose_reply(0, pos, roll, pitch, accel, packed=True)
        packed = decode_pose_reply(frame, N, packed=True)
        assert packed.positions == words.positions == tuple(pos)
        assert packed.gyro_counts == words.gyro_counts and packed.accel == words.accel
        assert packed.status == PACKED and frame[2] == PACKED


def test_every_single_bit_error_is_caught() -> None:
    frame = encode_pose_reply(0, list(range(500, 500 + N)), 0x400 | 3, 40, [-1, 2, 300], True)
    body = frame[2:-1]
    assert frame[:2] == SYNC and frame[-1] == checksum(body) == ~sum(body) & 0xFF
    for k in range(2, len(frame)):
        for b in range(8):
            bad = bytearray(frame)
            bad[k] ^= 1 << b
            with pytest.raises(ChecksumError, match="corrupt CM-5 pose answer"):
                decode_pose_reply(bytes(bad), N, packed=True)


def _recheck(frame: bytes | bytearray) -> bytes:
    """The same frame with its checksum made right again."""
    return bytes(frame[:-1]) + bytes([checksum(frame[2:-1])])


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda f: f[:-1], r"not a CM-5 packed \(10-bit\) pose answer of 18 servos \(33 bytes"),
        (lambda f: b"\xff\xfe" + f[2:], "not a CM-5 packed"),
        (
            lambda f: encode_pose_reply(0, [0] * N, 0, 0, [0] * 3),
            "not a CM-5 packed",
        ),  # a word frame's answer
        (
            lambda f: _recheck(bytes([*f[:2], f[2] & ~PACKED, *f[3:]])),
            r"status 0x00 is not that of a packed \(10-bit\) pose answer",
        ),
        (lambda f: _recheck(bytes([*f[:2], 0x30, *f[3:]])), "status 0x30 is not that of"),
        (lambda f: _recheck(bytes([*f[:-2], f[-2] | 0xC0, f[-1]])), "spare bits set"),
        (
            lambda f: encode_pose_reply(BAD_REQUEST, [0] * N, 0, 0, [0] * 3, True),
            "the request arrived corrupt",
        ),
        (
            lambda f: encode_pose_reply(0, [5, MISSING_WORD, *([5] * 16)], 0, 0, [0] * 3, True),
            r"servo slot\(s\) \[1\] did not answer",
        ),
        (
            lambda f: encode_pose_reply(0, [5] * N, MISSING_WORD, 0, [0] * 3, True),
            "the sensor board did not answer",
        ),
        (
            lambda f: encode_pose_reply(0, [5] * N, 0, 0, [512, 0, 0], True),
            r"the sensor board did not answer \(or read out of range\)",
        ),
    ],
)
def test_bad_packed_answers_are_one_line_errors(make: object, message: str) -> None:
    good = encode_pose_reply(0, [7] * N, 0, 0, [0, 0, 0], packed=True)
    with pytest.raises(ProtocolError, match=message) as err:
        decode_pose_reply(make(good), N, packed=True)  # type: ignore[operator]
    assert "\n" not in str(err.value)


def test_missing_devices_set_their_status_bits() -> None:
    servo = encode_pose_reply(0, [MISSING_WORD] + [5] * (N - 1), 0, 0, [0] * 3, packed=True)
    board = encode_pose_reply(0, [5] * N, 0, 0, [MISSING_WORD] * 3, packed=True)
    assert servo[2] == PACKED | SERVO_MISSING and board[2] == PACKED | BOARD_MISSING
    assert unpack_words(servo[3:-1], N + 5)[0] == 1023
    assert unpack_words(board[3:-1], N + 5)[N:] == [1023] * 5


def test_the_cm5_answers_each_request_in_its_own_frame_and_refuses_bad_ones() -> None:
    make, _, _, world = humanoid_bus("lockstep", period=0.02, seed=5, mode="cm5")
    ep = make()
    (poll,) = ep.feed(encode_control_request(POLL, packed=True))
    (word,) = ep.feed(encode_control_request(POLL))
    p, w = decode_pose_reply(poll.data, N, packed=True), decode_pose_reply(word.data, N)
    assert p.positions == w.positions == tuple(world.plant.present_ticks()[i] for i in range(1, 19))
    goals = [300 + 20 * k for k in range(N)]
    slopes = [2 ** (1 + k % 7) for k in range(N)]
    (r,) = ep.feed(encode_pose_request(goals, slopes=slopes, packed=True))
    assert len(r.data) == 33 and decode_pose_reply(r.data, N, packed=True).status == PACKED
    assert [s.get("goal_position") for s in world.servos] == goals
    assert [s.get("cw_compliance_slope") for s in world.servos] == slopes
    assert not world.held and len(world.samples) == 1
    # corrupt: a bad checksum, spare bits set under a good checksum, an unknown flag
    req = bytearray(encode_pose_request([600] * N, packed=True))
    bad_sum = bytes(req[:5]) + bytes([req[5] ^ 1]) + bytes(req[6:])
    spare = _recheck(bytes([*req[:-2], req[-2] | 0x80, req[-1]]))
    unknown = b"\xff\xff\x20" + bytes([checksum(b"\x20")])
    for frame in (bad_sum, spare, unknown):
        (r,) = ep.feed(frame)
        assert r.data[2] & BAD_REQUEST
        with pytest.raises(ProtocolError, match="arrived corrupt"):
            decode_pose_reply(r.data, N, packed=frame is not unknown)
    assert [s.get("goal_position") for s in world.servos] == goals and len(world.samples) == 1
    (r,) = ep.feed(encode_control_request(LIMP, packed=True))
    assert len(r.data) == 33 and all(s.get("torque_enable") == 0 for s in world.servos)


def test_the_client_resyncs_over_a_false_sync_inside_packed_data() -> None:
    ones = encode_pose_reply(0, [1023] * N, 0x400 | 200, 200, [511, 511, 511], packed=True)
    assert ones.find(SYNC, 1) > 0  # FF FF inside the data: a packed frame's false syncs
    good = encode_pose_reply(0, list(range(N)), 0, 0, [1, 2, 3], packed=True)
    corrupt = bytearray(ones)
    corrupt[9] ^= 0x04
    tr = MemoryTransport(ep := _Silent())  # type: ignore[arg-type]
    tr.inject(b"\x00\xff" + ones[5:] + bytes(corrupt) + ones[:20] + ones + good)
    client = CM5PoseClient(tr, N, latency=0.0, packed=True)
    assert client.receive() == decode_pose_reply(ones, N, packed=True)
    assert client.receive() == decode_pose_reply(good, N, packed=True)
    assert client.resyncs >= 3 and ep.fed == b""
    with pytest.raises(BusTimeoutError, match=r"no complete CM-5 packed \(10-bit\) pose answer"):
        client.receive()
    client.send_pose([1] * N)
    client.send_poll()
    client.send_limp()
    assert [len(f) for f in _split(ep.fed)] == [27, 4, 4]
    assert all(f[2] & PACKED for f in _split(ep.fed))


class _Silent:
    """An endpoint that records what it is sent and never answers."""

    def __init__(self) -> None:
        self.fed = b""

    def feed(self, data: bytes) -> list[object]:
        self.fed += data
        return []

    def expire(self) -> list[object]:
        return []


def _split(stream: bytes) -> list[bytes]:
    out, k = [], 0
    while k < len(stream):
        size = 4 if stream[k + 2] & (POLL | LIMP) else pose_request_size(N, packed=True)
        out.append(stream[k : k + size])
        k += size
    return out


class _SlowCM5:
    """An endpoint that answers each 10-byte request with 10 bytes after ``work`` seconds of
    its own (a CM-5 whose physics takes time)."""

    def __init__(self, work: float) -> None:
        self.work = work
        self.buf = b""

    def feed(self, data: bytes) -> list[Reply]:
        self.buf += data
        out = []
        while len(self.buf) >= 10:
            self.buf = self.buf[10:]
            time.sleep(self.work)
            out.append(Reply(b"\x55" * 10, 0.0))
        return out

    def expire(self) -> list[Reply]:
        return []


@pytest.mark.serial
def test_a_realtime_answer_leaves_at_its_line_time_whatever_the_endpoint_took(
    tmp_path: Path,
) -> None:
    """At 5000 baud the 10-byte request and the 10-byte answer take 20 ms each: the answer is
    due 40 ms after the request, and an endpoint that works 30 ms of it does not delay it (the
    server used to wait the 40 ms after the work: 70 ms)."""
    server = BusServer(
        lambda: _SlowCM5(0.03), baud=5000, realtime=True, full_duplex=True, idle=0.5
    )  # the line's idle timeout (0.5 s) does not wake the server in between
    trips: list[float] = []

    def client() -> None:
        tr = SerialTransport(str(tmp_path / "cm5"), 5000)
        try:
            for _ in range(5):
                t = time.monotonic()
                tr.write(b"\xaa" * 10)
                assert len(tr.read(10, 1.0)) == 10
                trips.append(time.monotonic() - t)
        finally:
            tr.close()
            server.stop()

    thread = threading.Thread(target=client, daemon=True)
    server.serve_pty(tmp_path / "cm5", lambda name: thread.start())
    thread.join(5)
    assert len(trips) == 5
    assert 0.040 <= float(np.median(trips)) < 0.055, trips
