"""The serial transport's adaptive polling (``SerialTransport(spin=...)``), on a real pty.

A read first polls for ``spin`` seconds without sleeping, while answers have been coming
that fast; after :data:`~bioloid.bus.transport.SPIN_MISSES` reads in a row that polled in
vain it sleeps in ``select`` at once for :data:`~bioloid.bus.transport.SPIN_PAUSE` reads.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

from bioloid.bus import transport as tr
from bioloid.bus.transport import SerialTransport
from bioloid.errors import InputError


@pytest.fixture
def pty_pair() -> Iterator[tuple[int, str]]:
    master, slave = os.openpty()
    path = os.ttyname(slave)
    yield master, path
    os.close(master)
    os.close(slave)


def test_bytes_already_there_are_a_hit_and_reset_the_misses(pty_pair: tuple[int, str]) -> None:
    master, path = pty_pair
    t = SerialTransport(path)
    try:
        assert t.read(4, 0.002) == b""  # nobody answers: the poll misses, then select times out
        assert (t.polled_hits, t.polled_misses) == (0, 1)
        os.write(master, b"\xff\xff\x01\x02")
        assert t.read(4, 0.5) == b"\xff\xff\x01\x02"
        assert (t.polled_hits, t.polled_misses) == (1, 1)
        assert t.spinning
    finally:
        t.close()


def test_misses_in_a_row_pause_the_polling_then_it_is_tried_again(
    pty_pair: tuple[int, str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(tr, "SPIN_PAUSE", 3)
    _, path = pty_pair
    t = SerialTransport(path)
    try:
        for k in range(tr.SPIN_MISSES):
            assert t.spinning, k
            t.read(1, 0.001)
        assert not t.spinning and t.polled_misses == tr.SPIN_MISSES
        for _ in range(3):  # paused: these reads do not poll
            t.read(1, 0.001)
        assert t.polled_misses == tr.SPIN_MISSES and t.spinning
        t.read(1, 0.001)
        assert t.polled_misses == tr.SPIN_MISSES + 1
    finally:
        t.close()


def test_spin_zero_never_polls_and_a_bad_spin_is_refused(pty_pair: tuple[int, str]) -> None:
    _, path = pty_pair
    t = SerialTransport(path, spin=0.0)
    try:
        t.read(1, 0.001)
        assert (t.polled_hits, t.polled_misses) == (0, 0) and not t.spinning
    finally:
        t.close()
    with pytest.raises(InputError, match=r"spin must be a time from 0 to 0.01 s, got -1"):
        SerialTransport(path, spin=-1)
