"""The bus server under hostile load, over TCP and the pty: a client that never reads its
answers, 1,100 connections, SIGTERM while answers pile up."""

from __future__ import annotations

import contextlib
import os
import resource
import select
import signal
import socket
import threading
import tty
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from bioloid.bus import Bus
from bioloid.bus.server import REFUSAL
from bioloid.bus.state import load_state
from bioloid.protocol import InstructionPacket

from .conftest import Server, start_server, wait_for

#: times real I/O or the wall clock: `make test` runs it alone, after the parallel pass
pytestmark = pytest.mark.serial

#: READ of the whole 50-byte table: 8 bytes in, 56 out
READ_ALL = InstructionPacket.read(1, 0, 50).encode()
#: requests whose answers (8.4 MB) outgrow every kernel buffer on the way (4 MB at most)
FLOOD = 150_000


class StderrLines:
    """Collects a server's stderr lines in a thread (the pipe must not fill)."""

    def __init__(self, srv: Server) -> None:
        self.lines: list[str] = []
        assert srv.proc.stderr is not None
        self._pipe = srv.proc.stderr
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        with contextlib.suppress(ValueError, OSError):
            for line in self._pipe:
                self.lines.append(line.rstrip("\n"))

    def has(self, text: str) -> bool:
        return any(text in line for line in self.lines)


@pytest.fixture
def tcp_server() -> Iterator[Callable[..., tuple[Server, StderrLines]]]:
    started: list[Server] = []

    def make(*args: str) -> tuple[Server, StderrLines]:
        srv = start_server(
            ["--ids", "1,2", "--servo-model", "simple", *args, "--tcp", "127.0.0.1:0"]
        )
        started.append(srv)
        return srv, StderrLines(srv)

    yield make
    for s in started:
        s.stop()


def _host_port(address: str) -> tuple[str, int]:
    host, port = address.removeprefix("socket://").rsplit(":", 1)
    return host, int(port)


def _flooder(address: str) -> tuple[socket.socket, threading.Thread]:
    """A client that sends FLOOD requests and never reads an answer."""
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect(_host_port(address))

    def flood() -> None:
        with contextlib.suppress(OSError):  # the server may cut it off half way
            sock.sendall(READ_ALL * FLOOD)

    thread = threading.Thread(target=flood, daemon=True)
    thread.start()
    return sock, thread


def _reads_while(bus: Bus, busy: Callable[[], bool]) -> int:
    """Reads Present Position until ``busy()`` is false, then 20 more; every one must answer."""
    n = after = 0
    while after < 20:
        assert 0 <= bus.read_raw(2, "present_position") <= 1023
        n += 1
        after += not busy()
    return n


def test_a_tcp_client_that_never_reads_is_cut_off_and_the_others_are_served(
    tcp_server: Callable[..., tuple[Server, StderrLines]],
) -> None:
    srv, err = tcp_server()
    sock, thread = _flooder(srv.address)
    try:
        with Bus.open(srv.address, retries=0, latency=1.0) as bus:
            _reads_while(bus, thread.is_alive)
            assert wait_for(lambda: err.has("closed client 127.0.0.1:"), 10)
            assert bus.read_raw(1, "model_number") == 12
    finally:
        sock.close()
    (line,) = [x for x in err.lines if "closed client" in x]
    assert "bytes of answers unread (more than --max-output 1048576)" in line
    assert srv.stop(signal.SIGTERM) == 0


def test_sigterm_stops_the_server_while_a_client_leaves_its_answers_unread(
    tcp_server: Callable[..., tuple[Server, StderrLines]],
) -> None:
    srv, err = tcp_server("--max-output", str(64 << 20))  # never cut off: the answers pile up
    sock, thread = _flooder(srv.address)
    try:
        with Bus.open(srv.address, retries=0, latency=1.0) as bus:
            assert _reads_while(bus, thread.is_alive) >= 20  # served throughout the flood
        thread.join(30)
        assert not thread.is_alive()  # the server took every request it was sent
        srv.proc.send_signal(signal.SIGTERM)
        assert srv.proc.wait(5) == 0  # prompt, with megabytes still unread
    finally:
        sock.close()
    assert not err.has("closed client")


def test_1100_connections_past_the_select_limit_the_extra_ones_refused(
    tcp_server: Callable[..., tuple[Server, StderrLines]],
) -> None:
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft < 1300:
        resource.setrlimit(resource.RLIMIT_NOFILE, (min(hard, 1300), hard))
    # 1,050 served: the server's descriptors pass 1,024, where select() gave up
    srv, err = tcp_server("--max-clients", "1050")
    socks = []
    try:
        for _ in range(1100):
            s = socket.create_connection(_host_port(srv.address))
            s.settimeout(10)
            socks.append(s)
        # the first 1,050 are served: each gets its answer
        for s in socks[:1050:7] + socks[1049:1050]:
            s.sendall(InstructionPacket.ping(1).encode())
            assert s.recv(64) == bytes.fromhex("ff ff 01 02 00 fc")
        # the other 50: a one-line refusal, then the connection closes
        for s in socks[1050:]:
            got = b""
            while chunk := s.recv(256):
                got += chunk
            assert got == REFUSAL % 1050
        assert err.has("refused 127.0.0.1:") and err.has("1050 clients already connected")
    finally:
        for s in socks:
            s.close()
    assert srv.proc.poll() is None  # still serving
    with Bus.open(srv.address) as bus:  # and a new client, now that there is room
        assert bus.ping(2) == 0
    assert srv.stop(signal.SIGTERM) == 0


def test_a_pty_client_that_never_reads_loses_answers_not_the_server(
    tmp_path: Path,
) -> None:
    sdk = pytest.importorskip(
        "dynamixel_sdk", reason="the ROBOTIS SDK (test extra) is not installed"
    )
    srv = start_server(["--ids", "1,2", "--servo-model", "simple", "--pty", str(tmp_path / "bus")])
    err = StderrLines(srv)
    try:
        fd = os.open(srv.address, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(fd)
        try:
            for _ in range(30):  # 1 MB of answers into a pty buffer of a few kB
                os.write(fd, READ_ALL * (FLOOD // 240))
            assert wait_for(lambda: err.has("bytes of answers: nobody reads the pty"), 10)
            # the answers to the requests still queued keep coming: read until it is quiet
            while select.select([fd], [], [], 0.5)[0]:
                os.read(fd, 1 << 16)
        finally:
            os.close(fd)
        port = sdk.PortHandler(srv.address)
        assert port.openPort() and port.setBaudRate(1_000_000)
        try:  # the SDK clears the port before each request: no stale answer reaches it
            ph = sdk.PacketHandler(1.0)
            for _ in range(20):
                assert ph.read2ByteTxRx(port, 1, 0) == (12, 0, 0)
                assert ph.read1ByteTxRx(port, 2, 3) == (2, 0, 0)
        finally:
            port.closePort()
    finally:
        srv.proc.send_signal(signal.SIGTERM)
        assert srv.proc.wait(5) == 0
        srv.stop()


def test_the_server_updates_a_symlinked_state_file_and_keeps_the_link(tmp_path: Path) -> None:
    target = tmp_path / "data" / "eeprom.json"
    target.parent.mkdir()
    link = tmp_path / "eeprom.json"
    link.symlink_to(target)
    srv = start_server(["--ids", "4", "--servo-model", "simple", "--state", str(link),
                        "--pty", str(tmp_path / "bus")])  # fmt: skip
    try:
        with Bus.open(srv.address) as bus:
            bus.write_raw(4, "return_delay_time", 17)  # EEPROM
    finally:
        assert srv.stop(signal.SIGTERM) == 0
    assert link.is_symlink() and link.resolve() == target.resolve()
    assert load_state(target)[4][5] == 17
