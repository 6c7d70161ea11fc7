"""The humanoid's CM-5 exchange: a whole pose out, every position and the IMU back, per cycle.

The thesis's relay (:mod:`bioloid.bus.cm5`) carries one goal a 2-byte request, so a page of
18 goals costs 18 exchanges (8.4 Hz at 57600 baud). The thesis wrote its own CM-5 firmware;
this is one more exchange for that firmware, ours, sized for closed-loop walking.

Request, PC → CM-5 (``4 + 2N`` bytes, ``4 + 3N`` with slopes; N = 18: 40 or 58)::

    FF FF  flags  [goal_1 lo hi ... goal_N lo hi]  [slope_1 ... slope_N]  checksum

``flags``: bit 0 ``TORQUE`` (the Torque Enable every servo gets), bit 1 ``SLOPES`` (N
compliance-slope bytes follow the goals, both directions, 1..254), bit 2 ``POLL`` (no goals:
nothing is written, the state is read and answered), bit 3 ``LIMP`` (no goals: Torque Enable
= 0 on every servo, then the answer). ``POLL`` and ``LIMP`` requests are 4 bytes. Goals are
ticks 0..1023 (high byte at most 0x03), slopes at most 0xFE and ``flags`` at most 0x0F, so
``FF FF`` occurs only as the sync (a checksum of 0xFF before the next sync gives ``FF FF FF``:
the sync is the last two). ``checksum = ~(flags + data bytes) & 0xFF``, as Protocol 1.0's.

What the CM-5 does on its 1 Mbps Dynamixel bus, in this order: a pose request: a broadcast
WRITE of Torque Enable = ``TORQUE``, one SYNC WRITE of the N goals (2 bytes at 30) or, with
``SLOPES``, of slope, slope, goal (4 bytes at 28: the slopes take effect with the goals);
``LIMP``: a broadcast WRITE of Torque Enable = 0; every request: a READ of each servo's
Present Position (2 bytes at 36) and one READ of the sensor board's IMU block
(:data:`IMU_LENGTH` bytes at :data:`IMU_ADDRESS`). A request with a bad checksum writes
nothing and is answered with ``BAD_REQUEST`` set. So the answer to a pose is the state after
its goals took effect: the state one period later on a lockstep bus.

Answer, CM-5 → PC (``2N + 14`` bytes; N = 18: 50)::

    FF FF  status  pos_1 lo hi ... pos_N lo hi  roll lo hi  pitch lo hi  ax lo hi  ay lo hi
    az lo hi  checksum

``status``: bit 0 ``SERVO_MISSING`` (a servo did not answer: its position reads ``FF 07``),
bit 1 ``BOARD_MISSING`` (the IMU words read ``FF 07``), bit 2 ``BAD_REQUEST``. Positions are
Present Position ticks; ``roll`` and ``pitch`` the KRG-3 rates as the board's registers
carry them (sign-magnitude counts, bit 10 negative); the accelerometer's int16 counts are
sent offset by 512 (the ±2 g 10-bit part reads −512..511, sent 0..1023), so every data word's
high byte is at most 0x07 and ``FF FF`` is again only the sync.

The packed frame (``pose10``): flags bit 4 ``PACKED`` asks for the same exchange with every
word packed into 10 bits, a little-endian bit stream (word k in bits 10k..10k+9, the last
byte's spare bits zero): a request of ``4 + ceil(10N / 8)`` bytes (N = 18: 27; the slopes,
if any, follow as N bytes: 45), an answer of ``4 + ceil(10(N + 5) / 8)`` bytes (33)::

    FF FF  flags|10  goal_1 ... goal_N (10 bits each)  [slope_1 ... slope_N]  checksum
    FF FF  status|10  pos_1 ... pos_N  roll  pitch  ax  ay  az (10 bits each)  checksum

The IMU words are the signed counts offset by 512 (the gyros' ±278 counts and the ±2 g
part's −512..511 fit); a word the CM-5 could not read (a servo, the board, or a count outside
−512..511) reads 1023, with its status bit set. ``POLL | PACKED`` and ``LIMP | PACKED`` are
the 4-byte requests whose answer is packed; a request is answered in its own frame. In a
packed frame ``FF FF`` may occur inside the data (a run of ones), so a receiver that lost
the frame resynchronises on a sync whose flags or status byte is valid and whose checksum
holds; the stream in step (one answer per request) always starts at a sync.

Budget (eq. 2.1's counting, :func:`bioloid.bus.budget`, exchanges ``cm5-pose`` and
``cm5-pose10``): RS-232 is full duplex, so with one request kept ahead a cycle costs the
longer of the two frames, the 50-byte answer: 57600 / 500 = 115.2 Hz (58-byte requests with
slopes: 99.3 Hz). A closed loop that waits for each answer before it sends pays both: 90
bytes, 64.0 Hz (108 with slopes: 53.3 Hz). Packed: 33 bytes ahead, 174.5 Hz; 27 + 33 = 60
bytes waiting, 96.0 Hz (10.4 ms of line time a round trip). The CM-5's own 1 Mbps traffic
(378 bytes, 3.8 ms with Return Delay 0) is not charged, as eq. 2.1 does not charge it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence

from bioloid import units
from bioloid.bus.cm5 import read_data
from bioloid.bus.cm5frames import (
    ACCEL_X,
    ACCEL_Y,
    ACCEL_Z,
    BAD_REQUEST,
    BOARD_MISSING,
    GOAL_ADDRESS,
    IMU_ADDRESS,
    IMU_LENGTH,
    LIMP,
    MISSING_WORD,
    PACKED,
    PITCH_RATE,
    POLL,
    PRESENT_ADDRESS,
    ROLL_RATE,
    SERVO_MISSING,
    SLOPE_ADDRESS,
    SLOPES,
    SYNC,
    TORQUE,
    TORQUE_ADDRESS,
    PoseReply,
    checksum,
    decode_pose_reply,
    encode_control_request,
    encode_pose_reply,
    encode_pose_request,
    packed_size,
    pose_reply_size,
    pose_request_size,
    unpack_words,
)
from bioloid.bus.transport import Transport
from bioloid.bus.virtual import Reply, VirtualBus
from bioloid.errors import BusTimeoutError, ChecksumError, InputError, ProtocolError
from bioloid.protocol.packet import BROADCAST_ID, InstructionPacket


class CM5PoseEndpoint:
    """The CM-5 running the pose exchange, in front of a :class:`VirtualBus`.

    Served by ``bioloid bus serve --mode cm5 --exchange pose`` (with ``--robot humanoid
    --physics mujoco``: the simulated body).

    Parameters
    ----------
    bus
        The servos and the sensor board.
    ids
        The servos, in slot order.
    board_id
        The sensor board's id.
    after_sync_write
        Called after each SYNC WRITE of goals (the physics world: let go, and on a lockstep
        bus advance one period), before the reads.
    """

    def __init__(
        self,
        bus: VirtualBus,
        ids: Sequence[int],
        board_id: int = 100,
        after_sync_write: Callable[[], None] | None = None,
    ) -> None:
        if not ids:
            raise InputError("the CM-5 relay needs at least one servo id")
        self.bus = bus
        self.ids = list(ids)
        self.board_id = board_id
        self.after_sync_write = after_sync_write
        self._n = len(self.ids)
        self._buf = bytearray()

    def _read(self, ident: int, address: int, length: int) -> bytes | None:
        return read_data(self.bus, ident, address, length)

    def _torque(self, on: bool) -> None:
        self.bus.handle(InstructionPacket.write(BROADCAST_ID, TORQUE_ADDRESS, bytes([int(on)])))

    def _pose(self, flags: int, data: bytes) -> None:
        n = self._n
        if flags & PACKED:
            nb = packed_size(n)
            goals = [w.to_bytes(2, "little") for w in unpack_words(data[:nb], n)]
        else:
            nb = 2 * n
            goals = [data[2 * k : 2 * k + 2] for k in range(n)]
        self._torque(bool(flags & TORQUE))
        per: Mapping[int, bytes]
        if flags & SLOPES:
            slopes = data[nb:]
            per = {i: bytes([slopes[k], slopes[k]]) + goals[k] for k, i in enumerate(self.ids)}
            self.bus.handle(InstructionPacket.sync_write(SLOPE_ADDRESS, 4, dict(per)))
        else:
            per = dict(zip(self.ids, goals, strict=True))
            self.bus.handle(InstructionPacket.sync_write(GOAL_ADDRESS, 2, dict(per)))
        if self.after_sync_write is not None:
            self.after_sync_write()

    def _answer(self, status: int, packed: bool) -> Reply:
        pos = []
        for ident in self.ids:
            raw = self._read(ident, PRESENT_ADDRESS, 2)
            if raw is None:
                status |= SERVO_MISSING
                pos.append(MISSING_WORD)
            else:
                pos.append(raw[0] | raw[1] << 8)
        imu = self._read(self.board_id, IMU_ADDRESS, IMU_LENGTH)
        if imu is None:
            status |= BOARD_MISSING
            roll = pitch = MISSING_WORD
            accel = [MISSING_WORD] * 3
        else:

            def word(addr: int) -> int:
                k = addr - IMU_ADDRESS
                return imu[k] | imu[k + 1] << 8

            roll, pitch = word(ROLL_RATE), word(PITCH_RATE)
            accel = [
                int.from_bytes(imu[a - IMU_ADDRESS : a - IMU_ADDRESS + 2], "little", signed=True)
                for a in (ACCEL_X, ACCEL_Y, ACCEL_Z)
            ]
        return Reply(encode_pose_reply(status, pos, roll, pitch, accel, packed), 0.0)

    def _next(self) -> Reply | None:
        """One request off the buffer (None: not whole yet); drops bytes before a sync."""
        buf = self._buf
        while True:
            start = buf.find(SYNC)
            if start < 0:
                del buf[: max(0, len(buf) - 1)]  # a trailing FF may start the next sync
                return None
            while len(buf) > start + 2 and buf[start + 2] == 0xFF:
                start += 1  # FF FF FF: the sync is the last two
            del buf[:start]
            if len(buf) < 3:
                return None
            flags = buf[2]
            packed = bool(flags & PACKED)
            if flags & (POLL | LIMP) or flags & ~0x1F:
                size = 4
            else:
                size = pose_request_size(self._n, bool(flags & SLOPES), packed)
            if len(buf) < size:
                return None
            frame = bytes(buf[:size])
            del buf[:size]
            body = frame[2:-1]
            control = flags & (POLL | LIMP)
            bad = checksum(body) != frame[-1] or flags & ~0x1F
            if bad or (control and flags & ~PACKED != control):
                return self._answer(BAD_REQUEST, packed)
            if flags & LIMP:
                self._torque(False)
            elif not flags & POLL:
                try:
                    self._pose(flags, body[1:])
                except ProtocolError:  # spare bits set: not a packed request
                    return self._answer(BAD_REQUEST, packed)
            return self._answer(0, packed)

    def feed(self, data: bytes) -> list[Reply]:
        """Request bytes from the PC; one answer per complete request."""
        self._buf += data
        out = []
        while (r := self._next()) is not None:
            out.append(r)
        return out

    def expire(self) -> list[Reply]:
        """The line went idle: a partial request is dropped."""
        self._buf.clear()
        return []


class CM5PoseClient:
    """The PC side of the pose exchange.

    Parameters
    ----------
    transport
        The RS-232 port (57600 baud).
    n_servos
        Servos in the relay's slot list.
    baud, latency
        For the timeout: twice the two frames' line time, plus ``latency``.
    packed
        Use the packed (10-bit) frame, ``pose10``.
    """

    def __init__(
        self,
        transport: Transport,
        n_servos: int,
        baud: float = 57600,
        latency: float = 0.25,
        packed: bool = False,
    ) -> None:
        if not isinstance(n_servos, int) or n_servos < 1:
            raise InputError(f"n_servos must be a positive integer, got {n_servos!r}")
        self.transport = transport
        self.n_servos = n_servos
        self.packed = bool(packed)
        self.size = pose_reply_size(n_servos, self.packed)
        line = pose_request_size(n_servos, True, self.packed) + self.size
        self.timeout = 2 * units.line_time_s(line, baud) + latency
        self._buf = bytearray()
        self.resyncs = 0
        self.tx_bytes = 0
        self.rx_bytes = 0

    def send_pose(
        self, goals: Sequence[int], *, torque: bool = True, slopes: Sequence[int] | None = None
    ) -> None:
        """Send a pose request."""
        if len(goals) != self.n_servos:
            raise InputError(f"expected {self.n_servos} goals (slot order), got {len(goals)}")
        self._write(encode_pose_request(goals, torque=torque, slopes=slopes, packed=self.packed))

    def send_poll(self) -> None:
        """Send a POLL (read and answer, nothing written)."""
        self._write(encode_control_request(POLL, self.packed))

    def send_limp(self) -> None:
        """Send LIMP (Torque Enable = 0 on every servo)."""
        self._write(encode_control_request(LIMP, self.packed))

    def _write(self, data: bytes) -> None:
        self.transport.write(data)
        self.tx_bytes += len(data)

    def receive(self) -> PoseReply:
        """Wait for one whole answer, resynchronising on ``FF FF`` followed by a status byte
        of this frame (and on a bad checksum).

        Raises
        ------
        BusTimeoutError
            No whole answer within :attr:`timeout`.
        ProtocolError
            What :func:`decode_pose_reply` raises for a refused request or a missing device.
        """
        deadline = time.monotonic() + self.timeout
        buf = self._buf
        while True:
            start = buf.find(SYNC)
            while start >= 0 and len(buf) > start + 2 and buf[start + 2] == 0xFF:
                start += 1
            if start > 0:
                del buf[:start]
                self.resyncs += 1
            elif start < 0 and len(buf) > 1:
                del buf[:-1]
                self.resyncs += 1
            if buf[:2] == SYNC and len(buf) > 2 and not self._status_ok(buf[2]):
                del buf[:1]  # a false sync inside a packed frame's data
                self.resyncs += 1
                continue
            if buf[:2] == SYNC and len(buf) >= self.size:
                frame = bytes(buf[: self.size])
                try:
                    reply = decode_pose_reply(frame, self.n_servos, self.packed)
                except ChecksumError:
                    del buf[:1]  # a false sync or a corrupt answer: look for the next
                    self.resyncs += 1
                    continue
                del buf[: self.size]
                return reply
            left = deadline - time.monotonic()
            if left <= 0:
                ms = 1000 * self.timeout
                what = "packed (10-bit) " if self.packed else ""
                raise BusTimeoutError(
                    f"no complete CM-5 {what}pose answer ({self.size} B) in {ms:.1f} ms"
                )
            need = self.size - len(buf) if buf[:2] == SYNC else self.size
            chunk = self.transport.read(max(1, need), left)
            self.rx_bytes += len(chunk)
            buf += chunk

    def _status_ok(self, status: int) -> bool:
        return not status & ~0x1F and bool(status & PACKED) == self.packed

    def reset_input_buffer(self) -> None:
        """Forget bytes received and not decoded (before a request whose answer matters)."""
        self._buf.clear()
        self.transport.reset_input_buffer()


__all__ = ["CM5PoseClient", "CM5PoseEndpoint"]
