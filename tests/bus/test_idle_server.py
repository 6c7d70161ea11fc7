"""`bioloid bus serve` after 25 minutes idle, by the server's own clock: a server whose bus
clock jumps 25 minutes on SIGUSR1 (no test sleeps that long). The answers come at once
(within the SDK's ~34 ms timeout, our client's 50 ms with no retry) and the servos are where
25 minutes at rest leave them."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from bioloid.bus import Bus

from .conftest import Server, wait_for

#: times real I/O or the wall clock: `make test` runs it alone, after the parallel pass
pytestmark = pytest.mark.serial

JUMP = 25 * 60.0

#: `bioloid bus serve ARGS` whose bus clock jumps by argv[1] seconds at each SIGUSR1
_JUMPING_SERVER = """
import signal, sys, time
import bioloid.bus.virtual as virtual
from bioloid.cli.main import main
offset = [0.0]
virtual.wall_time = lambda: time.monotonic() + offset[0]
def jump(signum, frame):
    offset[0] += float(sys.argv[1])
    print(f"jumped {offset[0]:g}", flush=True)
signal.signal(signal.SIGUSR1, jump)
sys.exit(main(["bus", "serve", *sys.argv[2:]]))
"""


class JumpingServer(Server):
    def jump(self) -> None:
        """Move the server's bus clock on by JUMP seconds (and wait until it has)."""
        self.proc.send_signal(signal.SIGUSR1)
        assert self.proc.stdout is not None
        assert self.proc.stdout.readline().startswith("jumped ")


@pytest.fixture
def jumping(tmp_path: Path) -> Iterator[list[JumpingServer]]:
    started: list[JumpingServer] = []
    yield started
    for s in started:
        assert s.stop(signal.SIGTERM) == 0


def _start(started: list[JumpingServer], *args: str) -> JumpingServer:
    proc = subprocess.Popen(
        [sys.executable, "-c", _JUMPING_SERVER, str(JUMP), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )
    assert proc.stdout is not None
    srv = JumpingServer(proc, proc.stdout.readline().strip())
    started.append(srv)
    assert srv.address, "the server did not start"
    return srv


def _near(got: list[int], goals: dict[int, int]) -> bool:
    return all(abs(p - g) <= 1 for p, g in zip(got, goals.values(), strict=True))


def test_sdk_sync_write_and_18_reads_after_25_minutes_idle(
    tmp_path: Path, jumping: list[JumpingServer]
) -> None:
    """The issue's case: a GroupSyncWrite after a long idle, then 18 reads: all answered."""
    sdk = pytest.importorskip(
        "dynamixel_sdk", reason="the ROBOTIS SDK (test extra) is not installed"
    )
    srv = _start(jumping, "--robot", "humanoid", "--servo-model", "simple", "--pty",
                 str(tmp_path / "bus"))  # fmt: skip
    port = sdk.PortHandler(srv.address)
    assert port.openPort() and port.setBaudRate(1_000_000)
    ph = sdk.PacketHandler(1.0)
    ids = list(range(1, 19))

    def sync_write(address: int, values: dict[int, int], size: int) -> None:
        group = sdk.GroupSyncWrite(port, ph, address, size)
        for ident, value in values.items():
            assert group.addParam(ident, list(value.to_bytes(size, "little")))
        assert group.txPacket() == 0

    def positions() -> list[int]:
        out = []
        for ident in ids:
            value, result, error = ph.read2ByteTxRx(port, ident, 36)
            assert (result, error) == (0, 0), f"servo {ident}: result {result}, error {error}"
            out.append(value)
        return out

    def arrived(goals: dict[int, int]) -> bool:
        """All at their goals (a poll: a read lost to a loaded machine only polls again)."""
        got = [ph.read2ByteTxRx(port, i, 36) for i in ids]
        return all(g[1:] == (0, 0) for g in got) and _near([g[0] for g in got], goals)

    try:
        sync_write(24, dict.fromkeys(ids, 1), 1)  # torque on
        first = {i: 400 + 10 * i for i in ids}
        sync_write(30, first, 2)
        assert wait_for(lambda: arrived(first))
        at_rest = positions()
        srv.jump()
        assert positions() == at_rest  # 25 minutes at rest: where they were, answered at once
        srv.jump()
        second = {i: 700 - 10 * i for i in ids}
        sync_write(30, second, 2)  # after 25 minutes idle
        moving = positions()  # the next 18 reads: all answered (positions() asserts it)
        assert len(moving) == len(ids)
        # and the servos went to the new goals (the reads above may all come before the
        # first simulated step of the move, so it is the arrival that shows they moved)
        assert wait_for(lambda: arrived(second))
        assert positions() != at_rest
    finally:
        port.closePort()


def test_our_client_over_tcp_after_25_minutes_idle(jumping: list[JumpingServer]) -> None:
    srv = _start(jumping, "--ids", "1,2", "--tcp", "127.0.0.1:0")  # the AX-12 model
    with Bus.open(srv.address, retries=0) as bus:
        bus.sync_write("torque_enable", {1: 1, 2: 1}, raw=True)
        bus.write_raw(1, "goal_position", 300)
        srv.jump()  # the clock jumps while servo 1 moves: a bounded catch-up (0.25 s)
        assert bus.read_raw(1, "present_position") < 512
        assert wait_for(lambda: abs(bus.read_raw(1, "present_position") - 300) <= 1)
        rest = bus.read_bytes(2, 36, 11)
        for _ in range(3):
            srv.jump()
            assert bus.read_bytes(2, 36, 11) == rest  # servo 2 never moved: nothing changes
