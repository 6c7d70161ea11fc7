"""The controller loop through a Dynamixel bus: the handstand on a virtual or a real gymnast.

Each cycle (one every ``1/rate`` seconds, absolute deadlines):

1. READ 4 bytes at address 36 (Present Position, Present Speed) of every servo, and of the
   sensor board (:mod:`bioloid.bus.physics`: the hands' angle and the KRG3 gyro rate);
2. estimate the state exactly as :class:`bioloid.simulation.sensors.Sensors` does with
   quantised encoders and gyro: joint angles and rates from the servos (the mean of a joint's
   servos), the hands' angle from the board (or integrated from the gyro: ``hands="gyro"``),
   q̇1 = gyro − (q̇2 + … up to the gyro's link);
3. ``controller.compute(k/rate, measurement)`` — the same :class:`Controller` objects the
   simulator runs, unchanged;
4. torques → wheel-mode speed units by :meth:`bioloid.servo.ax12.JointActuator.command`
   (eq. 3.3 inverted, each of a joint's servos taking half), one SYNC WRITE of Moving Speed;
5. a log row: timestamps, what was read (raw), the estimate, what was sent (raw), the period
   and the round-trip latency (start of the reads to the end of the SYNC WRITE).

The run stops at the end of ``duration``, or early — torque disabled on every servo with a
broadcast WRITE of Torque Enable = 0 (best effort), the reason in the log — on a lost reply
(after the bus's bounded retries), a status packet with error bits, a corrupt answer, a
fall (the estimated CoG past ``fall_angle``), an actuated joint past its limit (§4.1, as the
direct simulation checks), a non-finite controller output, SIGINT or
SIGTERM.
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any, Literal, TextIO, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from bioloid import units
from bioloid.bus import Bus, LoopReport, handled_signals, loop_statistics, sleep_until
from bioloid.bus.physics import BOARD_ID, PRESENT_ANGLE
from bioloid.control.base import Controller, Measurement
from bioloid.dynamics import PlanarChain
from bioloid.errors import BusError, BusTimeoutError, InputError, ProtocolError, ServoError
from bioloid.io import atomic_path, check_writable
from bioloid.protocol.table import register
from bioloid.robots import ChainRobot
from bioloid.servo.ax12 import JointActuator
from bioloid.simulation.task import FALL_ANGLE
from bioloid.studies.scenarios import DEFAULT_X0
from bioloid.units import FloatArray

try:  # a vanished pseudo-terminal raises termios.error from pyserial's buffer flush
    import termios

    _PORT_ERRORS: tuple[type[BaseException], ...] = (OSError, termios.error)
except ImportError:  # pragma: no cover - not POSIX
    _PORT_ERRORS = (OSError,)

READ_ADDRESS = 36
"""Every cycle reads 4 bytes here: Present Position and Present Speed (servo) or the hands'
angle and the gyro rate (sensor board)."""


@dataclass(frozen=True)
class _RunOutcome:
    """How a run through the bus went: what every runner reports.

    Attributes
    ----------
    ok
        True when the run lasted its whole duration.
    stop
        ``"completed"``, or why it stopped early (each runner's report lists its stops).
    reason
        One line saying why it stopped.
    cycles
        Cycles whose command went out.
    duration
        Time the commands covered (s).
    loop
        Achieved rate, period and jitter percentiles, round-trip latency (None under 2 cycles).
    torque_off
        ``"sent"`` when the Torque Enable = 0 left, else why it could not.
    """

    ok: bool
    stop: str
    reason: str
    cycles: int
    duration: float
    loop: LoopReport | None
    torque_off: str

    def _common(self) -> dict[str, Any]:
        return {
            "ok": self.ok,
            "stop": self.stop,
            "reason": self.reason,
            "cycles": self.cycles,
            "duration": self.duration,
            "loop": _loop_dict(self.loop),
            "torque_off": self.torque_off,
        }


@dataclass(frozen=True)
class RunReport(_RunOutcome):
    """How a handstand run went: the fields of every run report (``ok``, ``stop``: one of
    ``"completed"``, ``"fell"``, ``"limit"``, ``"timeout"``, ``"servo-error"``,
    ``"bus-error"``, ``"protocol-error"``, ``"diverged"``, ``"sigint"`` or ``"sigterm"``,
    ``reason``, ``cycles``: SYNC WRITEs sent, ``duration``: cycles / rate, ``loop``,
    ``torque_off``: the broadcast's), and these.

    Attributes
    ----------
    final_q
        The last estimated joint angles (rad).
    final_cog_angle
        The estimated CoG's angle from the vertical at the end (rad).
    log
        The CSV log written (or None).
    """

    final_q: tuple[float, ...]
    final_cog_angle: float
    log: str | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values."""
        return {
            **self._common(),
            "final_q": list(self.final_q),
            "final_cog_angle": self.final_cog_angle,
            "log": self.log,
        }


def loop_report(starts: ArrayLike, latencies: ArrayLike, rate: float) -> LoopReport:
    """Rate, period and jitter percentiles, latency, as :func:`bioloid.bus.run_loop` reports
    them (:func:`bioloid.bus.loop_statistics`: jitter = |period − 1/rate|; an overrun is a
    round trip longer than the period)."""
    t = np.asarray(starts, dtype=float).tolist()
    return loop_statistics(t, np.asarray(latencies, dtype=float).tolist(), rate)


class _Stop(Exception):
    def __init__(self, stop: str, reason: str) -> None:
        super().__init__(reason)
        self.stop = stop
        self.reason = reason


def _stop_reason(exc: BaseException) -> tuple[str, str] | None:
    """How a run through the bus stops on ``exc``: ``(stop, reason)``, or None for an error
    that is not the bus's (a bug or bad data: the caller turns torque off and re-raises)."""
    if isinstance(exc, _Stop):
        return exc.stop, exc.reason
    if isinstance(exc, BusTimeoutError):
        return "timeout", f"lost reply: {exc}"
    if isinstance(exc, ServoError):
        return "servo-error", f"error bits from the bus: {exc}"
    if isinstance(exc, ProtocolError):
        return "protocol-error", f"corrupt answer: {exc}"
    if isinstance(exc, BusError):
        return "bus-error", f"bus failed: {exc}"
    if isinstance(exc, _PORT_ERRORS):
        return "bus-error", f"bus failed: the port failed: {exc}"
    return None


def _sent(fn: Callable[[], object]) -> str:
    """Call ``fn`` (a command that may get no answer): ``"sent"``, or why it failed."""
    try:
        fn()
    except (BusError, ProtocolError) as exc:
        return f"failed: {exc}"
    except _PORT_ERRORS as exc:
        return f"failed: the port failed: {exc}"
    return "sent"


def _answer_at_once(bus: Bus, ids: Sequence[int], board_id: int) -> None:
    """Ping every servo and the sensor board (a :class:`_Stop` naming the first that does not
    answer), then Return Delay 0 on each."""
    for ident in [*ids, board_id]:
        try:
            bus.ping(ident)
        except BusTimeoutError:
            what = "sensor board" if ident == board_id else "servo"
            raise _Stop("timeout", f"{what} {ident} does not answer") from None
    for ident in [*ids, board_id]:
        bus.write_raw(ident, "return_delay_time", 0)


class _Timing:
    """The cycles' start times and round trips (s), for the run's :class:`LoopReport`."""

    def __init__(self) -> None:
        self.starts: list[float] = []
        self.lats: list[float] = []

    def record(self, start: float, end: float) -> float:
        """A cycle that ran from ``start`` to ``end``: its period (NaN for the first)."""
        period = start - self.starts[-1] if self.starts else math.nan
        self.starts.append(start)
        self.lats.append(end - start)
        return period

    def report(self, rate: float, missed: int = 0) -> LoopReport | None:
        """:func:`bioloid.bus.loop_statistics` of the cycles (None under 2)."""
        if len(self.starts) < 2:
            return None
        return loop_statistics(self.starts, self.lats, rate, missed)


def _log_stop(fh: TextIO | None, what: str, torque: str) -> None:
    if fh is not None:
        fh.write(f"# stop: {what}; torque off: {torque}\n")
        fh.flush()


def _stopped(exc: Exception, torque_off: Callable[[], str], fh: TextIO | None) -> tuple[str, str]:
    """``(stop, reason)`` of a run ended by ``exc`` (:func:`_stop_reason`); an error that is
    not the bus's (a bug or bad data) turns torque off first, is logged, then re-raised."""
    stopped = _stop_reason(exc)
    if stopped is None:
        _log_stop(fh, f"error: {exc!r}", torque_off())
        raise exc
    return stopped


R = TypeVar("R")


def _logged(
    duration: float,
    log: str | Path | None,
    header: Sequence[str],
    body: Callable[[TextIO | None, dict[str, str], str | None], R],
) -> R:
    """``body(fh, flag, name)`` for a run of ``duration`` seconds (checked), with the log
    open in a temporary file (``fh``, its ``header`` written; None without a log) that
    replaces ``log`` (``name``) once the run has ended, and SIGINT / SIGTERM setting
    ``flag["signal"]``."""
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise InputError(f"--duration {duration!r}: expected a positive number of seconds")
    if log is not None:
        check_writable(Path(log))
    flag: dict[str, str] = {}
    with contextlib.ExitStack() as stack:
        fh: TextIO | None = None
        if log is not None:
            tmp = stack.enter_context(atomic_path(Path(log)))
            fh = stack.enter_context(open(tmp, "w", encoding="utf-8", newline=""))
            fh.write(",".join(header) + "\n")
        stack.enter_context(_signals(flag))
        return body(fh, flag, None if log is None else str(log))


def _loop_dict(loop: LoopReport | None) -> dict[str, Any] | None:
    """A loop report's fields, JSON-ready."""
    if loop is None:
        return None
    return {k: getattr(loop, k) for k in loop.__dataclass_fields__}


@contextlib.contextmanager
def _signals(flag: dict[str, str]) -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        flag["signal"] = "sigint" if signum == signal.SIGINT else "sigterm"

    with handled_signals(handler):
        yield


def palindrome_order(joint_ids: Sequence[Sequence[int]], board_id: int) -> list[int]:
    """The read order that centres every joint's servos on the board's read.

    Joint by joint (the gyro's joints first, innermost), half of a joint's servos go just
    before the board and half just after, mirrored: ``[(1, 2), (11, 12)]`` gives
    ``[11, 1, board, 2, 12]``. With reads equally spaced in time, the mean read time of each
    joint with an even number of servos is the board's (a joint's odd servo goes to the
    shorter side).
    """
    left: list[int] = []
    right: list[int] = []
    for ids in joint_ids:
        ids = list(ids)
        half = len(ids) // 2
        left += ids[:half]
        right += ids[len(ids) - half :]
        if len(ids) % 2:
            (left if len(left) <= len(right) else right).append(ids[half])
    return [*reversed(left), board_id, *right]


class HandstandRunner:
    """The handstand controller through a :class:`~bioloid.bus.Bus`.

    Parameters
    ----------
    bus
        The bus (a pty, a serial port, ``socket://``; or in memory).
    controller
        Any :class:`~bioloid.control.base.Controller`; its ``ts`` must be ``1/rate``.
    robot
        The chain robot (servo ids per joint, gyro link and resolution, CoG for falls).
    rate
        Loop rate (Hz).
    board_id
        The sensor board's id.
    hands
        Where the hands' angle q1 comes from: ``"board"`` — the sensor board's angle channel
        (the virtual gymnast has it: the simulator's q1, as the thesis's simulator fed its
        controller); ``"gyro"`` — the torso's absolute angle integrated from the gyro rate
        (q1 = θ̂ − q2, θ̂ advanced by ``rate reading / rate`` each cycle), from ``hands_start``:
        what a real robot, with no encoder on the hands, can do.
    hands_start
        ``hands="gyro"``: q1 at the first cycle (rad; the scenarios start at π/2 + 0.08).
    fall_angle
        Estimated CoG angle from the vertical that ends the run (rad).
    pace
        Wait for each cycle's deadline; ``False`` runs cycles back to back (for a lockstep
        virtual bus, where the physics moves one period per SYNC WRITE, not with the clock).
    """

    def __init__(
        self,
        bus: Bus,
        controller: Controller,
        robot: ChainRobot,
        *,
        rate: float = 100.0,
        board_id: int = BOARD_ID,
        fall_angle: float = FALL_ANGLE,
        pace: bool = True,
        hands: Literal["board", "gyro"] = "board",
        hands_start: float = math.pi / 2 + DEFAULT_X0[0],
    ) -> None:
        if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
            raise InputError(f"--rate {rate!r}: expected a positive loop rate in Hz")
        if abs(float(controller.ts) * rate - 1.0) > 1e-9:
            raise InputError(
                f"controller ts = {controller.ts!r} s does not match the loop rate {rate!r} Hz"
            )
        self.bus = bus
        self.controller = controller
        self.robot = robot
        self.rate = float(rate)
        self.period = 1.0 / self.rate
        self.board_id = board_id
        self.fall_angle = fall_angle
        self.pace = pace
        if hands not in ("board", "gyro"):
            raise InputError(f"--hands {hands!r}: expected board or gyro")
        if not math.isfinite(hands_start):
            raise InputError(f"--hands-start {hands_start!r}: expected an angle in rad")
        self.hands = hands
        self.hands_start = float(hands_start)
        self._torso: float | None = None
        self._last_gyro = 0.0
        self.act = np.array([j.actuated for j in robot.joints])
        self.joint_ids = [tuple(j.servo_ids) for j in robot.joints if j.actuated]
        if any(not ids for ids in self.joint_ids):
            raise InputError(f"robot {robot.name}: every actuated joint needs servo ids")
        self.ids = [i for ids in self.joint_ids for i in ids]
        self.actuators = [JointActuator(servos=len(ids)) for ids in self.joint_ids]
        self.gyro_link = robot.gyro_link
        self.gyro_step = robot.gyro_resolution
        # The reads of a cycle are sequential (≈ 0.4-0.9 ms apart over a pty) while the
        # estimate must be of one instant: the state of the lockstep bus and the simulator.
        # Read them in a palindrome about the board, [11, 1, board, 2, 12]: the mean of each
        # joint's two servos then falls at the gyro's instant (to first order: within a
        # cycle the torques are constant, so the rates are linear in time), and q̇1 = gyro − q̇2
        # mixes no instants. With the hips read last (reads 0.75 ms apart, the hips 1.5-2.3
        # ms after the gyro) the real-time handstand fell within a second.
        self.read_order = palindrome_order(self.joint_ids, board_id)
        self.cog = PlanarChain(robot.view("real", friction=False))
        self.lower, self.upper = robot.lower, robot.upper
        self._moving_speed = register("moving_speed")

    # ------------------------------------------------------------------ pieces
    def setup(self) -> None:
        """Ping every servo and the board; Return Delay 0 (answer at once: the loop's
        latency), wheel mode, Moving Speed 0, torque on."""
        _answer_at_once(self.bus, self.ids, self.board_id)
        for ident in self.ids:
            self.bus.write_raw(ident, "cw_angle_limit", 0)
            self.bus.write_raw(ident, "ccw_angle_limit", 0)
            self.bus.write_raw(ident, "moving_speed", 0)
            self.bus.write_raw(ident, "torque_enable", 1)

    def read(self) -> dict[int, bytes]:
        """One cycle's READs: 4 bytes at :data:`READ_ADDRESS` of every servo and the board,
        in :attr:`read_order`."""
        return {i: self.bus.read_bytes(i, READ_ADDRESS, 4) for i in self.read_order}

    def estimate(self, t: float, raw: dict[int, bytes]) -> Measurement:
        """The measurement, as the simulator's quantised sensors make it."""
        n = self.robot.n
        q = np.zeros(n)
        qd = np.zeros(n)
        idx = np.flatnonzero(self.act)
        for j, ids in zip(idx, self.joint_ids, strict=True):
            angles = [units.ticks_to_rad(int.from_bytes(raw[i][0:2], "little")) for i in ids]
            rates = [units.speed_to_rads(int.from_bytes(raw[i][2:4], "little")) for i in ids]
            q[j] = float(np.mean(angles))
            qd[j] = float(np.mean(rates))
        b = raw[self.board_id]
        gyro = units.decode_signed(int.from_bytes(b[2:4], "little")) * self.gyro_step
        k = self.gyro_link
        if self.hands == "board":
            q[0] = int.from_bytes(b[PRESENT_ANGLE - READ_ADDRESS : 2], "little", signed=True)
            q[0] *= units.RAD_PER_TICK
        else:
            up = float(q[1 : k + 1].sum())  # the gyro body's angle relative to the arms
            if self._torso is None:
                self._torso = self.hands_start + up
            else:
                self._torso += self._last_gyro * self.period
            self._last_gyro = gyro
            q[0] = self._torso - up
        qd[0] = gyro - float(qd[1 : k + 1].sum())
        return Measurement(t=t, q=q, qd=qd, encoders=q[self.act].copy(), gyro=float(gyro))

    def commands(self, u: FloatArray) -> dict[int, int]:
        """Per-servo Moving Speed registers (wheel mode, sign-magnitude) for torques ``u``."""
        out: dict[int, int] = {}
        for act, ids, tau in zip(self.actuators, self.joint_ids, u, strict=True):
            cmd = act.command(float(tau))
            for i, c in zip(ids, cmd, strict=True):
                out[i] = units.encode_signed(int(c))
        return out

    def torque_off(self) -> str:
        """Broadcast Torque Enable = 0 (best effort): ``"sent"`` or why not."""
        return _sent(lambda: self.bus.broadcast_write("torque_enable", 0, raw=True))

    def cog_angle(self, q: FloatArray) -> float:
        """The estimated CoG's angle from the vertical through the bar (rad)."""
        x, y = self.cog.com(q)
        return float(math.atan2(float(x), float(y)))

    # ------------------------------------------------------------------ the loop
    def _header(self) -> list[str]:
        n = self.robot.n
        cols = ["cycle", "t", "wall", "period", "latency"]
        cols += [f"pos_{i}" for i in self.ids] + [f"speed_{i}" for i in self.ids]
        cols += ["board_angle", "board_rate"]
        cols += [f"q{i + 1}" for i in range(n)] + [f"qd{i + 1}" for i in range(n)]
        names = [j.name for j in self.robot.joints if j.actuated]
        cols += [f"u_{nm}" for nm in names] + [f"cmd_{i}" for i in self.ids]
        return cols

    def run(self, duration: float, log: str | Path | None = None) -> RunReport:
        """Run for ``duration`` seconds (``round(duration·rate)`` cycles after the first).

        The log (CSV, one row a cycle, flushed as it goes into a temporary file) replaces
        ``log`` only when the run has ended, with a last ``# stop: ...`` line; a run killed
        with SIGKILL leaves the previous file intact.
        """
        return _logged(
            duration,
            log,
            self._header(),
            lambda fh, flag, name: self._run(round(duration * self.rate) + 1, fh, flag, name),
        )

    def _run(
        self, n_cycles: int, fh: TextIO | None, flag: dict[str, str], log: str | None
    ) -> RunReport:
        timing = _Timing()
        stop, reason = "completed", ""
        q_last = np.full(self.robot.n, math.nan)
        cycles = 0
        try:
            self.setup()
            # warm up (first calls of numpy/MuJoCo paths cost ~10 ms) while the gymnast is
            # still held, then start from a clean controller and estimator
            meas = self.estimate(0.0, self.read())
            self.cog_angle(meas.q)
            self.commands(np.asarray(self.controller.compute(0.0, meas), dtype=float))
            self.controller.reset()
            self._torso, self._last_gyro = None, 0.0
            t0 = time.monotonic()
            for k in range(n_cycles):
                if flag:
                    raise _Stop(flag["signal"], f"stopped by {flag['signal'].upper()}")
                if self.pace:
                    sleep_until(t0 + k * self.period, time)
                s = time.monotonic()
                t = k * self.period
                raw = self.read()
                meas = self.estimate(t, raw)
                q_last = meas.q
                phi = self.cog_angle(meas.q)
                if abs(phi) > self.fall_angle:
                    raise _Stop(
                        "fell",
                        f"fell at {t:.2f} s: estimated CoG {math.degrees(phi):+.0f}° from the "
                        f"vertical (limit {math.degrees(self.fall_angle):.0f}°)",
                    )
                bad = np.flatnonzero(self.act & ((meas.q < self.lower) | (meas.q > self.upper)))
                if bad.size:
                    j = int(bad[0])
                    raise _Stop(
                        "limit",
                        f"{self.robot.joints[j].name} past its limit at {t:.2f} s "
                        f"({math.degrees(meas.q[j]):.1f}° outside "
                        f"{math.degrees(self.lower[j]):.1f}°…{math.degrees(self.upper[j]):.1f}°)",
                    )
                u = np.asarray(self.controller.compute(t, meas), dtype=float).reshape(-1)
                if not np.all(np.isfinite(u)):
                    raise _Stop("diverged", f"controller output not finite at {t:.3f} s")
                cmd = self.commands(u)
                self.bus.sync_write(self._moving_speed, cmd, raw=True)
                e = time.monotonic()
                cycles += 1
                period = timing.record(s, e)
                if fh is not None:
                    row: list[float | int] = [k, t, s - t0, period, e - s]
                    row += [int.from_bytes(raw[i][0:2], "little") for i in self.ids]
                    row += [int.from_bytes(raw[i][2:4], "little") for i in self.ids]
                    b = raw[self.board_id]
                    row += [int.from_bytes(b[0:2], "little", signed=True)]
                    row += [int.from_bytes(b[2:4], "little")]
                    row += [*meas.q.tolist(), *meas.qd.tolist(), *u.tolist()]
                    row += [cmd[i] for i in self.ids]
                    fh.write(",".join(repr(v) for v in row) + "\n")
                    fh.flush()
            reason = f"ran {cycles} cycles ({(cycles - 1) / self.rate:g} s)"
        except Exception as exc:
            stop, reason = _stopped(exc, self.torque_off, fh)
        torque = self.torque_off()
        loop = timing.report(self.rate)
        phi = self.cog_angle(q_last) if np.all(np.isfinite(q_last)) else math.nan
        _log_stop(fh, f"{stop}: {reason}", torque)
        return RunReport(
            ok=stop == "completed",
            stop=stop,
            reason=reason,
            cycles=cycles,
            duration=max(0, cycles - 1) / self.rate,
            loop=loop,
            torque_off=torque,
            final_q=tuple(float(v) for v in q_last),
            final_cog_angle=phi,
            log=log,
        )


def read_log(path: str | Path) -> tuple[dict[str, FloatArray], str]:
    """A run log's columns (as float arrays) and its ``# stop:`` line."""
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    if not lines:
        raise InputError(f"{path}: empty run log")
    head = lines[0].split(",")
    rows = [ln.split(",") for ln in lines[1:] if ln and not ln.startswith("#")]
    stop = next((ln[len("# stop: ") :] for ln in lines if ln.startswith("# stop: ")), "")
    data = np.array([[float(v) for v in r] for r in rows]) if rows else np.zeros((0, len(head)))
    return {h: data[:, i] for i, h in enumerate(head)}, stop


__all__ = [
    "READ_ADDRESS",
    "HandstandRunner",
    "RunReport",
    "loop_report",
    "palindrome_order",
    "read_log",
]
