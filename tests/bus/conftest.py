"""Fixtures of the bus tests: an in-memory virtual bus, and a `bioloid bus serve` subprocess."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from bioloid.bus import Bus, DynamixelEndpoint, MemoryTransport, VirtualAX12, VirtualBus
from bioloid.servo.simple import SimpleServo

BIOLOID = [sys.executable, "-m", "bioloid.cli.main"]


@pytest.fixture
def vbus() -> VirtualBus:
    """Four virtual AX-12s (the gymnast's ids), lockstep clock."""
    return VirtualBus([VirtualAX12(i, SimpleServo()) for i in (1, 2, 11, 12)], clock="lockstep")


@pytest.fixture
def bus(vbus: VirtualBus) -> Bus:
    """Our client on the in-memory transport."""
    return Bus(MemoryTransport(DynamixelEndpoint(vbus)), retries=0)


class Server:
    """A running `bioloid bus serve` subprocess."""

    def __init__(self, proc: subprocess.Popen[str], address: str) -> None:
        self.proc = proc
        self.address = address

    def stop(self, sig: int = signal.SIGTERM) -> int:
        """Signal the server, wait for it, close its pipes; returns its exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            rc = self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            rc = self.proc.wait(10)
        for pipe in (self.proc.stdout, self.proc.stderr):
            if pipe is not None:
                pipe.close()
        return rc


def start_server(args: list[str]) -> Server:
    """Start `bioloid bus serve ARGS`; wait for it to print the address it serves."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [*BIOLOID, "bus", "serve", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    assert proc.stdout is not None
    line = proc.stdout.readline().strip()
    if not line:
        err = proc.stderr.read() if proc.stderr else ""
        proc.wait(10)
        raise RuntimeError(f"bus serve did not start: {err}")
    return Server(proc, line)


@pytest.fixture
def serve(tmp_path: Path) -> Iterator[Callable[..., Server]]:
    """Factory: ``serve(*args)`` starts a server on a pty under tmp_path (unless --tcp)."""
    started: list[Server] = []

    def make(*args: str, pty: bool = True) -> Server:
        extra = ["--pty", str(tmp_path / f"bus{len(started)}")] if pty else []
        s = start_server([*args, *extra])
        started.append(s)
        return s

    yield make
    for s in started:
        s.stop()


def wait_for(pred: Callable[[], bool], timeout: float = 5.0) -> bool:
    """Poll ``pred`` until true or ``timeout``."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.02)
    return pred()
