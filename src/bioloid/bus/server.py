"""Serve a :class:`~bioloid.bus.virtual.VirtualBus` on a pseudo-terminal or a TCP socket.

Any Protocol 1.0 client (the ROBOTIS SDK, pypot, :class:`~bioloid.bus.client.Bus`) opens
the pty path (or ``socket://host:port``) like a USB2Dynamixel. With ``realtime`` the bytes
are paced as on a UART at the baud rate (10 bits a byte, 8N1): an instruction occupies the
line for its length, a servo answers after its Return Delay Time, and the answer is
delivered when its last byte would have arrived. The Dynamixel bus is half duplex (one line
for both directions); the CM-5's RS-232 link is full duplex.
"""

from __future__ import annotations

import contextlib
import heapq
import json
import os
import selectors
import signal
import socket
import threading
import time
import tty
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any, Protocol

from bioloid import units
from bioloid.bus.virtual import Reply, VirtualAX12
from bioloid.errors import InputError
from bioloid.io import atomic_write_text, check_writable
from bioloid.protocol.table import EEPROM_SIZE

STATE_FORMAT = "bioloid-eeprom/1"


class ByteEndpoint(Protocol):
    """A per-connection byte handler (Dynamixel or CM-5)."""

    def feed(self, data: bytes) -> list[Reply]:
        """Bytes in, answers out."""
        ...

    def expire(self) -> list[Reply]:
        """The line went idle."""
        ...


class EepromStore:
    """EEPROM images of the virtual servos in a JSON file, rewritten atomically on change.

    The file maps each servo's configured id to its 24 EEPROM bytes (hex); a ``kill -9`` at
    any moment leaves either the old or the new file, never a partial one.

    :meth:`update` only records the image and wakes a writer thread, so the bus answers a
    write at once however slow the disk's fsyncs are; :meth:`close` (the server's exit)
    waits for that thread and writes the file one last time.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = check_writable(path)
        self._images: dict[str, bytes] = {}
        self._wake = threading.Condition()
        self._io = threading.Lock()  # one atomic write at a time
        self._pending = False
        self._closed = False
        self._writer: threading.Thread | None = None
        self._error: OSError | InputError | None = None
        if self.path.exists():
            try:
                data = json.loads(self.path.read_text(encoding="utf-8"))
                if data.get("format") != STATE_FORMAT:
                    raise ValueError(f"format is {data.get('format')!r}, expected {STATE_FORMAT!r}")
                for key, hexes in data["servos"].items():
                    image = bytes.fromhex(hexes)
                    if len(image) != EEPROM_SIZE:
                        raise ValueError(f"servo {key}: {len(image)} bytes, expected {EEPROM_SIZE}")
                    self._images[str(key)] = image
            except (ValueError, KeyError, TypeError, AttributeError) as exc:
                raise InputError(
                    f"state file {self.path} is not a bioloid EEPROM file: {exc}"
                ) from None

    def get(self, key: int | str) -> bytes | None:
        """The saved image of servo ``key`` (its configured id), if any."""
        with self._wake:
            return self._images.get(str(key))

    def update(self, key: int | str, image: bytes) -> None:
        """Record a new image; the writer thread rewrites the file atomically soon after.

        Raises
        ------
        OSError, InputError
            The writer thread's last write failed (the error it met).
        """
        with self._wake:
            self._raise_error()
            self._images[str(key)] = bytes(image)
            self._pending = True
            if not self._closed and self._writer is None:  # closed: only save() writes
                self._writer = threading.Thread(
                    target=self._write_loop, name=f"eeprom-store {self.path.name}", daemon=True
                )
                self._writer.start()
            self._wake.notify()

    def save(self) -> None:
        """Write the file now (atomically), with every image recorded so far."""
        with self._io:
            with self._wake:
                text = self._text()
                self._pending = False
            atomic_write_text(self.path, text)

    def close(self) -> None:
        """Stop the writer thread and write the file one last time.

        Raises
        ------
        OSError, InputError
            The writer thread's last write failed, or this one does.
        """
        with self._wake:
            self._closed = True
            self._wake.notify()
            writer = self._writer
        if writer is not None:
            writer.join()
        with self._wake:
            self._raise_error()
        self.save()

    def bind(self, servo: VirtualAX12, key: int) -> None:
        """Save ``servo``'s EEPROM under ``key`` whenever it changes."""
        servo.on_eeprom_change = lambda s: self.update(key, s.eeprom())

    def _text(self) -> str:
        body = {
            "format": STATE_FORMAT,
            "servos": {
                k: v.hex() for k, v in sorted(self._images.items(), key=lambda kv: int(kv[0]))
            },
        }
        return json.dumps(body, indent=1) + "\n"

    def _raise_error(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def _write_loop(self) -> None:
        while True:
            with self._wake:
                while not self._pending and not self._closed:
                    self._wake.wait()
                if not self._pending:
                    return
            try:
                self.save()
            except (OSError, InputError) as exc:
                with self._wake:
                    self._error = exc
                    self._pending = False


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


@dataclass
class _Conn:
    fd: int
    endpoint: ByteEndpoint
    pacer: LinePacer
    sock: socket.socket | None = None
    last_rx: float = 0.0
    queue: list[tuple[float, int, bytes]] = field(default_factory=list)


class BusServer:
    """The byte pump between a pty/TCP client and the virtual bus endpoints.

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
    """

    def __init__(
        self,
        endpoint_factory: Callable[[], ByteEndpoint],
        baud: float = 1_000_000,
        realtime: bool = False,
        full_duplex: bool = False,
        idle: float = 0.02,
        on_stop: Callable[[], None] | None = None,
    ) -> None:
        self.endpoint_factory = endpoint_factory
        self.baud = baud
        self.realtime = realtime
        self.full_duplex = full_duplex
        self.idle = idle
        self.on_stop = on_stop
        self._stop = False
        self._seq = 0
        self._sel = selectors.SelectSelector()  # µs timeouts (epoll rounds to ms)

    def stop(self, *_: Any) -> None:
        """Ask the loop to end (signal-safe)."""
        self._stop = True

    @contextlib.contextmanager
    def _signals(self) -> Iterator[None]:
        def handler(signum: int, frame: FrameType | None) -> None:
            self.stop()

        old = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGINT)}
        try:
            yield
        finally:
            for s, h in old.items():
                signal.signal(s, h)

    def _conn(self, fd: int, sock: socket.socket | None = None) -> _Conn:
        c = _Conn(fd, self.endpoint_factory(), LinePacer(self.baud, self.full_duplex), sock)
        self._sel.register(fd, selectors.EVENT_READ, c)
        return c

    def _emit(self, c: _Conn, now: float, n_in: int, replies: list[Reply]) -> None:
        if not replies:
            return
        if self.realtime:
            for t, data in c.pacer.schedule(now, n_in, replies):
                self._seq += 1
                heapq.heappush(c.queue, (t, self._seq, data))
        else:
            self._write(c, b"".join(r.data for r in replies))

    def _write(self, c: _Conn, data: bytes) -> None:
        try:
            if c.sock is not None:
                c.sock.sendall(data)
            else:
                os.write(c.fd, data)
        except (BlockingIOError, OSError):
            pass  # nobody reading: the bytes are lost, as on a real line

    def _loop(self, conns: dict[int, _Conn], on_accept: Callable[[], None] | None) -> None:
        while not self._stop:
            now = time.monotonic()
            wait = 0.05
            for c in conns.values():
                while c.queue and c.queue[0][0] <= now:
                    self._write(c, heapq.heappop(c.queue)[2])
                if c.queue:
                    wait = min(wait, c.queue[0][0] - now)
                if c.last_rx:
                    wait = min(wait, max(0.0, c.last_rx + self.idle - now))
            for key, _ in self._sel.select(max(0.0, wait)):
                c = key.data
                if c is None:
                    if on_accept is not None:
                        on_accept()
                    continue
                try:
                    data = c.sock.recv(65536) if c.sock is not None else os.read(c.fd, 65536)
                except (BlockingIOError, InterruptedError):
                    continue
                except OSError:
                    data = b""
                if not data:
                    if c.sock is not None:
                        self._sel.unregister(c.fd)
                        c.sock.close()
                        del conns[c.fd]
                    continue
                now = time.monotonic()
                c.last_rx = now
                self._emit(c, now, len(data), c.endpoint.feed(data))
            now = time.monotonic()
            for c in list(conns.values()):
                if c.last_rx and now - c.last_rx >= self.idle:
                    c.last_rx = 0.0
                    self._emit(c, now, 0, c.endpoint.expire())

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
        conns: dict[int, _Conn] = {}
        try:
            with self._signals():
                conns[master] = self._conn(master)
                if ready is not None:
                    ready(name)
                self._loop(conns, None)
        finally:
            with contextlib.suppress(OSError):
                if os.readlink(link) == name:
                    link.unlink()
            self._sel.close()
            os.close(master)
            os.close(slave)
            if self.on_stop is not None:
                self.on_stop()

    def serve_tcp(
        self, host: str, port: int, ready: Callable[[str, int], None] | None = None
    ) -> None:
        """Listen on ``host:port`` (port 0: any free port) and serve each client."""
        try:
            srv = socket.create_server((host, port), reuse_port=False)
        except OSError as exc:
            raise InputError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
        srv.setblocking(False)
        conns: dict[int, _Conn] = {}

        def accept() -> None:
            try:
                sock, _ = srv.accept()
            except BlockingIOError:
                return
            sock.setblocking(True)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            conns[sock.fileno()] = self._conn(sock.fileno(), sock)

        try:
            with self._signals():
                self._sel.register(srv.fileno(), selectors.EVENT_READ, None)
                if ready is not None:
                    h, p = srv.getsockname()[:2]
                    ready(h, p)
                self._loop(conns, accept)
        finally:
            for c in conns.values():
                if c.sock is not None:
                    c.sock.close()
            self._sel.close()
            srv.close()
            if self.on_stop is not None:
                self.on_stop()
