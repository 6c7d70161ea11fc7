"""A process pool that stops when told: Ctrl-C, SIGTERM, or the death of its parent.

:func:`map_jobs` runs ``fn(*job)`` for every job on worker processes, like
``ProcessPoolExecutor.map``, and calls ``each(result)`` in this process as each job finishes.
What it adds is the way it stops:

* **SIGINT or SIGTERM** (Ctrl-C, ``kill``, a CI timeout's first signal) in the parent: the
  queued jobs are cancelled, the running ones are ended (their workers get SIGTERM, then
  SIGKILL after :data:`GRACE` seconds), and :class:`Stopped` (a ``KeyboardInterrupt``) is
  raised once every worker is gone. What ``each`` was given is kept: the caller checkpoints
  there. A second signal while it stops, or within :data:`ABSORB` seconds after, is ignored,
  and a signal that arrives while ``each`` runs waits until ``each`` returns, so a
  checkpoint is never cut. A signal the process was started ignoring stays ignored.
* **The parent dies without a word** (SIGKILL, an OOM kill): every worker is started with
  Linux's ``PR_SET_PDEATHSIG`` (``prctl`` through ``ctypes``), so the kernel sends it SIGKILL
  when the parent goes. Where ``prctl`` is missing (not Linux), a thread in each worker polls
  the parent's pid every :data:`POLL` seconds and ends the worker when it changes.
* **The parent's pipe closes** (the parent exited): a worker waiting for its next job reads
  the end of its pipe and exits.
* Workers ignore SIGINT: a Ctrl-C on a terminal reaches the whole process group, and the
  parent, not each worker, decides what stops.

The pool is a few processes with one pipe each (not ``ProcessPoolExecutor``, whose manager
thread and wake-up pipe race with a worker ended from outside, Python 3.11), started from
the calling thread: the thread whose end ``PR_SET_PDEATHSIG`` watches.

With one worker the jobs run in this process, with the same signal handling.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from types import FrameType
from typing import Any, TypeVar, cast

from bioloid.errors import SimulationError

__all__ = [
    "ABSORB",
    "GRACE",
    "POLL",
    "StopGuard",
    "Stopped",
    "ignore_until_exit",
    "last_stop",
    "map_jobs",
    "stop_on_signals",
]

GRACE = 0.5
"""Seconds a worker has to end after SIGTERM before it is killed (SIGKILL)."""

POLL = 0.5
"""Seconds between two checks of the parent's pid, where ``prctl`` is not available."""

ABSORB = 5.0
"""Seconds after a stop during which a further SIGINT or SIGTERM is ignored (harmless)."""

_PR_SET_PDEATHSIG = 1

_T = TypeVar("_T")


class Stopped(KeyboardInterrupt):
    """The work was stopped by a signal (``signum``: ``SIGINT`` or ``SIGTERM``)."""

    def __init__(self, signum: int) -> None:
        global _last_stop
        self.signum = signum
        _last_stop = (signum, time.monotonic())
        super().__init__(f"stopped by {signal.Signals(signum).name}")


_last_stop: tuple[int, float] | None = None


def last_stop() -> int | None:
    """The signal that last stopped a pool of this process (:class:`Stopped`), or ``None``.

    For a caller that sees only the ``KeyboardInterrupt`` turned into an exit code (typer
    returns 130 for both signals): the command line's exit code is then 128 + this.
    """
    return None if _last_stop is None else _last_stop[0]


class StopGuard:
    """The state of :func:`stop_on_signals`: the first signal seen, and whether to hold it."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._held = 0

    def handler(self, signum: int, frame: FrameType | None) -> None:
        """The signal handler: raise :class:`Stopped` now, or record it while held."""
        first = self.signum is None
        if first:
            self.signum = signum
        if self._held or not first:
            return
        raise Stopped(signum)

    @contextmanager
    def protect(self) -> Iterator[None]:
        """Hold signals while the block runs; raise :class:`Stopped` after it if one came."""
        self._held += 1
        try:
            yield
        finally:
            self._held -= 1
        if self.signum is not None and not self._held:
            raise Stopped(self.signum)

    def hold(self) -> None:
        """Hold every later signal (while stopping: a second Ctrl-C does nothing)."""
        self._held += 1


@contextmanager
def stop_on_signals() -> Iterator[StopGuard]:
    """SIGINT and SIGTERM raise :class:`Stopped` in the main thread while the block runs.

    Outside the main thread (where Python cannot set signal handlers) the block runs with
    the handlers as they are.
    """
    guard = StopGuard()
    if threading.current_thread() is not threading.main_thread():
        yield guard
        return
    # a signal this process was started ignoring (nohup, `cmd &` in a script) stays ignored
    sigs = [s for s in (signal.SIGINT, signal.SIGTERM) if signal.getsignal(s) != signal.SIG_IGN]
    old = {s: signal.signal(s, guard.handler) for s in sigs}
    try:
        yield guard
    finally:
        for s, h in old.items():
            signal.signal(s, _absorb(h) if guard.signum is not None else h)


def ignore_until_exit() -> None:
    """Ignore SIGINT and SIGTERM from now on: for a process that ends after a stop.

    Python restores the default action of the signals it handles when it finalises (and a
    second SIGTERM would then kill it with status -15); an ignored signal stays ignored.
    """
    if threading.current_thread() is threading.main_thread():
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, signal.SIG_IGN)


def _absorb(old: Any) -> Any:
    """A handler that ignores a signal within :data:`ABSORB` s of the stop, then is ``old``."""
    if old is None:  # set from outside Python: nothing to restore
        return signal.SIG_DFL

    def handler(signum: int, frame: FrameType | None) -> None:
        if _last_stop is not None and time.monotonic() - _last_stop[1] < ABSORB:
            return  # the second Ctrl-C of an impatient user: the stop is under way
        signal.signal(signum, old)
        if callable(old):
            old(signum, frame)
        elif old == signal.SIG_DFL:
            os.kill(os.getpid(), signum)

    return handler


def _die_with_parent() -> bool:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux); True if done."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(POLL)
        if os.getppid() != parent:
            os._exit(1)


def _worker_init(parent: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if not _die_with_parent():
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def _worker_main(conn: Connection, parent: int) -> None:
    """A worker: run the jobs the parent sends until it sends ``None`` or its pipe closes."""
    _worker_init(parent)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):  # the parent is gone
            os._exit(1)
        if msg is None:
            return
        k, fn, args = msg
        try:
            reply: tuple[int, bool, Any] = (k, True, fn(*args))
        except Exception as exc:  # sent back, raised in the parent
            reply = (k, False, exc)
        try:
            conn.send(reply)
        except Exception as exc:  # a result or an exception that does not pickle
            conn.send((k, False, SimulationError(f"job {k}: its result cannot be sent: {exc}")))


def _end(procs: Sequence[BaseProcess], conns: Sequence[Connection], *, now: bool) -> None:
    """Let the workers go: ``now`` with SIGTERM (SIGKILL after GRACE), else when idle
    (SIGKILL for one that has not ended 10 s after it was told)."""
    for c in conns:
        try:
            if not now:
                c.send(None)
        except OSError:
            pass
    if now:
        for p in procs:
            if p.is_alive():
                p.terminate()
    deadline = time.monotonic() + GRACE
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()) if now else 10.0)
        if p.is_alive():
            p.kill()
            p.join(1.0)
    for c in conns:
        c.close()


def map_jobs(
    fn: Callable[..., _T],
    jobs: Sequence[tuple[Any, ...]],
    workers: int,
    each: Callable[[_T], None] | None = None,
) -> list[_T]:
    """``fn(*job)`` for every job, returned in the jobs' order, stoppable (module docstring).

    Parameters
    ----------
    fn
        A picklable function (module level).
    jobs
        Its arguments, one tuple a job.
    workers
        Worker processes; 1 runs the jobs in this process.
    each
        Called in this process with each result as its job finishes (in any order); signals
        wait while it runs.

    Returns
    -------
    list
        The results, in the order of ``jobs``.

    Raises
    ------
    Stopped
        On SIGINT or SIGTERM, once the queued jobs are cancelled and every worker is gone.
    SimulationError
        A worker process died (its exit code named).
    Exception
        The first exception a job raised, once the other workers are ended.
    """
    out: list[_T] = []
    with stop_on_signals() as guard:
        if workers == 1:
            for job in jobs:
                out.append(fn(*job))
                if each:
                    with guard.protect():
                        each(out[-1])
            return out
        ctx = multiprocessing.get_context()
        procs: list[BaseProcess] = []
        conns: list[Connection] = []
        todo = list(enumerate(jobs))[::-1]
        busy: dict[Connection, int] = {}
        got: dict[int, _T] = {}

        def feed(conn: Connection) -> None:
            if todo:
                k, job = todo.pop()
                conn.send((k, fn, job))
                busy[conn] = k

        try:
            for _ in range(max(1, min(workers, len(jobs)))):
                mine, theirs = ctx.Pipe(duplex=True)
                proc = ctx.Process(target=_worker_main, args=(theirs, os.getpid()), daemon=True)
                procs.append(proc)
                conns.append(mine)
                proc.start()
                theirs.close()
            for conn in conns:
                feed(conn)
            while busy:
                for ready in wait(list(busy)):
                    conn = cast(Connection, ready)
                    try:
                        k, ok, value = conn.recv()
                    except (EOFError, OSError):
                        dead = procs[conns.index(conn)]
                        dead.join(GRACE)
                        raise SimulationError(
                            f"a worker process died (exit code {dead.exitcode}) running job "
                            f"{busy[conn]}"
                        ) from None
                    del busy[conn]
                    if not ok:
                        raise value
                    got[k] = value
                    if each:
                        with guard.protect():
                            each(value)
                    feed(conn)
        except BaseException as exc:
            guard.hold()
            _end(procs, conns, now=True)
            if guard.signum is not None and not isinstance(exc, Stopped):
                # a worker ended by the same signal (sent to the whole group) broke a pipe
                raise Stopped(guard.signum) from None
            raise
        _end(procs, conns, now=False)
    return [got[k] for k in range(len(jobs))]
