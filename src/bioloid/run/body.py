"""Any whole-body :class:`~bioloid.control.body.PoseController` through the bus: the humanoid.

Two links carry the same loop:

``dxl`` (:class:`DynamixelLink`)
    The PC on the servos' 1 Mbps bus: each cycle READs every servo's Present Position (2 bytes
    at 36) and the sensor board's IMU block (14 bytes at 26), then writes Torque Enable (a
    broadcast WRITE, only when it changes) and one SYNC WRITE of the goals (2 bytes at 30; 4 at
    28 with the compliance slopes).
``cm5`` (:class:`CM5Link`)
    The PC on the CM-5's RS-232 at 57600 baud, through the pose exchange of
    :mod:`bioloid.bus.cm5pose`: one request carries every goal (and Torque Enable, and the
    slopes if any); its answer, every position and the IMU after the goals took effect, is
    the next cycle's measurement. The first measurement is a POLL.

Each cycle ``k`` (one every ``ts``, absolute deadlines; a cycle a whole period late resumes on
the next free slot, the missed ones counted, so that the controller's ``k·ts`` keeps to the wall
clock; back to back with ``pace=False``, for a lockstep bus): the measurement
(:func:`bioloid.simulation.bodyloop.body_measurement`, the same conversion as the direct
loop), ``controller.compute(k·ts, ...)``, the goals and slopes in
ticks (:func:`~bioloid.simulation.bodyloop.goal_ticks`,
:func:`~bioloid.simulation.bodyloop.slope_ticks`), the link's write, a CSV row. Against
``bioloid bus serve --robot humanoid --physics mujoco --clock lockstep`` (either mode), the
run equals :func:`~bioloid.simulation.bodyloop.run_pose_loop` on a plant of the same seed,
bit for bit.

The run stops at the end of ``duration`` with the servos holding the last goals (a humanoid
that went limp would fall), or early, with torque disabled on every servo (best effort: a
broadcast WRITE of Torque Enable = 0, or the CM-5's LIMP request), the reason in the log and
the report: a lost reply (the bus gone), error bits, a corrupt answer, SIGINT or SIGTERM.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TextIO

import numpy as np

from bioloid import units
from bioloid.bus import Bus, sleep_until
from bioloid.bus.cm5frames import (
    ACCEL_X,
    ACCEL_Y,
    ACCEL_Z,
    GOAL_ADDRESS,
    IMU_ADDRESS,
    IMU_LENGTH,
    PITCH_RATE,
    PRESENT_ADDRESS,
    ROLL_RATE,
    SLOPE_ADDRESS,
)
from bioloid.bus.cm5pose import CM5PoseClient
from bioloid.bus.physics import BOARD_ID
from bioloid.control.body import BodyMeasurement, PoseCommand, PoseController
from bioloid.errors import BusError, InputError, ProtocolError
from bioloid.robots.humanoid import HumanoidRobot
from bioloid.run.runner import (
    _PORT_ERRORS,
    _answer_at_once,
    _log_stop,
    _logged,
    _RunOutcome,
    _sent,
    _Stop,
    _stopped,
    _Timing,
)
from bioloid.simulation.bodyloop import IntArray, body_measurement, goal_ticks, slope_ticks


@dataclass(frozen=True)
class BodyReading:
    """What one cycle read, raw: Present Positions (ticks, id order), the gyros' signed
    counts (roll about x, pitch about z), the accelerometer's counts (x, y, z)."""

    ticks: tuple[int, ...]
    gyro: tuple[int, int]
    accel: tuple[int, int, int]


class BodyLink(Protocol):
    """What :class:`BodyRunner` needs of a link to the robot."""

    name: str

    def setup(self) -> None:
        """Check the robot is there; make it answer at once."""
        ...

    def sense(self) -> BodyReading:
        """This cycle's measurement."""
        ...

    def actuate(self, goals: IntArray, slopes: IntArray | None, torque: bool) -> None:
        """Write this cycle's command."""
        ...

    def finish(self) -> BodyReading:
        """The state after the last command (the run completed)."""
        ...

    def torque_off(self) -> str:
        """Torque Enable = 0 on every servo (best effort): ``"sent"`` or why not."""
        ...


class DynamixelLink:
    """The PC on the servos' Dynamixel bus (see the module docstring).

    Parameters
    ----------
    bus
        The bus.
    ids
        The 18 servo ids, in the order of the robot data's arrays.
    board_id
        The sensor board's id.
    """

    name = "dxl"

    def __init__(self, bus: Bus, ids: list[int], board_id: int = BOARD_ID) -> None:
        self.bus = bus
        self.ids = list(ids)
        self.board_id = board_id
        self._torque: bool | None = None

    def setup(self) -> None:
        """Ping every servo and the board, Return Delay 0 on each."""
        _answer_at_once(self.bus, self.ids, self.board_id)
        self._torque = None

    def sense(self) -> BodyReading:
        """18 READs of Present Position, one READ of the IMU block."""
        read = self.bus.read_bytes
        ticks = tuple(int.from_bytes(read(i, PRESENT_ADDRESS, 2), "little") for i in self.ids)
        b = read(self.board_id, IMU_ADDRESS, IMU_LENGTH)

        def word(addr: int) -> int:
            return int.from_bytes(b[addr - IMU_ADDRESS : addr - IMU_ADDRESS + 2], "little")

        accel = tuple(
            int.from_bytes(b[a - IMU_ADDRESS : a - IMU_ADDRESS + 2], "little", signed=True)
            for a in (ACCEL_X, ACCEL_Y, ACCEL_Z)
        )
        gyro = (units.decode_signed(word(ROLL_RATE)), units.decode_signed(word(PITCH_RATE)))
        return BodyReading(ticks, gyro, accel)  # type: ignore[arg-type]

    def actuate(self, goals: IntArray, slopes: IntArray | None, torque: bool) -> None:
        """Torque Enable when it changes, then one SYNC WRITE."""
        if torque != self._torque:
            self.bus.broadcast_write("torque_enable", int(torque), raw=True)
            self._torque = torque
        g = [int(v).to_bytes(2, "little") for v in goals]
        if slopes is None:
            self.bus.sync_write_bytes(GOAL_ADDRESS, 2, dict(zip(self.ids, g, strict=True)))
        else:
            data = {
                i: bytes([int(s), int(s)]) + gb
                for i, s, gb in zip(self.ids, slopes, g, strict=True)
            }
            self.bus.sync_write_bytes(SLOPE_ADDRESS, 4, data)

    def finish(self) -> BodyReading:
        """The reads once more: the state after the last command."""
        return self.sense()

    def torque_off(self) -> str:
        """Broadcast Torque Enable = 0."""
        return _sent(lambda: self.bus.broadcast_write("torque_enable", 0, raw=True))


class CM5Link:
    """The PC on the CM-5's pose exchange (see the module docstring).

    Requests are kept ahead of their answers, as eq. 2.1 assumes. ``ahead=1``: a cycle's pose
    request goes out and its answer (the state after that pose) is read at the start of the
    next cycle, so the answer's line time overlaps the wait for the next deadline; the
    controller sees the state one period after its last command, as in the direct loop, and a
    cycle must hold both frames (64 Hz at 57600 baud). ``ahead=2``: the answer is read one
    cycle later still; the controller sees the state of one period before (one sample more of
    delay), and only the longer frame limits the rate (115.2 Hz).

    Parameters
    ----------
    client
        The pose exchange's client (its ``n_servos`` the robot's 18).
    ahead
        Requests in flight before the loop waits for an answer: 1 or 2.
    """

    name = "cm5"

    def __init__(self, client: CM5PoseClient, ahead: int = 1) -> None:
        if ahead not in (1, 2):
            raise InputError(f"--ahead {ahead!r}: expected 1 or 2 requests in flight")
        self.client = client
        self.ahead = ahead
        self._pending = 0
        self._last: BodyReading | None = None

    def _receive(self) -> BodyReading:
        reply = self.client.receive()
        self._pending = max(0, self._pending - 1)
        self._last = BodyReading(tuple(reply.positions), reply.gyro_counts, reply.accel)
        return self._last

    def setup(self) -> None:
        """Nothing to set: the relay answers the first POLL."""
        self._pending = 0
        self._last = None

    def sense(self) -> BodyReading:
        """The newest answer once fewer than ``ahead`` requests are in flight (a POLL the
        first time)."""
        if self._last is None:
            self.client.reset_input_buffer()
            self.client.send_poll()
            self._pending = 1
            self._receive()
        while self._pending >= self.ahead:
            self._receive()
        assert self._last is not None
        return self._last

    def finish(self) -> BodyReading:
        """Every answer still in flight read: the state after the last pose."""
        while self._pending:
            self._receive()
        return self.sense()

    def actuate(self, goals: IntArray, slopes: IntArray | None, torque: bool) -> None:
        """Send one pose request (its answer is a later cycle's measurement)."""
        if self._pending >= self.ahead:
            raise InputError(f"the CM-5 link keeps {self.ahead} request(s) ahead: sense() first")
        self.client.send_pose(
            [int(v) for v in goals],
            torque=torque,
            slopes=None if slopes is None else [int(v) for v in slopes],
        )
        self._pending += 1

    def torque_off(self) -> str:
        """LIMP: Torque Enable = 0 on every servo; ``"sent"`` once the CM-5 answers."""
        state = _sent(self.client.send_limp)
        if state != "sent":
            return state
        why = ""
        for _ in range(self._pending + 1):  # the poses' answers in flight come first
            try:
                self.client.receive()
            except ProtocolError:
                return "sent"  # answered, with its complaint
            except BusError as exc:
                why = str(exc)
            except _PORT_ERRORS as exc:
                why = f"the port failed: {exc}"
            else:
                return "sent"
        self._pending = 0
        return f"sent, unanswered ({why})"


@dataclass(frozen=True)
class BodyRunReport(_RunOutcome):
    """How a walk (any pose controller) through the bus went: the fields of every run
    report (``ok``, ``stop``: one of ``"completed"``, ``"timeout"``, ``"servo-error"``,
    ``"bus-error"``, ``"protocol-error"``, ``"sigint"`` or ``"sigterm"``, ``reason``,
    ``cycles``, ``duration``: (cycles + missed slots) · ts, ``loop``, ``torque_off``:
    ``"held"`` when it completed, the servos holding the last goals), and these.

    Attributes
    ----------
    link
        ``"dxl"`` or ``"cm5"``.
    final_ticks
        The last Present Positions read (ticks, id order): at the end, ``cycles · ts``, when
        the run completed.
    log
        The CSV log written (or None).
    """

    link: str
    final_ticks: tuple[int, ...]
    log: str | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values."""
        return {
            **self._common(),
            "link": self.link,
            "final_ticks": list(self.final_ticks),
            "log": self.log,
        }


class BodyRunner:
    """A :class:`PoseController` through a :class:`BodyLink` (see the module docstring).

    Parameters
    ----------
    link
        :class:`DynamixelLink` or :class:`CM5Link`.
    controller
        Any pose controller; the loop runs at ``1 / controller.ts``.
    robot
        The humanoid data (its zeros, directions and sensors).
    pace
        Keep the rate by the wall clock; ``False`` runs cycles back to back (a lockstep bus).
    """

    def __init__(
        self, link: BodyLink, controller: PoseController, robot: HumanoidRobot, *, pace: bool = True
    ) -> None:
        ts = float(controller.ts)
        if not (math.isfinite(ts) and ts > 0):
            raise InputError(f"controller ts must be a positive number of seconds, got {ts!r}")
        if not set(robot.gyro.axes) <= {"x", "z"} or tuple(robot.accel.axes) != ("x", "y", "z"):
            raise InputError(
                f"the sensor board reports gyros about x and z and a 3-axis accelerometer; "
                f"robot {robot.name} has gyro axes {robot.gyro.axes}, accelerometer "
                f"{robot.accel.axes}"
            )
        self.link = link
        self.controller = controller
        self.robot = robot
        self.period = ts
        self.rate = 1.0 / ts
        self.pace = pace

    def measurement(self, t: float, r: BodyReading) -> BodyMeasurement:
        """The measurement of a reading, as the direct loop makes it."""
        by_axis = {"x": r.gyro[0], "z": r.gyro[1]}
        gyro = [by_axis[a] for a in self.robot.gyro.axes]
        return body_measurement(self.robot, t, r.ticks, gyro, r.accel)

    def _header(self) -> list[str]:
        ids = self.robot.servo_ids
        cols = ["cycle", "t", "wall", "period", "latency"]
        cols += [f"pos_{i}" for i in ids] + ["gyro_roll", "gyro_pitch", "accel_x", "accel_y"]
        cols += ["accel_z"] + [f"goal_{i}" for i in ids] + ["torque"]
        return cols

    def run(self, duration: float, log: str | Path | None = None) -> BodyRunReport:
        """Run ``round(duration / ts)`` cycles; the log (CSV, a row a cycle, then a
        ``# stop: ...`` line) replaces ``log`` when the run has ended."""
        return _logged(
            duration,
            log,
            self._header(),
            lambda fh, flag, name: self._run(max(1, round(duration / self.period)), fh, flag, name),
        )

    def _run(
        self, n: int, fh: TextIO | None, flag: dict[str, str], log: str | None
    ) -> BodyRunReport:
        timing = _Timing()
        stop, reason = "completed", ""
        last: tuple[int, ...] = ()
        cycles = missed = 0
        try:
            self.link.setup()
            first = self.link.sense()
            last = first.ticks
            # warm up (the first calls of numpy paths cost milliseconds) while the robot is
            # still held, then start from a clean controller
            self.controller.compute(0.0, self.measurement(0.0, first))
            self.controller.reset()
            t0 = time.monotonic()
            k = 0  # the slot: cycle k runs at t0 + k·ts and shows the controller t = k·ts
            while k < n:
                if flag:
                    raise _Stop(flag["signal"], f"stopped by {flag['signal'].upper()}")
                if self.pace:
                    late = time.monotonic() - (t0 + k * self.period)
                    if late > self.period and k > 0:
                        # a whole period late: resume on the next free slot, so that the
                        # controller's time keeps to the wall clock (as bus.run_loop does)
                        skip = min(math.ceil(late / self.period), n - k)
                        missed += skip
                        k += skip
                        if k >= n:
                            break
                    sleep_until(t0 + k * self.period, time)
                s = time.monotonic()
                t = k * self.period
                r = first if k == 0 else self.link.sense()
                last = r.ticks
                cmd = self.controller.compute(t, self.measurement(t, r))
                if not isinstance(cmd, PoseCommand):
                    raise InputError(f"controller.compute must return a PoseCommand, got {cmd!r}")
                goals = goal_ticks(self.robot, cmd.goal)
                slopes = None if cmd.slope is None else slope_ticks(cmd.slope)
                self.link.actuate(goals, slopes, bool(cmd.torque))
                e = time.monotonic()
                cycles += 1
                period = timing.record(s, e)
                if fh is not None:
                    row: list[float | int] = [k, t, s - t0, period, e - s, *r.ticks, *r.gyro]
                    row += [*r.accel, *goals.tolist(), int(cmd.torque)]
                    fh.write(",".join(repr(v) for v in row) + "\n")
                    fh.flush()
                k += 1
            last = self.link.finish().ticks  # the positions at the end, n·ts
            skipped = f", {missed} slots missed" if missed else ""
            reason = f"ran {cycles} cycles ({(cycles + missed) * self.period:g} s{skipped})"
        except Exception as exc:
            stop, reason = _stopped(exc, self.link.torque_off, fh)
        torque = "held" if stop == "completed" else self.link.torque_off()
        loop = timing.report(self.rate, missed)
        _log_stop(fh, f"{stop}: {reason}", torque)
        return BodyRunReport(
            ok=stop == "completed",
            stop=stop,
            reason=reason,
            link=self.link.name,
            cycles=cycles,
            duration=(cycles + missed) * self.period,
            loop=loop,
            torque_off=torque,
            final_ticks=tuple(int(v) for v in np.asarray(last, dtype=np.int64)),
            log=log,
        )


__all__ = [
    "BodyLink",
    "BodyReading",
    "BodyRunReport",
    "BodyRunner",
    "CM5Link",
    "DynamixelLink",
]
