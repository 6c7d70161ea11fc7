"""Fixtures of the run tests: `bioloid bus serve --physics` on a real pseudo-terminal, and
`bioloid run handstand` as a subprocess."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

BIOLOID = [sys.executable, "-m", "bioloid.cli.main"]
ENV = dict(os.environ, PYTHONUNBUFFERED="1")


class Proc:
    """A running `bioloid ...` subprocess (server or runner)."""

    def __init__(self, proc: subprocess.Popen[str], first_line: str = "") -> None:
        self.proc = proc
        self.address = first_line

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 20.0) -> int:
        """Signal the process (if still running), wait for it; returns its exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait(10)

    def output(self) -> tuple[str, str]:
        """Its remaining stdout and stderr (after it ended)."""
        out, err = self.proc.communicate(timeout=20)
        return out or "", err or ""


def start_server(args: list[str]) -> Proc:
    """`bioloid bus serve ARGS`; waits for the address line."""
    proc = subprocess.Popen(
        [*BIOLOID, "bus", "serve", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    assert proc.stdout is not None
    line = proc.stdout.readline().strip()
    if not line:
        err = proc.stderr.read() if proc.stderr else ""
        proc.wait(10)
        raise RuntimeError(f"bus serve did not start: {err}")
    return Proc(proc, line)


def start_runner(args: list[str]) -> Proc:
    """`bioloid run handstand ARGS` in the background."""
    proc = subprocess.Popen(
        [*BIOLOID, "run", "handstand", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    return Proc(proc)


@pytest.fixture
def gymnast(tmp_path: Path) -> Iterator[Callable[..., Proc]]:
    """Factory: ``gymnast(*args)`` serves the physics-backed gymnast on a pty under tmp_path."""
    started: list[Proc] = []

    def make(*args: str) -> Proc:
        pty = tmp_path / f"gymnast{len(started)}"
        s = start_server(["--robot", "gymnast", *args, "--pty", str(pty)])
        started.append(s)
        return s

    yield make
    for s in started:
        s.stop()
        s.output()
