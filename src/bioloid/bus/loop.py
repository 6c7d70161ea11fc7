"""A fixed-rate loop through the bus, and what it achieved: rate, period jitter, latency."""

from __future__ import annotations

import contextlib
import math
import signal
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from types import FrameType
from typing import Protocol

import numpy as np

from bioloid.bus.cm5 import CM5Client
from bioloid.bus.cm5pose import CM5PoseClient
from bioloid.errors import InputError


class Clock(Protocol):
    """What :func:`sleep_until` needs of a clock: the ``time`` module's two functions."""

    def monotonic(self) -> float:
        """Seconds on a clock that never goes back."""
        ...

    def sleep(self, seconds: float, /) -> None:
        """Wait ``seconds``."""
        ...


@contextlib.contextmanager
def handled_signals(handler: Callable[[int, FrameType | None], None]) -> Iterator[None]:
    """Run the block with ``handler`` on SIGINT and SIGTERM; put the old handlers back after.

    Call it in the main thread (where Python sets signal handlers).
    """
    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@dataclass(frozen=True)
class LoopReport:
    """What a loop achieved.

    Attributes
    ----------
    cycles
        Cycles run.
    nominal_rate
        The rate asked for (Hz); None when free-running.
    rate
        Achieved rate: (cycles - 1) / (last start - first start) (Hz).
    period_p50, period_p99
        Median and 99th percentile of the period (s).
    jitter_p50, jitter_p99
        Median and 99th percentile of |period - nominal| (s); free-running: |period - mean|.
    latency_p50, latency_p99, latency_mean
        Round trip of a cycle's bus transaction(s) (s).
    overruns
        Cycles whose transaction took longer than the period.
    missed
        Periods skipped because the loop woke more than a whole period late (a fixed-rate
        loop does not run the missed cycles back to back; it resumes on the next slot).
    elapsed
        Wall time from the loop's start (before its first request) to the end of its last
        transaction (s). A stall anywhere only lengthens it, so ``cycles / elapsed`` (free
        running) or ``(cycles - 1) / elapsed`` (paced) bounds the rate the line or the clock
        allowed even on a loaded machine, where ``rate`` can read high when the first cycle
        was late.
    """

    cycles: int
    nominal_rate: float | None
    rate: float
    period_p50: float
    period_p99: float
    jitter_p50: float
    jitter_p99: float
    latency_p50: float
    latency_p99: float
    latency_mean: float
    overruns: int
    missed: int = 0
    elapsed: float = 0.0


def loop_statistics(
    starts: Sequence[float], latencies: Sequence[float], nominal: float | None,
    missed: int = 0, elapsed: float | None = None,
) -> LoopReport:  # fmt: skip
    """What a loop achieved, from its cycles' start times and round-trip latencies.

    Parameters
    ----------
    starts
        Each cycle's start (s, monotonic clock).
    latencies
        Each cycle's round trip (s).
    nominal
        The rate asked for (Hz), or ``None`` when free-running (jitter is then about the
        mean period, and no overrun is counted).
    missed
        Slots skipped because the loop ran a whole period late.
    elapsed
        Wall time of the whole loop (s); default first start to last cycle's end.

    Returns
    -------
    LoopReport
        Rate, period and jitter percentiles (jitter = |period − 1/rate|), latency, overruns
        (a round trip longer than the period).
    """
    t = np.asarray(starts)
    lat = np.asarray(latencies)
    if len(t) < 2:
        raise InputError("a loop report needs at least 2 cycles")
    if elapsed is None:
        elapsed = float(t[-1] + lat[-1] - t[0])
    periods = np.diff(t)
    ref = 1.0 / nominal if nominal else float(periods.mean())
    dev = np.abs(periods - ref)
    return LoopReport(
        cycles=len(t),
        nominal_rate=nominal,
        rate=(len(t) - 1) / float(t[-1] - t[0]),
        period_p50=float(np.percentile(periods, 50)),
        period_p99=float(np.percentile(periods, 99)),
        jitter_p50=float(np.percentile(dev, 50)),
        jitter_p99=float(np.percentile(dev, 99)),
        latency_p50=float(np.percentile(lat, 50)),
        latency_p99=float(np.percentile(lat, 99)),
        latency_mean=float(lat.mean()),
        overruns=int(np.sum(lat > ref)) if nominal else 0,
        missed=missed,
        elapsed=elapsed,
    )


def sleep_until(deadline: float, clock: Clock | None = None) -> None:
    """Wait until ``clock.monotonic()`` reaches ``deadline``: sleep, then spin the last 0.5 ms.

    ``clock`` is anything with ``monotonic()`` and ``sleep(seconds)``: the ``time`` module
    (the default), or a caller's own (a simulated clock in a test).
    """
    c: Clock = clock if clock is not None else time
    while True:
        left = deadline - c.monotonic()
        if left <= 0:
            return
        c.sleep(left - 0.0005 if left > 0.001 else 0)


def run_loop(step: Callable[[int], object], cycles: int, rate: float | None = 100.0) -> LoopReport:
    """Call ``step(k)`` ``cycles`` times at ``rate`` Hz (absolute deadlines), or free-running.

    Deadlines are absolute (``t0 + k / rate``), so sleep errors do not accumulate; a cycle
    that starts more than a whole period late skips the missed slots (counted in
    ``missed``) rather than running them back to back.

    Parameters
    ----------
    step
        One cycle's bus work (e.g. sync-write goals, read positions); its duration is the
        cycle's round-trip latency.
    cycles
        How many cycles (at least 2).
    rate
        Hz; ``None`` or 0 runs as fast as the bus allows.
    """
    if not isinstance(cycles, int) or cycles < 2:
        raise InputError(f"cycles must be an integer >= 2, got {cycles!r}")
    if rate is not None and (not math.isfinite(rate) or rate < 0):
        raise InputError(f"rate must be a non-negative number of Hz, got {rate!r}")
    period = 1.0 / rate if rate else 0.0
    starts: list[float] = []
    lat: list[float] = []
    t0 = time.monotonic()
    slot = missed = 0
    for k in range(cycles):
        if period:
            deadline = t0 + slot * period
            late = time.monotonic() - deadline
            if late > period:  # a whole period late or more: resume on the next free slot
                skip = math.ceil(late / period)
                missed += skip
                slot += skip
                deadline = t0 + slot * period
            sleep_until(deadline)
        s = time.monotonic()
        step(k)
        starts.append(s)
        lat.append(time.monotonic() - s)
        slot += 1
    return loop_statistics(starts, lat, rate or None, missed, time.monotonic() - t0)


def run_cm5_stream(client: CM5Client, cycles: int, pipeline: int = 1) -> LoopReport:
    """Free-run the CM-5 relay with ``pipeline`` requests kept ahead of the answers.

    With one request ahead the PC's 2 bytes overlap the previous answer (full-duplex RS-232)
    and the rate approaches eq. 2.1's bound. Latency is request sent → its answer received.
    """
    return _stream(client.send, client.receive, cycles, pipeline)


def run_pose_stream(
    client: CM5PoseClient, goals: Sequence[int], cycles: int, pipeline: int = 1
) -> LoopReport:
    """Free-run the CM-5's pose exchange (:mod:`bioloid.bus.cm5pose`): the pose ``goals``
    (ticks) sent over and over with ``pipeline`` requests kept ahead of the answers, as
    :func:`run_cm5_stream` does for eq. 2.1's exchange (its bound: ``cm5-pose``, 115.2 Hz
    for 18 servos at 57600 baud)."""
    g = list(goals)
    return _stream(lambda: client.send_pose(g), client.receive, cycles, pipeline)


def _stream(
    send: Callable[[], object], receive: Callable[[], object], cycles: int, pipeline: int
) -> LoopReport:
    if not isinstance(cycles, int) or cycles < 2:
        raise InputError(f"cycles must be an integer >= 2, got {cycles!r}")
    if not isinstance(pipeline, int) or not 0 <= pipeline <= 8:
        raise InputError(f"pipeline must be an integer in 0..8, got {pipeline!r}")
    sent: list[float] = []
    got: list[float] = []
    for _ in range(min(cycles, pipeline + 1)):
        sent.append(time.monotonic())
        send()
    for _ in range(cycles):
        receive()
        got.append(time.monotonic())
        if len(sent) < cycles:
            sent.append(time.monotonic())
            send()
    lat = [g - s for g, s in zip(got, sent, strict=True)]
    return loop_statistics(got, lat, None, elapsed=got[-1] - sent[0])
