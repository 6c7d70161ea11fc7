"""The official ROBOTIS SDK (PyPI dynamixel-sdk, Protocol 1.0) against `bioloid bus serve --pty`."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from bioloid.bus import Bus
from bioloid.errors import BusTimeoutError

from .conftest import Server, start_server, wait_for

#: times real I/O or the wall clock: `make test` runs it alone, after the parallel pass
pytestmark = pytest.mark.serial

sdk = pytest.importorskip("dynamixel_sdk", reason="the ROBOTIS SDK (test extra) is not installed")

COMM_SUCCESS = 0


@pytest.fixture(scope="module")
def gymnast_pty(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    path = tmp_path_factory.mktemp("sdk") / "bus"
    srv = start_server(["--robot", "gymnast", "--pty", str(path)])
    yield srv
    srv.stop()


@pytest.fixture
def sdk_port(gymnast_pty: Server) -> Iterator[tuple[object, object]]:
    port = sdk.PortHandler(gymnast_pty.address)
    assert port.openPort() and port.setBaudRate(1_000_000)
    yield port, sdk.PacketHandler(1.0)
    port.closePort()


def test_server_prints_the_pty_path(gymnast_pty: Server) -> None:
    p = Path(gymnast_pty.address)
    assert p.is_symlink() and os.readlink(p).startswith("/dev/pts/")


def test_sdk_ping_returns_model_12(sdk_port: tuple[object, object]) -> None:
    port, ph = sdk_port
    for ident in (1, 2, 11, 12):
        model, result, error = ph.ping(port, ident)  # type: ignore[attr-defined]
        assert (model, result, error) == (12, COMM_SUCCESS, 0)
    _, result, _ = ph.ping(port, 5)  # type: ignore[attr-defined]
    assert result != COMM_SUCCESS  # nobody at id 5


def test_sdk_read_write_round_trip(sdk_port: tuple[object, object]) -> None:
    port, ph = sdk_port
    assert ph.write1ByteTxRx(port, 2, 25, 1) == (COMM_SUCCESS, 0)  # type: ignore[attr-defined]
    assert ph.read1ByteTxRx(port, 2, 25) == (1, COMM_SUCCESS, 0)  # type: ignore[attr-defined]
    assert ph.write2ByteTxRx(port, 2, 48, 77) == (COMM_SUCCESS, 0)  # type: ignore[attr-defined]
    assert ph.read2ByteTxRx(port, 2, 48) == (77, COMM_SUCCESS, 0)  # type: ignore[attr-defined]
    assert ph.read2ByteTxRx(port, 2, 0) == (12, COMM_SUCCESS, 0)  # type: ignore[attr-defined]
    # REG_WRITE + ACTION through the SDK
    assert ph.regWriteTxRx(port, 2, 26, 1, [3]) == (COMM_SUCCESS, 0)  # type: ignore[attr-defined]
    assert ph.read1ByteTxRx(port, 2, 44) == (1, COMM_SUCCESS, 0)  # type: ignore[attr-defined]
    assert ph.action(port, 2) == COMM_SUCCESS  # type: ignore[attr-defined]
    assert ph.read1ByteTxRx(port, 2, 26) == (3, COMM_SUCCESS, 0)  # type: ignore[attr-defined]


def test_sdk_group_sync_write_moves_several_servos(sdk_port: tuple[object, object]) -> None:
    port, ph = sdk_port
    goals = {1: 300, 2: 700, 11: 600, 12: 420}
    torque = sdk.GroupSyncWrite(port, ph, 24, 1)
    move = sdk.GroupSyncWrite(port, ph, 30, 2)
    for ident, goal in goals.items():
        assert torque.addParam(ident, [1])
        assert move.addParam(ident, [goal & 0xFF, goal >> 8])
    assert torque.txPacket() == COMM_SUCCESS
    assert move.txPacket() == COMM_SUCCESS

    def arrived() -> bool:
        return all(
            abs(ph.read2ByteTxRx(port, i, 36)[0] - g) <= 1
            for i, g in goals.items()  # type: ignore[attr-defined]
        )

    assert wait_for(arrived, 5.0)


def test_sdk_out_of_range_write_gets_the_range_bit(sdk_port: tuple[object, object]) -> None:
    port, ph = sdk_port
    assert ph.write2ByteTxRx(port, 1, 30, 2000) == (COMM_SUCCESS, 0x08)  # type: ignore[attr-defined]
    assert ph.write1ByteTxRx(port, 1, 16, 7) == (COMM_SUCCESS, 0x08)  # type: ignore[attr-defined]
    assert ph.write2ByteTxRx(port, 1, 36, 5) == (COMM_SUCCESS, 0x08)  # type: ignore[attr-defined]
    assert "range" in ph.getRxPacketError(0x08)  # type: ignore[attr-defined]


def test_our_client_over_the_pty(gymnast_pty: Server) -> None:
    with Bus.open(gymnast_pty.address) as bus:
        assert [s.id for s in bus.scan([1, 2, 3, 11, 12])] == [1, 2, 11, 12]
        bus.write_raw(12, "cw_compliance_slope", 64)
        assert bus.read_raw(12, "cw_compliance_slope") == 64


def test_tcp_socket_url(serve: Callable[..., Server]) -> None:
    srv = serve("--ids", "3,4", "--tcp", "127.0.0.1:0", pty=False)
    assert srv.address.startswith("socket://127.0.0.1:")
    with Bus.open(srv.address) as bus:
        assert [s.id for s in bus.scan(range(6))] == [3, 4]


def test_sigterm_removes_the_link_and_state_survives_kill_9(
    tmp_path: Path, serve: Callable[..., Server]
) -> None:
    state = tmp_path / "eeprom.json"
    srv = serve("--ids", "1,2", "--state", str(state))
    with Bus.open(srv.address) as bus:
        bus.write_raw(2, "return_delay_time", 7)  # EEPROM
        bus.write_raw(2, "led", 1)  # RAM
    assert wait_for(lambda: _saved_byte(state, 2, 5) == 7)  # the writer thread saved it
    assert json.loads(state.read_text())["format"] == "bioloid-eeprom/1"
    assert srv.stop(signal.SIGKILL) == -signal.SIGKILL  # no chance to save at exit
    srv2 = serve("--ids", "1,2", "--state", str(state))
    with Bus.open(srv2.address) as bus:
        assert bus.read_raw(2, "return_delay_time") == 7  # EEPROM survived
        assert bus.read_raw(2, "led") == 0  # RAM did not
        assert bus.read_raw(1, "return_delay_time") == 250
    assert srv2.stop(signal.SIGTERM) == 0
    assert not Path(srv2.address).exists()  # SIGTERM removed the symlink


def _saved_byte(state: Path, ident: int, address: int) -> int | None:
    """Byte ``address`` of servo ``ident``'s image in the state file (None: not written yet)."""
    if not state.exists():
        return None
    return bytes.fromhex(json.loads(state.read_text())["servos"][str(ident)])[address]


def test_ids_change_with_the_id_register(serve: Callable[..., Server]) -> None:
    srv = serve("--ids", "1")
    with Bus.open(srv.address) as bus:
        bus.write_raw(1, "id", 9)
        assert bus.ping(9) == 0
        with pytest.raises(BusTimeoutError):
            bus.ping(1)


#: `bioloid bus serve` on a disk where each state-file write takes 0.5 s (a busy disk's fsyncs).
_SLOW_DISK_SERVER = """
import sys, time
import bioloid.bus.state as state
from bioloid.cli.main import main
write = state.atomic_write_text
def slow(path, text):
    time.sleep(0.5)
    return write(path, text)
state.atomic_write_text = slow
sys.exit(main(["bus", "serve", *sys.argv[1:]]))
"""


def test_a_slow_state_file_write_does_not_delay_any_answer(tmp_path: Path) -> None:
    """Writes that change EEPROM bytes, and the reads after them, are each answered within the
    client's 3 tries of 50 ms while a 0.5 s save runs (a real AX-12 answers within its return
    delay); the file then holds the last image, and SIGTERM exits cleanly after writing it."""
    state = tmp_path / "eeprom.json"
    link = tmp_path / "bus"
    proc = subprocess.Popen(
        [sys.executable, "-c", _SLOW_DISK_SERVER, "--ids", "2", "--state", str(state),
         "--pty", str(link)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )  # fmt: skip
    assert proc.stdout is not None
    srv = Server(proc, proc.stdout.readline().strip())
    try:
        with Bus.open(srv.address) as bus:  # 3 x 50 ms: a save in line with the answers misses
            for delay in (7, 9, 11):
                bus.write_raw(2, "return_delay_time", delay)  # EEPROM
                assert bus.read_raw(2, "return_delay_time") == delay
                assert bus.read_raw(2, "present_position") >= 0
        assert wait_for(lambda: _saved_byte(state, 2, 5) == 11)
    finally:
        assert srv.stop(signal.SIGTERM) == 0
    assert _saved_byte(state, 2, 5) == 11
