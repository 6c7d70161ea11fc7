"""Serve a :class:`~bioloid.bus.virtual.VirtualBus` on a pseudo-terminal or a TCP socket.

Any Protocol 1.0 client (the ROBOTIS SDK, pypot, :class:`~bioloid.bus.client.Bus`) opens
the pty path (or ``socket://host:port``) like a USB2Dynamixel. With ``realtime`` the bytes
are paced as on a UART at the baud rate (10 bits a byte, 8N1): an instruction occupies the
line for its length, a servo answers after its Return Delay Time, and the answer is
delivered when its last byte would have arrived. The Dynamixel bus is half duplex (one line
for both directions); the CM-5's RS-232 link is full duplex.

The server is one thread around ``select.epoll`` (no limit on descriptor numbers). Every
write is non-blocking: what the kernel does not take waits in the connection's own output
buffer, so a client that does not read its answers never holds up another client or the
shutdown; a TCP client whose unread answers pass ``max_output`` bytes is closed, with a log
line. On the pty, answers its full buffer cannot take are dropped (as on a real line).
Beyond ``max_clients`` TCP connections a new one gets a one-line refusal and is closed.
"""

from __future__ import annotations

import contextlib
import errno
import heapq
import os
import resource
import select
import socket
import sys
import time
import tty
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from bioloid import units
from bioloid.bus.loop import handled_signals
from bioloid.bus.state import STATE_FORMAT, EepromStore
from bioloid.bus.virtual import Reply
from bioloid.errors import InputError
from bioloid.io import check_writable

MAX_CLIENTS = 1000
"""TCP connections served at once (``--max-clients``); more are refused."""
MAX_OUTPUT = 1 << 20
"""Bytes of unread answers a TCP client may leave before it is closed (``--max-output``)."""
TICK = 0.1
"""Seconds between two calls of the server's ``tick`` (the bus clock kept up to date)."""
REFUSAL = b"bioloid bus serve: refused: %d clients already connected (--max-clients)\n"


class ByteEndpoint(Protocol):
    """A per-connection byte handler (Dynamixel or CM-5)."""

    def feed(self, data: bytes) -> list[Reply]:
        """Bytes in, answers out."""
        ...

    def expire(self) -> list[Reply]:
        """The line went idle."""
        ...


@dataclass
class LinePacer:
    """When answers reach the controller on a UART at ``baud`` (10 bits a byte).

    ``full_duplex``: requests and answers travel on separate lines (RS-232); otherwise one
    line carries both (the Dynamixel bus).
    """

    baud: float
    full_duplex: bool = False
    rx_free: float = 0.0
    tx_free: float = 0.0

    def schedule(
        self, now: float, n_in: int, replies: Sequence[Reply]
    ) -> list[tuple[float, bytes]]:
        """Times at which each answer's last byte arrives, for ``n_in`` bytes received ``now``."""
        bt = units.line_time_s(1, self.baud)
        if self.full_duplex:
            rx_end = max(now, self.rx_free) + n_in * bt
            self.rx_free = rx_end
        else:
            rx_end = max(now, self.tx_free) + n_in * bt
            self.tx_free = rx_end
        out = []
        t = rx_end
        for r in replies:
            start = max(t + r.delay, self.tx_free)
            end = start + len(r.data) * bt
            self.tx_free = t = end
            out.append((end, r.data))
        return out


class _Conn:
    """One client: a pty master or an accepted TCP socket."""

    __slots__ = ("closed", "endpoint", "fd", "name", "out", "pacer", "sock", "writing")

    def __init__(
        self, fd: int, endpoint: ByteEndpoint, pacer: LinePacer, sock: socket.socket | None,
        name: str,
    ) -> None:  # fmt: skip
        self.fd = fd
        self.endpoint = endpoint
        self.pacer = pacer
        self.sock = sock
        self.name = name
        self.out = bytearray()
        self.writing = False
        self.closed = False


def _log(message: str) -> None:
    print(f"bus serve: {message}", file=sys.stderr, flush=True)


class BusServer:
    """The byte pump between pty/TCP clients and the virtual bus endpoints.

    Parameters
    ----------
    endpoint_factory
        Makes a fresh endpoint per connection (the parser state is per connection).
    baud
        Line speed for ``realtime`` pacing (bit/s).
    realtime
        Pace answers as on a UART; otherwise answer as fast as possible.
    full_duplex
        RS-232 (CM-5) rather than the half-duplex Dynamixel bus, for pacing.
    idle
        Seconds of silence after which a partial packet is given up.
    on_stop
        Called once when serving ends (saves the state file).
    tick
        Called every ``tick_interval`` seconds, busy or idle (e.g.
        :meth:`~bioloid.bus.virtual.VirtualBus.sync`, which keeps the servos' time).
    max_clients
        TCP connections served at once; a further one is sent :data:`REFUSAL` and closed.
    max_output
        Bytes of unread answers a TCP client may leave in the server; past it the client
        is closed (with a log line). A pty keeps nothing: what its buffer cannot take is
        dropped (a log line a second at most).
    log
        Where the server's one-line notices go (default: stderr).
    """

    def __init__(
        self,
        endpoint_factory: Callable[[], ByteEndpoint],
        baud: float = 1_000_000,
        realtime: bool = False,
        full_duplex: bool = False,
        idle: float = 0.02,
        on_stop: Callable[[], None] | None = None,
        *,
        tick: Callable[[], None] | None = None,
        tick_interval: float = TICK,
        max_clients: int = MAX_CLIENTS,
        max_output: int = MAX_OUTPUT,
        log: Callable[[str], None] = _log,
    ) -> None:
        if not (isinstance(max_clients, int) and max_clients >= 1):
            raise InputError(f"--max-clients {max_clients!r}: expected a positive integer")
        if not (isinstance(max_output, int) and max_output >= 64):
            raise InputError(f"--max-output {max_output!r}: expected an integer >= 64 (bytes)")
        if not tick_interval > 0:
            raise InputError(f"tick interval must be positive, got {tick_interval!r}")
        self.endpoint_factory = endpoint_factory
        self.baud = baud
        self.realtime = realtime
        self.full_duplex = full_duplex
        self.idle = idle
        self.on_stop = on_stop
        self.tick = tick
        self.tick_interval = tick_interval
        self.max_clients = max_clients
        self.max_output = max_output
        self.log = log
        self.refused = 0
        """TCP connections refused so far (over ``max_clients``, or no descriptor left)."""
        self.dropped = 0
        """TCP clients closed for passing ``max_output``, and pty answers its full buffer
        could not take."""
        self._stop = False
        self._seq = 0
        self._ep = select.epoll()  # no FD_SETSIZE limit (select() failed past fd 1,023)
        self._conns: dict[int, _Conn] = {}
        self._timers: list[tuple[float, int, _Conn, bytes]] = []  # realtime answers
        self._rx: dict[_Conn, float] = {}  # input not yet expired, oldest first
        self._listener: socket.socket | None = None
        self._relisten = 0.0  # when to watch the listener again after EMFILE
        self._last_refusal_log = -1e9
        self._last_loss_log = -1e9
        self._lost_bytes = 0
        self._refused_logged = 0

    def stop(self, *_: Any) -> None:
        """Ask the loop to end (signal-safe)."""
        self._stop = True

    @property
    def clients(self) -> int:
        """Connections served now (the pty counts as one)."""
        return len(self._conns)

    # ----------------------------------------------------------------- connections
    def _add(self, fd: int, sock: socket.socket | None, name: str) -> _Conn:
        c = _Conn(fd, self.endpoint_factory(), LinePacer(self.baud, self.full_duplex), sock, name)
        self._conns[fd] = c
        self._ep.register(fd, select.EPOLLIN)
        return c

    def _close(self, c: _Conn) -> None:
        if c.closed:
            return
        c.closed = True
        self._rx.pop(c, None)
        self._conns.pop(c.fd, None)
        with contextlib.suppress(ValueError, OSError):
            self._ep.unregister(c.fd)
        if c.sock is not None:
            c.sock.close()
        c.out.clear()

    def _accept(self) -> None:
        srv = self._listener
        assert srv is not None
        for _ in range(256):
            try:
                sock, addr = srv.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                if exc.errno in (errno.EMFILE, errno.ENFILE, errno.ENOBUFS, errno.ENOMEM):
                    # no descriptor for it: stop watching the listener for a moment (the
                    # kernel keeps the connection queued) instead of spinning on it
                    self._refusal(f"cannot accept a connection: {exc.strerror}")
                    with contextlib.suppress(ValueError, OSError):
                        self._ep.unregister(srv.fileno())
                    self._relisten = time.monotonic() + 0.1
                return
            if len(self._conns) >= self.max_clients:
                with contextlib.suppress(OSError):
                    sock.setblocking(False)
                    sock.send(REFUSAL % self.max_clients)
                sock.close()
                self.refused += 1
                self._refusal(
                    f"refused {addr[0]}:{addr[1]}: {self.max_clients} clients already "
                    "connected (--max-clients)"
                )
                continue
            sock.setblocking(False)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._add(sock.fileno(), sock, f"{addr[0]}:{addr[1]}")

    def _refusal(self, message: str) -> None:
        """Log a refusal, at most one line a second (with the count since the last one)."""
        now = time.monotonic()
        if now - self._last_refusal_log >= 1.0:
            more = self.refused - self._refused_logged - 1
            extra = f" (and {more} more since the last notice)" if more > 0 else ""
            self.log(message + extra)
            self._last_refusal_log = now
            self._refused_logged = self.refused

    # ----------------------------------------------------------------- output
    def _send(self, c: _Conn, data: bytes) -> None:
        if c.sock is None:
            self._send_pty(c, data)
            return
        if c.out:
            c.out += data
        else:
            try:
                n = c.sock.send(data)
            except (BlockingIOError, InterruptedError):
                n = 0
            except OSError:
                self._close(c)  # the peer went away
                return
            if n == len(data):
                return
            c.out += memoryview(data)[n:]
            self._watch_write(c, True)
        if len(c.out) > self.max_output:
            self.dropped += 1
            self.log(
                f"closed client {c.name}: {len(c.out)} bytes of answers unread "
                f"(more than --max-output {self.max_output})"
            )
            self._close(c)

    def _send_pty(self, c: _Conn, data: bytes) -> None:
        """The pty is the line itself: what its buffer cannot take now is lost, as bytes
        nobody reads are on a real line (and no stale answer waits to be read later)."""
        try:
            n = os.write(c.fd, data)
        except (BlockingIOError, InterruptedError):
            n = 0
        except OSError:
            n = 0
        if n < len(data):
            self.dropped += 1
            self._lost_bytes += len(data) - n
            now = time.monotonic()
            if now - self._last_loss_log >= 1.0:
                self.log(
                    f"dropped {self._lost_bytes} bytes of answers: nobody reads the pty "
                    f"{c.name} (its buffer is full)"
                )
                self._last_loss_log = now
                self._lost_bytes = 0

    def _flush(self, c: _Conn) -> None:
        assert c.sock is not None
        try:
            n = c.sock.send(c.out)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._close(c)
            return
        del c.out[:n]
        if not c.out:
            self._watch_write(c, False)

    def _watch_write(self, c: _Conn, on: bool) -> None:
        if c.writing != on and not c.closed:
            c.writing = on
            self._ep.modify(c.fd, select.EPOLLIN | (select.EPOLLOUT if on else 0))

    def _emit(self, c: _Conn, now: float, n_in: int, replies: list[Reply]) -> None:
        if self.realtime:
            for t, data in c.pacer.schedule(now, n_in, replies):
                self._seq += 1
                heapq.heappush(self._timers, (t, self._seq, c, data))
        elif len(replies) == 1:
            self._send(c, replies[0].data)
        else:
            self._send(c, b"".join([r.data for r in replies]))

    # ----------------------------------------------------------------- input
    def _receive(self, c: _Conn, now: float) -> None:
        try:
            data = c.sock.recv(65536) if c.sock is not None else os.read(c.fd, 65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:
            if c.sock is not None:
                self._close(c)
            return
        rx = self._rx
        if c in rx:
            del rx[c]
        rx[c] = now
        replies = c.endpoint.feed(data)
        if replies:
            self._emit(c, now, len(data), replies)

    def _wait(self, timeout: float) -> list[tuple[int, int]]:
        if 0.0 < timeout < 0.01:
            # epoll rounds its timeout up to whole ms: wait on its descriptor with select's µs
            with contextlib.suppress(ValueError):
                select.select([self._ep.fileno()], [], [], timeout)
                timeout = 0.0
        return self._ep.poll(timeout)

    def _loop(self) -> None:
        timers, rx, idle = self._timers, self._rx, self.idle
        tick = self.tick
        wait_for = self._wait if self.realtime else self._ep.poll
        conns = self._conns
        readable = select.EPOLLIN | select.EPOLLHUP | select.EPOLLERR
        monotonic = time.monotonic
        now = monotonic()
        next_tick = now + self.tick_interval
        while not self._stop:
            wait = 0.05
            if timers:
                wait = min(wait, timers[0][0] - now)
            if rx:
                wait = min(wait, next(iter(rx.values())) + idle - now)
            if tick is not None:
                wait = min(wait, next_tick - now)
            events = wait_for(max(0.0, wait))
            now = monotonic()
            for fd, mask in events:
                c = conns.get(fd)
                if c is None:
                    if self._listener is not None and fd == self._listener.fileno():
                        self._accept()
                    continue
                if mask & select.EPOLLOUT:
                    self._flush(c)
                if mask & readable and not c.closed:
                    self._receive(c, now)
            if events:
                now = monotonic()  # an endpoint's work (a CM-5 pose: the physics) took time
            while timers and timers[0][0] <= now:
                _, _, c, data = heapq.heappop(timers)
                if not c.closed:
                    self._send(c, data)
            while rx:
                c, t = next(iter(rx.items()))
                if now - t < idle:
                    break
                del rx[c]
                replies = c.endpoint.expire()
                if replies:
                    self._emit(c, now, 0, replies)
            if tick is not None and now >= next_tick:
                tick()
                now = monotonic()
                next_tick = now + self.tick_interval
            if self._relisten and now >= self._relisten and self._listener is not None:
                self._relisten = 0.0
                self._ep.register(self._listener.fileno(), select.EPOLLIN)

    # ----------------------------------------------------------------- serving
    def _finish(self) -> None:
        for c in list(self._conns.values()):
            self._close(c)
        self._timers.clear()
        self._ep.close()
        if self.on_stop is not None:
            self.on_stop()

    def serve_pty(self, path: str | Path, ready: Callable[[str], None] | None = None) -> None:
        """Open a pseudo-terminal, make ``path`` a symlink to it, serve until stopped.

        ``ready`` is called with the pty's device name once the link is in place.
        """
        link = Path(path)
        if link.exists() and not link.is_symlink():
            raise InputError(
                f"--pty {link}: a file that is not a symlink is there; not replacing it"
            )
        check_writable(link)
        master, slave = os.openpty()
        tty.setraw(master)
        tty.setraw(slave)
        os.set_blocking(master, False)
        name = os.ttyname(slave)
        tmp = link.with_name(f".{link.name}.{os.getpid()}.tmp")
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        os.symlink(name, tmp)
        os.replace(tmp, link)
        try:
            with handled_signals(self.stop):
                self._add(master, None, name)
                if ready is not None:
                    ready(name)
                self._loop()
        finally:
            with contextlib.suppress(OSError):
                if os.readlink(link) == name:
                    link.unlink()
            self._conns.pop(master, None)  # closed below, with the slave
            self._finish()
            os.close(master)
            os.close(slave)

    def serve_tcp(
        self, host: str, port: int, ready: Callable[[str, int], None] | None = None
    ) -> None:
        """Listen on ``host:port`` (port 0: any free port) and serve each client.

        The soft limit on open files is raised (up to the hard limit) to fit ``max_clients``.
        """
        soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
        want = self.max_clients + 64
        if soft != resource.RLIM_INFINITY and soft < want:
            top = want if hard == resource.RLIM_INFINITY else min(hard, want)
            with contextlib.suppress(ValueError, OSError):
                resource.setrlimit(resource.RLIMIT_NOFILE, (top, hard))
        try:
            srv = socket.create_server((host, port), reuse_port=False, backlog=512)
        except OSError as exc:
            raise InputError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
        srv.setblocking(False)
        self._listener = srv
        try:
            with handled_signals(self.stop):
                self._ep.register(srv.fileno(), select.EPOLLIN)
                if ready is not None:
                    h, p = srv.getsockname()[:2]
                    ready(h, p)
                self._loop()
        finally:
            self._finish()
            srv.close()


__all__ = [
    "MAX_CLIENTS",
    "MAX_OUTPUT",
    "REFUSAL",
    "STATE_FORMAT",
    "TICK",
    "BusServer",
    "ByteEndpoint",
    "EepromStore",
    "LinePacer",
]
