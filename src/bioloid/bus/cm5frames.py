"""The frames of the CM-5's pose exchange as bytes (:mod:`bioloid.bus.cm5pose` describes the
exchange): the word frame (``pose``) and the packed 10-bit frame (``pose10``), their sizes,
encoders and decoders, in the registers' units (ticks, counts: the protocol's edge).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from bioloid import units
from bioloid.bus.cm5 import SYNC
from bioloid.errors import ChecksumError, InputError, ProtocolError
from bioloid.protocol.packet import checksum  # Protocol 1.0's, over the bytes after the sync

TORQUE, SLOPES, POLL, LIMP, PACKED = 0x01, 0x02, 0x04, 0x08, 0x10
SERVO_MISSING, BOARD_MISSING, BAD_REQUEST = 0x01, 0x02, 0x04
MISSING_WORD = 0x07FF
"""A word the CM-5 could not read (a servo or the board did not answer)."""
PACKED_MISSING = 0x3FF
"""The same in a packed frame (with the status bit that says which)."""
ACCEL_OFFSET = 512
"""Added to the accelerometer's int16 counts on the wire (0..1023 for the 10-bit part); in a
packed frame to the gyros' signed counts too."""
WORD_BITS = 10
IMU_WORDS = 5

IMU_ADDRESS = 26
"""The sensor board's IMU block read by the CM-5 every cycle: 26..39."""
IMU_LENGTH = 14
ACCEL_X, ACCEL_Y, ACCEL_Z, ROLL_RATE, PITCH_RATE = 26, 28, 30, 32, 38
"""The humanoid board's registers: accelerometer x, y, z (int16 counts), torso roll rate
(about x) and pitch rate (about z) (sign-magnitude KRG-3 counts)."""

GOAL_ADDRESS, SLOPE_ADDRESS, TORQUE_ADDRESS, PRESENT_ADDRESS = 30, 28, 24, 36


def packed_size(n_words: int) -> int:
    """Bytes of ``n_words`` 10-bit words packed (the last byte's spare bits zero)."""
    return -(-WORD_BITS * n_words // 8)


def pose_request_size(n_servos: int, slopes: bool = False, packed: bool = False) -> int:
    """Bytes of a pose request for ``n_servos`` (sync, flags, goals, [slopes], checksum)."""
    goals = packed_size(n_servos) if packed else 2 * n_servos
    return 4 + goals + (n_servos if slopes else 0)


def pose_reply_size(n_servos: int, packed: bool = False) -> int:
    """Bytes of the CM-5's answer: sync, status, N positions, 5 IMU words, checksum."""
    n = n_servos + IMU_WORDS
    return 4 + (packed_size(n) if packed else 2 * n)


def pack_words(words: Sequence[int]) -> bytes:
    """10-bit words as a little-endian bit stream (word k in bits 10k..10k+9).

    Raises
    ------
    InputError
        A word outside 0..1023.
    """
    v = 0
    for k, w in enumerate(words):
        if not isinstance(w, int) or isinstance(w, bool) or not 0 <= w <= PACKED_MISSING:
            raise InputError(f"word {k} must be 0..1023 to pack in 10 bits, got {w!r}")
        v |= w << (WORD_BITS * k)
    return v.to_bytes(packed_size(len(words)), "little")


def unpack_words(data: bytes | bytearray, n_words: int) -> list[int]:
    """The ``n_words`` 10-bit words of :func:`pack_words`'s bytes.

    Raises
    ------
    ProtocolError
        Not ``packed_size(n_words)`` bytes, or spare bits set (not a packed frame).
    """
    if len(data) != packed_size(n_words):
        raise ProtocolError(
            f"{n_words} packed 10-bit words take {packed_size(n_words)} bytes, got {len(data)}"
        )
    v = int.from_bytes(data, "little")
    if v >> (WORD_BITS * n_words):
        raise ProtocolError(f"spare bits set after {n_words} packed 10-bit words: {data.hex(' ')}")
    return [(v >> (WORD_BITS * k)) & PACKED_MISSING for k in range(n_words)]


def _frame(body: bytes | bytearray) -> bytes:
    return SYNC + bytes(body) + bytes([checksum(body)])


def encode_pose_request(
    goals: Sequence[int],
    *,
    torque: bool = True,
    slopes: Sequence[int] | None = None,
    packed: bool = False,
) -> bytes:
    """A pose request: ``goals`` (ticks, slot order), Torque Enable, optional slopes (1..254);
    ``packed``: the 10-bit frame.

    Raises
    ------
    InputError
        A goal outside 0..1023, a slope outside 1..254, or a slope count unlike the goals'.
    """
    if not goals:
        raise InputError("a pose request needs at least one goal")
    flags = (TORQUE if torque else 0) | (SLOPES if slopes is not None else 0)
    body = bytearray([flags | (PACKED if packed else 0)])
    for k, g in enumerate(goals):
        if not isinstance(g, int) or isinstance(g, bool) or not 0 <= g <= 1023:
            raise InputError(f"goal {k} must be 0..1023 ticks, got {g!r}")
        if not packed:
            body += g.to_bytes(2, "little")
    if packed:
        body += pack_words(goals)
    if slopes is not None:
        if len(slopes) != len(goals):
            raise InputError(f"expected {len(goals)} slopes (one a goal), got {len(slopes)}")
        for k, s in enumerate(slopes):
            if not isinstance(s, int) or isinstance(s, bool) or not 1 <= s <= 254:
                raise InputError(f"slope {k} must be 1..254 ticks, got {s!r}")
        body += bytes(slopes)
    return _frame(body)


def encode_control_request(flags: int, packed: bool = False) -> bytes:
    """A 4-byte request without goals: :data:`POLL` or :data:`LIMP` (``packed``: answered in
    the packed frame)."""
    if flags not in (POLL, LIMP):
        raise InputError(f"a request without goals is POLL (4) or LIMP (8), got {flags!r}")
    return _frame(bytes([flags | (PACKED if packed else 0)]))


@dataclass(frozen=True)
class PoseReply:
    """One answer of the CM-5, in the registers' units.

    Attributes
    ----------
    status
        The status byte (:data:`SERVO_MISSING`, :data:`BOARD_MISSING`, :data:`BAD_REQUEST`).
    positions
        Present Position of each servo (ticks), slot order.
    roll, pitch
        The board's rate registers (sign-magnitude counts, as read).
    accel
        The accelerometer's counts (x, y, z, signed).
    """

    status: int
    positions: tuple[int, ...]
    roll: int
    pitch: int
    accel: tuple[int, int, int]

    @property
    def gyro_counts(self) -> tuple[int, int]:
        """The roll (about x) and pitch (about z) rates in signed counts."""
        return units.decode_signed(self.roll), units.decode_signed(self.pitch)


def _packed_reply(status: int, positions: Sequence[int], imu: Sequence[int]) -> bytes:
    """The packed answer: ``imu`` the five signed counts (``MISSING_WORD`` if unread)."""
    pos = [PACKED_MISSING if w == MISSING_WORD else int(w) for w in positions]
    if MISSING_WORD in positions:
        status |= SERVO_MISSING
    words = [int(c) + ACCEL_OFFSET if c != MISSING_WORD else -1 for c in imu]
    if any(not 0 <= w <= PACKED_MISSING for w in words):
        status |= BOARD_MISSING
        words = [PACKED_MISSING] * IMU_WORDS
    return _frame(bytes([status | PACKED]) + pack_words(pos + words))


def encode_pose_reply(
    status: int,
    positions: Sequence[int],
    roll: int,
    pitch: int,
    accel: Sequence[int],
    packed: bool = False,
) -> bytes:
    """The CM-5's answer (``MISSING_WORD`` for what could not be read): ``roll`` and ``pitch``
    the board's sign-magnitude registers, ``accel`` its signed counts; ``packed``: the 10-bit
    frame (a count outside −512..511 reads as the board missing)."""
    if packed:
        gyro = [
            MISSING_WORD if w == MISSING_WORD else units.decode_signed(w) for w in (roll, pitch)
        ]
        return _packed_reply(status, positions, [*gyro, *accel])
    body = bytearray([status])
    for w in positions:
        body += int(w).to_bytes(2, "little")
    body += int(roll).to_bytes(2, "little") + int(pitch).to_bytes(2, "little")
    for a in accel:
        w = int(a) + ACCEL_OFFSET if a != MISSING_WORD else MISSING_WORD
        body += (w if 0 <= w <= 1023 else MISSING_WORD).to_bytes(2, "little")
    return _frame(body)


def decode_pose_reply(frame: bytes, n_servos: int, packed: bool = False) -> PoseReply:
    """Decode one whole answer (sync included); ``packed``: the 10-bit frame.

    Raises
    ------
    ChecksumError
        The checksum does not match.
    ProtocolError
        Wrong length, sync or frame (a packed answer where the word frame was asked, or the
        other way round), a request the CM-5 refused, a servo or the board that did not
        answer.
    """
    what = "packed (10-bit) " if packed else ""
    if len(frame) != pose_reply_size(n_servos, packed) or frame[:2] != SYNC:
        raise ProtocolError(
            f"not a CM-5 {what}pose answer of {n_servos} servos "
            f"({pose_reply_size(n_servos, packed)} bytes from FF FF): {frame.hex(' ')}"
        )
    body = frame[2:-1]
    if checksum(body) != frame[-1]:
        raise ChecksumError(f"corrupt CM-5 pose answer: {frame.hex(' ')}")
    status = body[0]
    if status & ~0x1F or bool(status & PACKED) != packed:
        raise ProtocolError(
            f"CM-5 relay: status 0x{status:02X} is not that of a {what or 'word '}pose answer"
        )
    if status & BAD_REQUEST:
        raise ProtocolError("CM-5 relay: the request arrived corrupt (nothing was written)")
    if packed:
        words = unpack_words(body[1:], n_servos + IMU_WORDS)
        missing = PACKED_MISSING
    else:
        words = [body[k] | body[k + 1] << 8 for k in range(1, len(body), 2)]
        missing = MISSING_WORD
    bad = [k for k, w in enumerate(words[:n_servos]) if w == missing]
    if status & SERVO_MISSING or (bad and not packed):
        raise ProtocolError(f"CM-5 relay: servo slot(s) {bad} did not answer")
    if status & BOARD_MISSING or (not packed and MISSING_WORD in words[n_servos:]):
        raise ProtocolError("CM-5 relay: the sensor board did not answer (or read out of range)")
    pos = tuple(words[:n_servos])
    roll, pitch, ax, ay, az = words[n_servos:]
    if packed:
        roll, pitch = (units.encode_signed(w - ACCEL_OFFSET) for w in (roll, pitch))
    return PoseReply(
        status, pos, roll, pitch, (ax - ACCEL_OFFSET, ay - ACCEL_OFFSET, az - ACCEL_OFFSET)
    )


__all__ = [
    "ACCEL_OFFSET",
    "ACCEL_X",
    "ACCEL_Y",
    "ACCEL_Z",
    "BAD_REQUEST",
    "BOARD_MISSING",
    "GOAL_ADDRESS",
    "IMU_ADDRESS",
    "IMU_LENGTH",
    "IMU_WORDS",
    "LIMP",
    "MISSING_WORD",
    "PACKED",
    "PACKED_MISSING",
    "PITCH_RATE",
    "POLL",
    "PRESENT_ADDRESS",
    "ROLL_RATE",
    "SERVO_MISSING",
    "SLOPES",
    "SLOPE_ADDRESS",
    "SYNC",
    "TORQUE",
    "TORQUE_ADDRESS",
    "WORD_BITS",
    "PoseReply",
    "checksum",
    "decode_pose_reply",
    "encode_control_request",
    "encode_pose_reply",
    "encode_pose_request",
    "pack_words",
    "packed_size",
    "pose_reply_size",
    "pose_request_size",
    "unpack_words",
]
