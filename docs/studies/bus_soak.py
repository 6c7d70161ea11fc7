"""Study: `bioloid bus serve` under 1,000 TCP connections of mixed traffic (docs/bus.md).

Not part of the package. A short run (a few seconds) is in the suite
(``tests/bus/test_soak.py``); the figures of docs/bus.md come from a 10-minute run::

    python docs/studies/bus_soak.py [SECONDS] [CONNECTIONS] > soak.json

It starts ``bioloid bus serve --robot humanoid --tcp 127.0.0.1:0`` (18 virtual AX-12s, the
identified model), opens CONNECTIONS connections (default 1,000, the server's
``--max-clients``) and keeps every one busy: each sends one request, waits for its answer,
checks it byte for byte (header, id, length, error byte, checksum), and sends the next. The
mix: READ of Present Position, READ of a random valid span of the table, WRITE of Goal
Position or LED, PING, SYNC WRITE of the goals (no answer), noise bytes before a READ, and a
READ with a corrupted checksum (answered with the checksum error bit). Every 10 s one more
connection is opened and must get the one-line refusal. The server's resident memory is
sampled every second (``/proc/PID/status``).

The JSON report: requests sent and answered by kind, failures (a wrong answer, or none within
``TIMEOUT``), refusals, and the server's RSS (kB) after the warm-up, at the end and at most.
"""

from __future__ import annotations

import json
import os
import random
import selectors
import signal
import socket
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field

TIMEOUT = 5.0
"""Seconds a request may wait for its answer before it counts as a failure."""
WARMUP = 2.0
"""Seconds of traffic before the first memory figure (imports and buffers settled)."""
IDS = list(range(1, 19))


def _packet(ident: int, code: int, params: bytes, corrupt: bool = False) -> bytes:
    body = bytes([ident, len(params) + 2, code]) + params
    chk = ~sum(body) & 0xFF
    return b"\xff\xff" + body + bytes([chk ^ 0x55 if corrupt else chk])


@dataclass
class Report:
    """What a soak run measured."""

    seconds: float = 0.0
    connections: int = 0
    sent: dict[str, int] = field(default_factory=dict)
    answered: dict[str, int] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)
    refused: int = 0
    refusals_tried: int = 0
    rss_kb_start: int = 0
    rss_kb_end: int = 0
    rss_kb_max: int = 0
    server_exit: int | None = None

    @property
    def requests(self) -> int:
        """Requests sent (SYNC WRITE included: it gets no answer)."""
        return sum(self.sent.values())

    @property
    def expected(self) -> int:
        """Requests that must be answered (all but SYNC WRITE)."""
        return self.requests - self.sent.get("sync_write", 0)

    @property
    def answers(self) -> int:
        """Answers received and checked."""
        return sum(self.answered.values())


class _Client:
    __slots__ = ("buf", "deadline", "expect", "kind", "sock")

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.buf = bytearray()
        self.kind = ""
        self.expect: tuple[int, int, int] | None = None  # id, params, error
        self.deadline = 0.0


def _request(rng: random.Random) -> tuple[str, bytes, tuple[int, int, int] | None]:
    """A random request: its kind, its bytes, the answer it must get (id, params, error)."""
    ident = rng.choice(IDS)
    r = rng.random()
    if r < 0.35:
        return "read_position", _packet(ident, 2, bytes([36, 2])), (ident, 2, 0)
    if r < 0.55:
        length = rng.randint(1, 50)
        address = rng.randint(0, 50 - length)
        return "read_span", _packet(ident, 2, bytes([address, length])), (ident, length, 0)
    if r < 0.70:
        goal = rng.randint(200, 823)
        return "write_goal", _packet(ident, 3, bytes([30, goal & 0xFF, goal >> 8])), (ident, 0, 0)
    if r < 0.75:
        return "write_led", _packet(ident, 3, bytes([25, rng.randint(0, 1)])), (ident, 0, 0)
    if r < 0.85:
        return "ping", _packet(ident, 1, b""), (ident, 0, 0)
    if r < 0.90:
        params = bytearray([30, 2])
        for i in rng.sample(IDS, 6):
            goal = rng.randint(200, 823)
            params += bytes([i, goal & 0xFF, goal >> 8])
        return "sync_write", _packet(0xFE, 0x83, bytes(params)), None
    if r < 0.95:
        noise = bytes(rng.randrange(0, 0xFF) for _ in range(rng.randint(1, 5)))  # no FF FF
        return "noise_then_read", noise + _packet(ident, 2, bytes([36, 2])), (ident, 2, 0)
    return "bad_checksum", _packet(ident, 2, bytes([36, 2]), corrupt=True), (ident, 0, 0x10)


def _check(buf: bytes, expect: tuple[int, int, int]) -> str | None:
    ident, n, error = expect
    if len(buf) != 6 + n:
        return f"{len(buf)} bytes, expected {6 + n}"
    if buf[:2] != b"\xff\xff" or buf[2] != ident or buf[3] != n + 2 or buf[4] != error:
        return f"answer {buf.hex(' ')} for id {ident}, {n} params, error {error}"
    if ~sum(buf[2:-1]) & 0xFF != buf[-1]:
        return f"bad checksum in {buf.hex(' ')}"
    return None


def _rss_kb(pid: int) -> int:
    with open(f"/proc/{pid}/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def soak(seconds: float, connections: int = 1000, seed: int = 0) -> Report:
    """Run the server under ``connections`` busy clients for ``seconds``; see the module."""
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft < connections + 100:
        resource.setrlimit(resource.RLIMIT_NOFILE, (min(hard, connections + 100), hard))
    rng = random.Random(seed)
    rep = Report(seconds=seconds, connections=connections)
    proc = subprocess.Popen(
        [sys.executable, "-m", "bioloid.cli.main", "bus", "serve", "--robot", "humanoid",
         "--tcp", "127.0.0.1:0", "--max-clients", str(connections)],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )  # fmt: skip
    assert proc.stdout is not None
    host, port = proc.stdout.readline().strip().removeprefix("socket://").rsplit(":", 1)
    addr = (host, int(port))
    sel = selectors.DefaultSelector()
    clients: list[_Client] = []
    try:
        for _ in range(connections):
            s = socket.create_connection(addr, timeout=10)
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            s.setblocking(False)
            c = _Client(s)
            clients.append(c)
            sel.register(s, selectors.EVENT_READ, c)
        # torque on everywhere, so that the goals move the (simulated) shafts
        clients[0].sock.sendall(
            _packet(0xFE, 0x83, bytes([24, 1, *(b for i in IDS for b in (i, 1))]))
        )

        def send_next(c: _Client, now: float) -> None:
            while True:
                kind, data, expect = _request(rng)
                rep.sent[kind] = rep.sent.get(kind, 0) + 1
                c.sock.sendall(data)  # a few bytes: the socket buffer takes them
                if expect is not None:
                    c.kind, c.expect, c.deadline = kind, expect, now + TIMEOUT
                    c.buf.clear()
                    return

        start = time.monotonic()
        for c in clients:
            send_next(c, start)
        next_sample = start + WARMUP
        next_refusal = start + min(5.0, seconds / 2)
        end = start + seconds
        while (now := time.monotonic()) < end:
            for key, _ in sel.select(0.2):
                c = key.data
                try:
                    chunk = c.sock.recv(4096)
                except BlockingIOError:
                    continue
                if not chunk:
                    rep.failures.append(f"connection closed while waiting for {c.kind}")
                    sel.unregister(c.sock)
                    continue
                c.buf += chunk
                assert c.expect is not None
                if len(c.buf) >= 6 + c.expect[1]:
                    why = _check(bytes(c.buf), c.expect)
                    if why is not None:
                        rep.failures.append(f"{c.kind}: {why}")
                    else:
                        rep.answered[c.kind] = rep.answered.get(c.kind, 0) + 1
                    send_next(c, now)
            if now >= next_sample:
                rss = _rss_kb(proc.pid)
                rep.rss_kb_start = rep.rss_kb_start or rss
                rep.rss_kb_end = rss
                rep.rss_kb_max = max(rep.rss_kb_max, rss)
                next_sample = now + 1.0
                late = [c for c in clients if c.expect is not None and now > c.deadline]
                for c in late:  # counted, and that client stops
                    rep.failures.append(f"{c.kind}: no answer within {TIMEOUT} s")
                    c.expect = None
                    sel.unregister(c.sock)
            if now >= next_refusal:
                rep.refusals_tried += 1
                with socket.create_connection(addr, timeout=5) as extra:
                    got = b""
                    while chunk := extra.recv(256):
                        got += chunk
                    rep.refused += got.startswith(b"bioloid bus serve: refused")
                next_refusal = now + 10.0
        # the requests in flight at the end: each still gets its answer
        deadline = time.monotonic() + TIMEOUT
        waiting = {c for c in clients if c.expect is not None}
        while waiting and time.monotonic() < deadline:
            for key, _ in sel.select(0.2):
                c = key.data
                if c not in waiting:
                    continue
                with_chunk = c.sock.recv(4096)
                c.buf += with_chunk
                assert c.expect is not None
                if len(c.buf) >= 6 + c.expect[1]:
                    why = _check(bytes(c.buf), c.expect)
                    if why is None:
                        rep.answered[c.kind] = rep.answered.get(c.kind, 0) + 1
                    else:
                        rep.failures.append(f"{c.kind}: {why}")
                    waiting.discard(c)
        rep.failures += [f"{c.kind}: no answer at the end" for c in waiting]
        rep.rss_kb_end = _rss_kb(proc.pid)
        rep.rss_kb_max = max(rep.rss_kb_max, rep.rss_kb_end)
    finally:
        for c in clients:
            c.sock.close()
        sel.close()
        proc.send_signal(signal.SIGTERM)
        try:
            rep.server_exit = proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            rep.server_exit = proc.wait(10)
        proc.stdout.close()
    return rep


def main(argv: list[str]) -> int:
    seconds = float(argv[0]) if argv else 600.0
    connections = int(argv[1]) if len(argv) > 1 else 1000
    rep = soak(seconds, connections)
    out = asdict(rep) | {
        "requests": rep.requests,
        "expected": rep.expected,
        "answers": rep.answers,
        "in_flight_unanswered": rep.expected - rep.answers - len(rep.failures),
    }
    more = [f"... {len(rep.failures)} in all"] if len(rep.failures) > 20 else []
    out["failures"] = rep.failures[:20] + more
    print(json.dumps(out, indent=1))
    return 0 if not rep.failures and rep.server_exit == 0 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
