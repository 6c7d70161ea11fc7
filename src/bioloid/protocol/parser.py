"""A streaming parser: find Protocol 1.0 packets in a noisy byte stream and resynchronise."""

from __future__ import annotations

from dataclasses import dataclass

from bioloid.protocol.packet import HEADER, InstructionPacket, StatusPacket


@dataclass(frozen=True)
class Frame:
    """One packet-shaped run of bytes found in the stream.

    ``valid`` is False when the checksum does not match: a servo can still answer such a
    frame with the checksum error bit (its id and code are as received, possibly corrupted).
    """

    id: int
    code: int
    params: bytes
    checksum: int
    valid: bool
    raw: bytes

    def instruction(self) -> InstructionPacket:
        """The frame as an instruction packet (id 0xFF is never produced by the parser)."""
        return InstructionPacket(self.id, self.code, self.params)

    def status(self) -> StatusPacket:
        """The frame as a status packet."""
        return StatusPacket(self.id, self.code, self.params)


class PacketParser:
    """Feed bytes, get :class:`Frame` s; never raises on arbitrary input.

    Resynchronisation: bytes before a ``FF FF`` header are dropped; a header followed by id
    0xFF is taken as noise plus a header; a frame whose checksum fails is reported
    (``valid=False``) and scanning resumes one byte after its header, so a genuine packet
    hidden behind a corrupted length byte is still found. A partial frame waits for more
    bytes; :meth:`expire` gives it up (call it when the line has been idle longer than a
    packet takes).
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.dropped = 0
        """Bytes discarded as noise so far."""

    @property
    def pending(self) -> int:
        """Bytes held, waiting to complete a frame."""
        return len(self._buf)

    def feed(self, data: bytes) -> list[Frame]:
        """Add ``data`` and return the frames completed by it, in order."""
        self._buf += data
        return self._scan()

    def expire(self) -> list[Frame]:
        """Give up a partial frame at the head of the buffer; return frames found behind it."""
        if not self._buf:
            return []
        del self._buf[0]
        self.dropped += 1
        return self._scan()

    def reset(self) -> None:
        """Drop everything held."""
        self.dropped += len(self._buf)
        self._buf.clear()

    def _scan(self) -> list[Frame]:
        out: list[Frame] = []
        buf = self._buf
        while True:
            start = buf.find(HEADER)
            if start < 0:
                # keep a trailing FF: it may be the first half of a header
                keep = 1 if buf[-1:] == b"\xff" else 0
                self.dropped += len(buf) - keep
                del buf[: len(buf) - keep]
                return out
            if start:
                self.dropped += start
                del buf[:start]
            if len(buf) < 4:
                return out
            ident, length = buf[2], buf[3]
            if ident == 0xFF or length < 2:
                del buf[0]
                self.dropped += 1
                continue
            total = length + 4
            if len(buf) < total:
                return out
            raw = bytes(buf[:total])
            chk = raw[-1]
            if ~sum(raw[2:-1]) & 0xFF == chk:
                out.append(Frame(ident, raw[4], raw[5:-1], chk, True, raw))
                if len(buf) == total:  # the usual case: one whole packet, nothing after it
                    buf.clear()
                    return out
                del buf[:total]
            else:
                out.append(Frame(ident, raw[4], raw[5:-1], chk, False, raw))
                del buf[0]
                self.dropped += 1
