"""Packets and the streaming parser: the manual's examples and hypothesis properties."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bioloid.errors import ChecksumError, ProtocolError
from bioloid.protocol import (
    BROADCAST_ID,
    Instruction,
    InstructionPacket,
    PacketParser,
    StatusPacket,
    checksum,
)

PROPS = settings(max_examples=300, derandomize=True, deadline=None)

ids = st.integers(0, 0xFE)
codes = st.integers(0, 0xFF)
params = st.binary(max_size=60)
instructions = st.builds(InstructionPacket, ids, codes, params)
statuses = st.builds(StatusPacket, ids, codes, params)


# --- the e-manual's worked examples ------------------------------------------------------
def test_manual_write_example() -> None:
    # e-manual Protocol 1.0: WRITE id 1, address 0x0C, data 0x64 0xAA -> checksum 0xDC
    pkt = InstructionPacket.write(1, 0x0C, bytes([0x64, 0xAA]))
    assert pkt.encode() == bytes.fromhex("FF FF 01 05 03 0C 64 AA DC")


def test_manual_ping_and_status_examples() -> None:
    assert InstructionPacket.ping(1).encode() == bytes.fromhex("FF FF 01 02 01 FB")
    assert StatusPacket(1, 0).encode() == bytes.fromhex("FF FF 01 02 00 FC")
    # READ of Internal Temperature (address 0x2B, 1 byte) from id 1 and its 32 °C answer
    assert InstructionPacket.read(1, 0x2B, 1).encode() == bytes.fromhex("FF FF 01 04 02 2B 01 CC")
    assert StatusPacket.decode(bytes.fromhex("FF FF 01 03 00 20 DB")) == StatusPacket(1, 0, b"\x20")


def test_sync_write_layout() -> None:
    # e-manual SYNC WRITE example: ids 0..3, address 0x1E, 4 bytes each
    data = {
        0: bytes([0x10, 0x00, 0x50, 0x01]),
        1: bytes([0x20, 0x02, 0x60, 0x03]),
        2: bytes([0x30, 0x00, 0x70, 0x01]),
        3: bytes([0x20, 0x02, 0x80, 0x03]),
    }
    pkt = InstructionPacket.sync_write(0x1E, 4, data)
    assert pkt.id == BROADCAST_ID and pkt.instruction == Instruction.SYNC_WRITE
    assert pkt.encode() == bytes.fromhex(
        "FF FF FE 18 83 1E 04 00 10 00 50 01 01 20 02 60 03 02 30 00 70 01 03 20 02 80 03 12"
    )


def test_checksum_is_complement_of_sum() -> None:
    body = bytes([0x01, 0x05, 0x03, 0x0C, 0x64, 0xAA])
    assert (checksum(body) + sum(body)) & 0xFF == 0xFF


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (b"\xff\xff\x01", "at least 6 bytes"),
        (b"\xfe\xff\x01\x02\x01\xfb", "starts with FF FF"),
        (b"\xff\xff\x01\x03\x01\xfb", "length byte 3"),
        (b"\xff\xff\xff\x02\x01\xfc", "id 0xFF"),
    ],
)
def test_decode_rejects_malformed(data: bytes, match: str) -> None:
    with pytest.raises(ProtocolError, match=match):
        InstructionPacket.decode(data)


def test_decode_rejects_bad_checksum_with_checksum_error() -> None:
    with pytest.raises(ChecksumError, match="checksum 0xFA"):
        InstructionPacket.decode(bytes.fromhex("FF FF 01 02 01 FA"))


def test_constructors_validate() -> None:
    with pytest.raises(ProtocolError, match="packet id"):
        InstructionPacket(0xFF, 1)
    with pytest.raises(ProtocolError, match="expected 2"):
        InstructionPacket.sync_write(30, 2, {1: b"\x00"})
    with pytest.raises(ProtocolError, match="at most 253"):
        StatusPacket(1, 0, bytes(254))


# --- properties -------------------------------------------------------------------------
@PROPS
@given(instructions)
def test_instruction_round_trip(pkt: InstructionPacket) -> None:
    assert InstructionPacket.decode(pkt.encode()) == pkt


@PROPS
@given(statuses)
def test_status_round_trip(pkt: StatusPacket) -> None:
    assert StatusPacket.decode(pkt.encode()) == pkt


@PROPS
@given(instructions, st.data())
def test_any_single_byte_corruption_is_detected(
    pkt: InstructionPacket, data: st.DataObject
) -> None:
    raw = bytearray(pkt.encode())
    pos = data.draw(st.integers(0, len(raw) - 1), label="position")
    flip = data.draw(st.integers(1, 255), label="xor")
    raw[pos] ^= flip
    with pytest.raises(ProtocolError):
        InstructionPacket.decode(bytes(raw))
    # the streaming parser never hands the corrupted bytes back as a valid packet
    frames = PacketParser().feed(bytes(raw))
    assert not any(f.valid and f.raw == bytes(raw) for f in frames)


@PROPS
@given(st.binary(max_size=400), st.lists(st.integers(1, 50), max_size=10))
def test_parser_never_raises_on_arbitrary_bytes(data: bytes, cuts: list[int]) -> None:
    p = PacketParser()
    pos = 0
    for c in cuts:
        p.feed(data[pos : pos + c])
        pos += c
    p.feed(data[pos:])
    for _ in range(3):
        p.expire()
    assert p.pending <= len(data)


@PROPS
@given(
    st.lists(instructions, min_size=1, max_size=6),
    st.lists(st.binary(max_size=8), min_size=7, max_size=7),
)
def test_parser_finds_packets_between_noise(
    pkts: list[InstructionPacket], noise: list[bytes]
) -> None:
    # noise without 0xFF cannot fake a header, so every packet must come out, in order
    clean = [n.replace(b"\xff", b"") for n in noise]
    stream = clean[0] + b"".join(p.encode() + clean[i + 1] for i, p in enumerate(pkts))
    p = PacketParser()
    frames = []
    for i in range(0, len(stream), 5):  # byte dribbles, as from a UART
        frames += p.feed(stream[i : i + 5])
    got = [f.instruction() for f in frames if f.valid]
    assert got == pkts


def test_parser_resynchronises_after_a_corrupted_length() -> None:
    good = InstructionPacket.read(3, 36, 2).encode()
    bad = bytearray(InstructionPacket.ping(1).encode())
    bad[3] = 0x09  # length now claims more bytes than the packet has, swallowing `good`
    p = PacketParser()
    frames = p.feed(bytes(bad) + good + good)
    valid = [f.instruction() for f in frames if f.valid]
    assert not frames[0].valid and frames[0].id == 1
    assert valid[-1] == InstructionPacket.read(3, 36, 2)
    assert len(valid) >= 1


def test_parser_expire_releases_a_stuck_partial_frame() -> None:
    p = PacketParser()
    assert p.feed(b"\xff\xff\x01\xfe\x00") == []  # claims 254 bytes that never come
    good = InstructionPacket.ping(2).encode()
    assert p.feed(good) == []  # swallowed while the long frame is pending
    frames = p.expire()
    assert [f.instruction() for f in frames if f.valid] == [InstructionPacket.ping(2)]
