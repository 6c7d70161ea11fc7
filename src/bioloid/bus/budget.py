"""How fast a bus can loop: bytes per cycle at 10 bits a byte (8N1), plus return delays.

Reproduces the thesis's eq. 2.1: the CM-5 relay answers ``(19 + 1) × 2`` bytes per cycle, so
at 57600 baud the loop can run at ``57600 / (20 × 2 × 10) = 144 Hz``. The humanoid's two
whole-body exchanges are counted the same way: ``pose`` (the PC on the 1 Mbps bus: a SYNC
WRITE of the goals, a READ of every position and of the sensor board's IMU block) and
``cm5-pose`` (:mod:`bioloid.bus.cm5pose`: one request of every goal, one answer of every
position and the IMU; ``cm5-pose10``: the same in the packed 10-bit frame).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from bioloid import units
from bioloid.bus.cm5 import reply_size
from bioloid.bus.cm5frames import IMU_LENGTH, pose_reply_size, pose_request_size
from bioloid.errors import InputError

Exchange = Literal[
    "cm5", "cm5-telemetry", "cm5-pose", "cm5-pose10", "sync-write-read", "read", "pose"
]
EXCHANGES: tuple[str, ...] = (
    "cm5", "cm5-telemetry", "cm5-pose", "cm5-pose10", "sync-write-read", "read", "pose"
)  # fmt: skip


@dataclass(frozen=True)
class Budget:
    """The loop-rate bound of one exchange.

    Attributes
    ----------
    exchange, baud, servos
        What was asked.
    bytes_per_cycle
        Bytes on the limiting line per cycle.
    delay_per_cycle
        Return delays per cycle (s).
    cycle_time
        Seconds per cycle (line time + delays).
    rate
        The bound on the loop rate (Hz).
    formula
        How it was counted, in words.
    """

    exchange: str
    baud: float
    servos: int
    bytes_per_cycle: int
    delay_per_cycle: float
    cycle_time: float
    rate: float
    formula: str


def budget(
    exchange: str,
    baud: float,
    servos: int,
    *,
    read_bytes: int = 2,
    write_bytes: int = 2,
    return_delay: float = 0.0,
    overlap: bool = True,
    slopes: bool = False,
) -> Budget:
    """The loop rate a bus allows for ``exchange``.

    Parameters
    ----------
    exchange
        ``cm5``: the thesis's relay, positions of every servo (eq. 2.1);
        ``cm5-telemetry``: Appendix B's one-servo answer (12 bytes);
        ``cm5-pose``: the humanoid's pose exchange (every goal out, every position and the
        IMU back, :mod:`bioloid.bus.cm5pose`); ``cm5-pose10``: the same, packed 10-bit words;
        ``sync-write-read``: one SYNC_WRITE of ``write_bytes`` per servo plus one READ of
        ``read_bytes`` per servo on the half-duplex Dynamixel bus;
        ``read``: the READs alone;
        ``pose``: ``sync-write-read`` plus one READ of the sensor board's IMU block.
    baud
        Line speed (bit/s).
    servos
        Number of servos.
    read_bytes, write_bytes
        Data bytes read / written per servo (Dynamixel exchanges).
    return_delay
        Each servo's Return Delay Time (s): the factory 500 µs, or 0.
    overlap
        CM-5 only: the PC's request overlaps the previous answer on full-duplex RS-232
        (one request kept ahead, as eq. 2.1 assumes): a cycle is the longer of the two
        frames; False adds the request's bytes (a loop that waits for each answer).
    slopes
        ``cm5-pose`` and ``cm5-pose10`` only: every request carries the compliance slopes too.
    """
    if not baud > 0:
        raise InputError(f"baud rate must be positive, got {baud!r}")
    if not isinstance(servos, int) or servos < 1:
        raise InputError(f"servos must be a positive integer, got {servos!r}")
    if not 0 <= return_delay <= 254 * units.RETURN_DELAY_S_PER_UNIT:
        raise InputError(f"return delay must be in 0..0.508 ms, got {return_delay!r} s")
    delays = 0.0
    if exchange == "cm5":
        n = reply_size("positions", servos) + (0 if overlap else 2)
        formula = f"(N + 1) x 2 bytes{'' if overlap else ' + 2 request bytes'} = {n} bytes"
    elif exchange == "cm5-telemetry":
        n = reply_size("telemetry", 1) + (0 if overlap else 2)
        formula = f"FF FF + 10 data bytes{'' if overlap else ' + 2 request bytes'} = {n} bytes"
    elif exchange in ("cm5-pose", "cm5-pose10"):
        packed = exchange == "cm5-pose10"
        req, ans = pose_request_size(servos, slopes, packed), pose_reply_size(servos, packed)
        n = max(req, ans) if overlap else req + ans
        if packed:
            what = "ceil(10N / 8) + 4" + (" + N" if slopes else "")
            words = "ceil(10(N + 5) / 8) + 4"
        else:
            what, words = ("3N + 4" if slopes else "2N + 4"), "2N + 14"
        formula = f"request {what} = {req} bytes, answer {words} = {ans} bytes; " + (
            f"full duplex, one request ahead: max = {n} bytes" if overlap else f"sum = {n} bytes"
        )
    elif exchange in ("sync-write-read", "read", "pose"):
        read_tx, read_rx = 8, 6 + read_bytes
        n = servos * (read_tx + read_rx)
        delays = servos * return_delay
        formula = f"N x (READ {read_tx} + status {read_rx}) bytes"
        if exchange in ("sync-write-read", "pose"):
            sync = 8 + servos * (1 + write_bytes)
            n += sync
            formula = f"SYNC_WRITE {sync} bytes + " + formula
        if exchange == "pose":
            imu = 8 + 6 + IMU_LENGTH
            n += imu
            delays += return_delay
            formula += f" + IMU READ {imu} bytes"
        who = "(N + 1)" if exchange == "pose" else "N"
        formula += f" = {n} bytes, + {who} x {1e6 * return_delay:.0f} us return delay"
    else:
        raise InputError(f"unknown exchange {exchange!r} (expected one of: {', '.join(EXCHANGES)})")
    line = units.line_time_s(n, baud)
    cycle = line + delays
    return Budget(
        exchange,
        float(baud),
        servos,
        n,
        delays,
        cycle,
        1.0 / cycle,
        formula + f"; rate = 1 / ({n} x 10 / {baud:g} + {delays:g} s)",
    )
